"""Atomic file writing: a temporary file in the target folder, then a rename.

Readers (including other processes) see either the old file or the complete new
one, never a half-written file, and a failed write leaves the old file intact.
A temporary file names its owner's pid (:func:`mhw._stop.temporary_prefix`): one left by a
process killed outright is removed the next time a file is written in its folder
(:func:`mhw._stop.sweep`); a stop signal removes them as any failure does (:mod:`mhw._stop`).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from mhw import _stop
from mhw.errors import InputError, OutputExistsError


def _final_mode(target: Path) -> int:
    """The mode of the file being replaced, else 0666 less the umask."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    The caller writes the complete file to the yielded path (with any library).
    The rename only happens if the block finishes without an exception; on error
    the temporary file is removed and ``path`` is untouched.
    """
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise InputError(f"{target} is a folder; give the path of a file in it")
    if not folder.is_dir():
        raise InputError(f"the folder {folder} does not exist; create it first or choose another path")
    if not overwrite and target.exists():
        raise OutputExistsError(f"{target} exists; pass overwrite=True to replace it")
    _stop.sweep(folder)
    tmp = _temporary(target, folder)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, _final_mode(target))  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    finally:
        _stop.untrack_file(tmp)


def _temporary(target: Path, folder: Path) -> Path:
    """A new empty temporary file in ``folder`` for ``target`` (its suffix kept, its owner's pid in
    its name), registered for removal by a second stop signal (:func:`mhw._stop.track_file`)."""
    fd, name = tempfile.mkstemp(prefix=_stop.temporary_prefix(target.stem), suffix=f".tmp{target.suffix}",
                                dir=folder)
    os.close(fd)
    _stop.track_file(name)
    return Path(name)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, overwrite: bool = True) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike, text: str, *, overwrite: bool = True) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"), overwrite=overwrite)


class Outputs:
    """Every file one command writes: checked before any work, put in place all at once.

    Each output is declared with the flag that named it (:meth:`add`), before any work:
    its folder must exist and take a new file (a temporary file is created there at once,
    the real test of writing), it must not be a folder, one of ``inputs`` (by resolved path
    and by device and inode, so that symlinks and hard links are caught), another output,
    or an existing file unless ``force``. The command writes each output to the temporary
    path :meth:`temporary` gives; :meth:`commit` renames them all into place, and
    :meth:`discard` (on any failure) removes them all: all outputs or none. Messages name the
    user's path and the flag, never a temporary name (:meth:`user_text`).
    """

    def __init__(self, inputs: Iterable[str | os.PathLike] = (), *, force: bool = False) -> None:
        self.inputs = [Path(p) for p in inputs]
        self.force = force
        self._planned: list[tuple[str, Path, Path]] = []  # (flag, user path, temporary)
        self._handed: set[Path] = set()

    def _same(self, a: Path, b: Path) -> bool:
        if a.resolve() == b.resolve():
            return True
        try:
            return os.path.samefile(a, b)
        except OSError:  # one of them does not exist: not the same file
            return False

    def add(self, path: str | os.PathLike, flag: str, example: str = "out") -> Path:
        """Declare the output ``path`` given with ``flag``; raise if it cannot be written as asked.

        ``example`` is the file name that a message about a folder suggests in it.
        """

        target = Path(path)
        what = f"{flag} {path}"
        if str(path).strip() == "":
            raise InputError(f"{flag} is empty; give a file name")
        if str(path).endswith((os.sep, "/")):
            raise InputError(f"{what} names a folder (it ends in /); give a file name, e.g. {target / example}")
        for source in self.inputs:
            if self._same(target, source):
                raise OutputExistsError(f"{what} is the input file (or a link to it); write the output "
                                        "to another path (--force never replaces an input)")
        for other_flag, other, _ in self._planned:
            if self._same(target, other):
                raise InputError(f"{what} is also the output of {other_flag}; give the two different paths")
        if target.is_dir():
            raise InputError(f"{what} is a folder; give a file name in it, e.g. {target / example}")
        if os.path.lexists(target):
            if not target.is_file():
                raise InputError(f"{what} exists and is not a regular file; choose another path")
            if not self.force:
                raise OutputExistsError(f"{what} exists; pass --force to replace it, or choose another path")
        folder = target.parent
        if not folder.exists():
            raise InputError(f"{what}: the folder {folder} does not exist; create it first "
                             "(mkdir -p) or choose another path")
        if not folder.is_dir():
            raise InputError(f"{what}: {folder} is not a folder; choose another path")
        _stop.sweep(folder)
        try:
            tmp = _temporary(target, folder)
        except OSError as exc:
            raise InputError(f"{what}: cannot create a file in {folder} ({exc.strerror or exc}); "
                             "choose a folder you can write to") from None
        self._planned.append((flag, target, tmp))
        return target

    def temporary(self, path: str | os.PathLike) -> Path:
        """The temporary file to write the declared output ``path`` to (same folder and suffix)."""
        for _, target, tmp in self._planned:
            if target == Path(path):
                self._handed.add(tmp)
                return tmp
        raise KeyError(f"{path} was not declared as an output")

    def user_text(self, text: str) -> str:
        """``text`` with every temporary path (and name) replaced by the user's path."""
        for _, target, tmp in self._planned:
            text = text.replace(str(tmp), str(target)).replace(tmp.name, target.name)
        return text

    def commit(self) -> None:
        """Rename every written output into place (all of them, or none on a failure)."""
        done: list[tuple[Path, Path | None, bool]] = []  # (target, the old file kept aside, existed)
        try:
            for _, target, tmp in self._planned:
                if tmp not in self._handed:  # declared but not written: nothing to put in place
                    continue
                with open(tmp, "rb") as fh:
                    os.fsync(fh.fileno())
                os.chmod(tmp, _final_mode(target))
                existed, backup = os.path.lexists(target), None
                if existed:  # --force: keep the old file aside (a hard link) until all are in place
                    backup = tmp.with_name(tmp.name + ".old")
                    _stop.track_file(backup)
                    try:
                        os.link(target, backup, follow_symlinks=False)
                    except OSError:  # no hard links on this file system: replaced without a way back
                        backup = None
                os.replace(tmp, target)
                done.append((target, backup, existed))
        except BaseException:
            for target, backup, existed in reversed(done):
                with contextlib.suppress(OSError):
                    if backup is not None:
                        os.replace(backup, target)
                    elif not existed:
                        target.unlink()
            self.discard()
            raise
        for _, backup, _ in done:
            if backup is not None:
                with contextlib.suppress(OSError):
                    backup.unlink()
                _stop.untrack_file(backup)
        for _, _, tmp in self._planned:
            _stop.untrack_file(tmp)
        self._planned.clear()

    def discard(self) -> None:
        """Remove every temporary file; the user's files are left as they were."""
        for _, _, tmp in self._planned:
            with contextlib.suppress(OSError):
                tmp.unlink()
            _stop.untrack_file(tmp)
        self._planned.clear()
