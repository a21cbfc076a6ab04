"""The one exception type for invalid input.

Every problem with what a user gave us -- a parameter, a config file, a topology
file -- raises :class:`ConfigError` (or its subclass :class:`TopologyError`). The
message names the offending parameter, field, file or line and the bad value, so
the CLI can print it as is and exit with status 2. Anything else that escapes is
an internal error (exit status 1): a ``TypeError`` inside the code is a bug, and
misusing an object's state (running a simulation twice) raises ``RuntimeError``.
"""

from __future__ import annotations

__all__ = ["ConfigError", "TopologyError"]


class ConfigError(ValueError):
    """Invalid input: a parameter, config field or file the user supplied.

    Parameters
    ----------
    message
        What is wrong, naming the parameter or field and the bad value.
    source
        Optional file the problem was found in; it is prefixed to the message.
    key
        The offending config key as a dotted path (``"channel.p_loss"``), when there is
        one; config validation uses it to find the key's line in the TOML file.
    """

    def __init__(self, message: str, *, source: str | None = None, key: str | None = None) -> None:
        self.source = source
        self.key = key
        super().__init__(f"{source}: {message}" if source else message)


class TopologyError(ConfigError):
    """Invalid topology input: a bad graph, file or generator parameter."""
