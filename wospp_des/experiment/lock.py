"""The one-writer advisory lock of a results directory (``DIR/.lock``).

A sweep (:meth:`wospp_des.experiment.store.ResultStore.open`) and a repair
(:func:`wospp_des.experiment.integrity.repair_results`) hold it for as long as they
write; ``wospp check`` asks who holds it (:func:`lock_holder`), since parts without
their run are expected while a sweep is writing.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from wospp_des.errors import ConfigError
from wospp_des.experiment.parts import FILE_MODE

__all__ = ["LOCK_FILE", "lock_holder", "lock_results"]

#: File name of the lock in a results directory.
LOCK_FILE = ".lock"


def lock_results(root: Path) -> int:
    """Take the advisory lock of ``root`` (``flock`` on ``root/.lock``); return its fd.

    One writer per results directory: the lock is held for a whole sweep (or a repair)
    and released when the descriptor is closed, also when the process is killed. The
    file holds the holder's pid, for the refusal message.

    Raises
    ------
    ConfigError
        Another process holds the lock, or the lock file cannot be opened.
    """
    path = root / LOCK_FILE
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        fd = os.open(path, flags, FILE_MODE)
    except OSError as exc:
        raise ConfigError(
            f"cannot open lock file {LOCK_FILE}: {exc.strerror}", source=str(root)
        ) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
        os.close(fd)
        raise ConfigError(
            f"another wospp process (pid {holder}) is writing to this results directory; "
            "wait for it to finish, or use another --out",
            source=str(root),
        ) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
    return fd


def lock_holder(root: str | Path) -> str | None:
    """The pid holding ``root``'s lock, or None if nobody does (the lock is not taken)."""
    path = Path(root) / LOCK_FILE
    if not path.is_file() or path.is_symlink():
        return None
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)
