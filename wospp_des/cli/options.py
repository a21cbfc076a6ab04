"""Checks of command-line options shared by the verbs that write files.

A verb that writes a picture or a file checks the format of its output before it does
any work, so that ``-o x.jpgx`` is invalid input (exit status 2, a message naming the
option and the formats it takes) rather than an internal error after a simulation.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from wospp_des.errors import ConfigError

__all__ = ["ANIMATION_FORMATS", "IMAGE_FORMATS", "check_output_format"]

#: Formats of still pictures (matplotlib's own writers, no extra dependency).
IMAGE_FORMATS = ("png", "svg", "pdf")
#: Formats of animations (matplotlib's Pillow writer).
ANIMATION_FORMATS = ("gif",)


def check_output_format(path: str | Path, option: str, formats: Sequence[str]) -> Path:
    """Refuse an output file whose extension is not one of ``formats``.

    Parameters
    ----------
    path
        The output file given on the command line.
    option
        The option that named it (``"-o/--output"``), for the message.
    formats
        Extensions the verb writes, without the dot, lower case.

    Returns
    -------
    pathlib.Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    ConfigError
        The extension is missing or not in ``formats`` (upper case is accepted).
    """
    out = Path(path)
    suffix = out.suffix.lower().lstrip(".")
    if suffix in formats:
        return out
    supported = ", ".join(f".{f}" for f in formats)
    found = f"unsupported format '.{suffix}'" if suffix else "no file extension"
    raise ConfigError(f"{option}: {found} in {str(out)!r}; supported formats: {supported}")
