"""The replay page: a :class:`~wospp_des.analysis.replay.Replay` encoded into one HTML file.

The page is self-contained: its data is a JSON block, its code and style are inlined
from ``replay_assets/`` (``replay.js``, ``replay.css``); it names no URL and fetches
nothing, so it opens offline.

Encoding (:func:`encode`): numeric columns are little-endian typed arrays in base64.
Events are sorted by time and stored as the distinct instants (``instant_time``,
float64) and the number of events at each (``instant_count``, uint32: the delta
encoding of the event times), then one column per field: agent index, kind code,
sender index + 1 (0: none), wave index + 1 (0: none), each in the narrowest unsigned
type that holds it. The page turns state changes into agent states by scanning the
events from a checkpoint (a copy of every agent's state, every 32,768 events), so
seeking anywhere costs at most one checkpoint's events.
"""

from __future__ import annotations

import base64
import json
import re
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wospp_des.analysis.swarm_view import STATE_COLOURS
from wospp_des.engine.trace import EVENT_KINDS
from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.analysis.replay import Replay

__all__ = ["COLOURS", "MAX_SAMPLES", "encode", "page_html", "write_page"]

#: Colours of the page, as CSS hex: the states in the paper's colours (those of the
#: pictures, :data:`~wospp_des.analysis.swarm_view.STATE_COLOURS`), the broadcast
#: halo (the pictures' trail colour), lost pings and the links.
COLOURS = {
    "inactive": "#000000",
    "active": "#ff0000",
    "refractory": "#008000",
    "failed": "#d3d3d3",
    "broadcast": "#ffd700",
    "hear": "#ffa500",
    "lost": "#c000c0",
    "link": "#d0d0d0",
    "one_way": "#7090c0",
}
assert set(STATE_COLOURS) <= set(COLOURS)

#: Most points of a metric series drawn (longer series are thinned evenly).
MAX_SAMPLES = 4_000


def _b64(values: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype=dtype).tobytes()).decode("ascii")


def _unsigned(top: int) -> str:
    """The narrowest little-endian unsigned type holding 0..top."""
    return "<u1" if top < 2**8 else "<u2" if top < 2**16 else "<u4"


def _column(values: np.ndarray) -> dict[str, Any]:
    top = int(values.max()) if values.size else 0
    dtype = _unsigned(top)
    return {"type": {"<u1": "u8", "<u2": "u16", "<u4": "u32"}[dtype], "data": _b64(values, dtype)}


def encode(replay: Replay) -> dict[str, Any]:
    """The page's data block: a JSON-ready dict of the replay (see the module docstring)."""
    instants, counts = np.unique(replay.time, return_counts=True)
    metrics = []
    for name, (t, v) in replay.metrics.items():
        step = max(1, -(-t.size // MAX_SAMPLES))
        metrics.append({"name": name, "t": _b64(t[::step], "<f8"), "v": _b64(v[::step], "<f8")})
    return {
        "version": 1,
        "run_id": replay.run_id,
        "title": replay.title,
        "agents": [a if isinstance(a, int | str) else str(a) for a in replay.agents],
        "x": _b64(replay.x, "<f8"),
        "y": _b64(replay.y, "<f8"),
        "layout": replay.layout,
        "edges": _column(replay.edges.reshape(-1)),
        "one_way": _b64(replay.one_way.astype(np.uint8), "<u1"),
        "kinds": list(EVENT_KINDS),
        "instant_time": _b64(instants, "<f8"),
        "instant_count": _b64(counts, "<u4"),
        "agent": _column(replay.agent),
        "kind": _b64(replay.kind, "<u1"),
        "sender": _column(replay.sender + 1),
        "wave": _column(replay.wave + 1),
        "wave_initiator": _column(replay.wave_initiator),
        "wave_start": _b64(replay.wave_start, "<f8"),
        "horizon": replay.horizon,
        "n_events": int(replay.time.size),
        "metrics": metrics,
        "notes": list(replay.notes),
        "colours": COLOURS,
    }


def _asset(name: str) -> str:
    return resources.files("wospp_des.analysis").joinpath("replay_assets", name).read_text("utf-8")


def page_html(replay: Replay) -> str:
    """The whole page as one HTML string."""
    data = json.dumps(encode(replay), separators=(",", ":"), allow_nan=False)
    data = data.replace("</", "<\\/")  # a node id cannot end the script element
    title = replay.title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    values = {
        "STYLE": _asset("replay.css"),
        "CODE": _asset("replay.js").replace("</", "<\\/"),
        "TITLE": title,
        "DATA": data,
    }
    # one pass: text put in is never searched for markers again
    return re.sub(
        r"/\*(STYLE|CODE|TITLE|DATA)\*/", lambda m: values[m.group(1)], _asset("replay.html")
    )


def write_page(replay: Replay, out: str | Path) -> Path:
    """Write the page of ``replay`` to ``out`` (an ``.html`` file); returns the path."""
    path = Path(out)
    if path.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(f"{str(path)!r}: the replay page is an .html file")
    try:
        path.write_text(page_html(replay), encoding="utf-8")
    except OSError as exc:
        raise ConfigError(
            f"cannot write the page: {exc.strerror or exc}", source=str(path)
        ) from None
    return path
