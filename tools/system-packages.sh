#!/usr/bin/env bash
# The system programs the tests that act like a person need: a virtual display (Xvfb), a mouse
# and keyboard (xdotool), screenshots (ImageMagick) and a browser (Chromium and its driver).
# Debian and Ubuntu; run as root or with sudo (only when one is missing). mhw itself needs none
# of them: README's first command installs it without root.
set -euo pipefail
packages=(xvfb xdotool imagemagick chromium chromium-driver)
missing=()
if command -v dpkg >/dev/null; then
  for p in "${packages[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
else
  missing=("${packages[@]}")
fi
[ "${#missing[@]}" -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null; then
  echo "tools/system-packages.sh: no apt-get here; install ${missing[*]} with this system's package manager" >&2
  exit 1
fi
if [ "$(id -u)" -eq 0 ]; then
  as_root=()
elif command -v sudo >/dev/null; then
  as_root=(sudo)
else
  echo "tools/system-packages.sh: installing ${missing[*]} needs root, and there is no sudo here; run" \
       "this script as root (or ask whoever administers the machine), then the tests" >&2
  exit 1
fi
"${as_root[@]}" apt-get update -q
"${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}"
