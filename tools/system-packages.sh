#!/usr/bin/env bash
# The system programs the tests that act like a person need: a virtual display (Xvfb), a mouse
# and keyboard (xdotool), screenshots (ImageMagick) and a browser (Chromium and its driver).
# Debian and Ubuntu; run as root or with sudo. mhw itself needs none of them.
set -euo pipefail
packages=(xvfb xdotool imagemagick chromium chromium-driver)
if [ "$(id -u)" -eq 0 ]; then as_root=(); else as_root=(sudo); fi
if ! command -v apt-get >/dev/null; then
  echo "tools/system-packages.sh: no apt-get here; install ${packages[*]} with this system's package manager" >&2
  exit 1
fi
missing=()
for p in "${packages[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ "${#missing[@]}" -gt 0 ]; then
  "${as_root[@]}" apt-get update -q
  DEBIAN_FRONTEND=noninteractive "${as_root[@]}" apt-get install -y -q "${missing[@]}"
fi
