"""Output folders of the verbs: refuse one that cannot be written before any work.

:func:`check_writable_folder` is called by ``wospp run`` and ``wospp report`` on their
``--out`` folder; :func:`out_error` turns the :class:`OSError` of a write that failed
anyway (a folder made read-only meanwhile) into a message naming the path. Both give
:class:`~wospp_des.errors.ConfigError`, so the command exits with status 2 and a
message instead of an internal error.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

from wospp_des.errors import ConfigError

__all__ = ["OUT_ERRNOS", "check_writable_folder", "out_error"]

#: Errors of a write that say the output path cannot be used (not a passing fault;
#: ENOENT: a folder the file system does not let us make, or one removed meanwhile).
OUT_ERRNOS = frozenset(
    {
        errno.ENOENT,
        errno.ENOTDIR,
        errno.EISDIR,
        errno.EEXIST,
        errno.EROFS,
        errno.EACCES,
        errno.EPERM,
        errno.ENAMETOOLONG,
        errno.EINVAL,
    }
)


def _shown(path: object, limit: int = 200) -> str:
    text = repr(str(path))
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_writable_folder(out: Path, option: str = "--out") -> None:
    """Refuse an output folder that is a file, lies under a file, or cannot be written.

    Parameters
    ----------
    out
        The folder (it need not exist; its missing parents are made later).
    option
        The option that named it, for the message.

    Raises
    ------
    ConfigError
        ``out`` or one of its parents is a file; or the folder, or its nearest existing
        parent, is not writable (a read-only file system, no permission).
    """
    path = Path(os.path.abspath(out))
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option}: {_shown(out)} is a file, not a folder")
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(
            f"{option}: cannot make the folder {_shown(out)}: {_shown(existing)} is a file, "
            "not a folder"
        )
    if not os.access(existing, os.W_OK | os.X_OK):
        what = "is read-only or not writable" if existing == path else "cannot be written"
        raise ConfigError(
            f"{option}: {_shown(existing)} {what}"
            + ("" if existing == path else f", so the folder {_shown(out)} cannot be made")
        )


def out_error(exc: OSError, out: Path, option: str = "--out") -> ConfigError | None:
    """The message for an output write that failed; None if the error is not about the path.

    Parameters
    ----------
    exc
        The error of the write.
    out
        The output folder.
    option
        The option that named it.

    Returns
    -------
    ConfigError or None
        For an error of :data:`OUT_ERRNOS`: naming ``out`` (and the file the error names).
    """
    if exc.errno not in OUT_ERRNOS:
        return None
    target = f" ({_shown(exc.filename)})" if exc.filename and str(exc.filename) != str(out) else ""
    reason = os.strerror(exc.errno) if exc.errno is not None else str(exc)
    return ConfigError(f"{option}: cannot write under {_shown(out)}{target}: {reason}")
