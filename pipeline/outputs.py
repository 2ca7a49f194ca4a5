"""Where results go: checked for writing before any work, and one run at a time in a folder.

``check_file`` and ``check_folder`` try the target's folder (or the nearest folder above it that
exists) with a probe file, so that a read-only, immutable or missing place is refused in one line
naming the path and the reason before a single log is read, not after the fit.
``hold(folder)`` is an exclusive, non-blocking ``flock`` on ``FOLDER/.indicial.lock`` for an
ensemble or diagnose writing there: a second run into the same folder is refused while the
first holds it. The kernel drops the lock when its process ends, killed or not, so a lock is
never stale; the file is removed on release.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["LOCK_NAME", "OutputError", "check_file", "check_folder", "hold"]

LOCK_NAME = ".indicial.lock"


class OutputError(Exception):
    """An output that cannot be written, or a folder another run is writing: one line, exit 2."""


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe(folder: Path, target: Path, option: str) -> None:
    """Create and remove a file in ``folder``; OutputError naming ``target`` and the reason if it cannot."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".indicial-probe-")
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        where = "" if folder == target else f" (in {folder})"
        raise OutputError(f"{option} {target}: cannot write there{where}: {exc.strerror or exc}") from None


def check_folder(folder: Path, option: str = "--out", *, target: Path | None = None) -> None:
    """A folder results can be written into (made later if missing): refused before any work if not.
    ``target``: the file to be written there, named in the message (default the folder)."""
    named = target or folder
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{option} {named}: {folder} is a file, not a folder")
    base = _nearest_existing(folder)
    if not base.is_dir():
        raise OutputError(f"{option} {named}: {base} is a file, not a folder")
    _probe(base, named, option)


def check_file(path: Path, option: str = "--out") -> None:
    """A file that can be written (its folder made later if missing): refused before any work if not."""
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a folder; give a file name")
    check_folder(path.parent, option, target=path)


@contextlib.contextmanager
def hold(folder: Path, option: str = "--out") -> Iterator[None]:
    """Hold ``folder`` for this run (made if missing; removed again if this run made it and left it empty)."""
    check_folder(folder, option)
    made = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{option} {folder}: cannot make the folder: {exc.strerror or exc}") from None
    lock = folder / LOCK_NAME
    fd = _acquire(lock, folder, option)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        fcntl.flock(fd, fcntl.LOCK_UN)  # for forked workers that share the descriptor too
        os.close(fd)
        if made:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty: a run that wrote nothing leaves nothing


def _acquire(lock: Path, folder: Path, option: str) -> int:
    for _ in range(5):  # the holder may remove the file between our open and our flock: try the new one
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 200, 0).decode("ascii", "replace").strip()
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise OutputError(f"{option} {folder}: cannot lock {lock.name}: {exc.strerror or exc}") from None
            who = f" (pid {holder})" if holder else ""
            raise OutputError(f"{option} {folder}: another indicial run is writing there{who}; "
                              "wait for it to finish or give another folder") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd
        os.close(fd)
    raise OutputError(f"{option} {folder}: could not take its lock {lock.name}; another run keeps replacing it")
