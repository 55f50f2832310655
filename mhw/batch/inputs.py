"""A batch's inputs: mesh files from files, folders, globs and lists; their digests and sizes."""

from __future__ import annotations

import glob
import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

from mhw.errors import InputError
from mhw.mesh.io import READ_FORMATS

__all__ = ["collect_inputs", "MESH_SUFFIXES"]

#: Files a folder or a glob contributes: what mhw.load_mesh reads.
MESH_SUFFIXES = READ_FORMATS


def collect_inputs(items: str | os.PathLike | Iterable[str | os.PathLike]) -> list[Path]:
    """Mesh files from files, folders (every mesh file below them), globs and text files of paths.

    A ``.txt`` or ``.lst`` file lists one path per line (blank lines and ``#`` comments
    skipped; relative paths are relative to the list). A path that does not exist is
    an :class:`~mhw.InputError`, except inside a list, where it becomes a failed row.
    """
    if isinstance(items, (str, os.PathLike)):
        items = [items]
    found: list[Path] = []
    for item in items:
        text = str(item)
        path = Path(text).expanduser()
        if any(c in text for c in "*?["):
            matches = sorted(Path(p) for p in glob.glob(os.path.expanduser(text), recursive=True))
            found += [p for p in matches if p.is_file()]
        elif path.is_dir():
            found += sorted(p for p in path.rglob("*") if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
        elif path.is_file() and path.suffix.lower() in (".txt", ".lst"):
            for line in path.read_text().splitlines():
                line = line.strip()
                if line and not line.startswith("#"):
                    listed = Path(line).expanduser()
                    found.append(listed if listed.is_absolute() else path.parent / listed)
        elif path.is_file():
            found.append(path)
        else:
            raise InputError(f"{text} is neither a mesh file, a folder, a glob nor a list of paths")
    # absolute, but as the user named them (a symbolic link stays a link); one entry per real file
    unique, seen = [], set()
    for p in found:
        if p.resolve() not in seen:
            seen.add(p.resolve())
            unique.append(p.absolute())
    if not unique:
        raise InputError(f"no mesh files found in {', '.join(map(str, items))}")
    return unique


def _file_digest(path: Path) -> str | None:
    """SHA-256 of the file's bytes (None when it cannot be read)."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return None
    return h.hexdigest()


def _vertex_estimate(path: Path) -> int:
    """A quick count of the vertices a file holds, to order and size the tasks (no parsing)."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(4096)
        if path.suffix.lower() == ".obj":
            with open(path, "rb") as fh:
                return sum(chunk.count(b"\nv ") for chunk in iter(lambda: fh.read(1 << 22), b"")) + 1
        if path.suffix.lower() == ".ply" and b"element vertex" in head:
            return int(head.split(b"element vertex", 1)[1].split()[0])
        if path.suffix.lower() == ".off":
            words = head.split()
            return int(words[1]) if words and words[0].upper().endswith(b"OFF") and len(words) > 1 else size // 40
        return size // 40
    except (OSError, ValueError, IndexError):
        return 0
