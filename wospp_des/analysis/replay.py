"""One run of a results directory, gathered for the replay page.

:func:`write_replay` reads a run's trace (``traces.parquet``) and metric series
(``metrics.parquet``), rebuilds its topology from the config copy (``experiment.toml``)
for the agents' positions and links, and writes the page
(:mod:`wospp_des.analysis.replay_page`). :func:`load_replay` gives the gathered
:class:`Replay` without writing it.

Limits (a run over them is shown in part; the page and :attr:`Replay.notes` say what
was left out):

* :data:`MAX_EVENTS` events: the ``hear`` and ``busy`` events are left out first (they
  change no state); if that is not enough, the replay ends at the last instant whose
  events fit.
* :data:`MAX_EDGES` links drawn: beyond it no link is drawn.
* :data:`MAX_AGENTS` agents: a larger run is refused.

Positions are the topology's ``pos`` at the start; a graph without positions is laid
out (:func:`layout`). Agents that move (the locomotion primitives) are shown where they
started: a results directory does not store positions over time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
import pandas as pd

from wospp_des.engine.trace import EVENT_KINDS
from wospp_des.errors import ConfigError

__all__ = [
    "MAX_AGENTS",
    "MAX_EDGES",
    "MAX_EVENTS",
    "Replay",
    "layout",
    "load_replay",
    "write_replay",
]

#: Most events a page holds (about 8 bytes each in the page).
MAX_EVENTS = 1_000_000
#: Most links a page draws.
MAX_EDGES = 1_000_000
#: Most agents a page shows.
MAX_AGENTS = 100_000
#: Events that change no agent's state: the first left out of a run over the limit.
QUIET_KINDS = ("hear", "busy")
#: Graphs up to this many nodes get a spring layout; larger ones a circle.
SPRING_LIMIT = 2_000

_TRACE_HINT = (
    "set traces = true in the config's [output] section and run it again "
    "(wospp run CONFIG --out DIR)"
)


@dataclass
class Replay:
    """What the replay page shows of one run (agent and event columns are indices).

    Attributes
    ----------
    run_id, title
        The run and a one-line description of it.
    agents
        Node ids, in index order.
    x, y
        Position of each agent (float64).
    edges
        ``(m, 2)`` agent indices of the links drawn; ``one_way[k]`` is True for a link
        of a directed graph without its reverse (pings go from ``edges[k, 0]`` only).
    time, agent, kind, sender, wave
        One entry per event, sorted by time (ties in trace order): the time, the agent
        index, the code of the event kind (index into :data:`EVENT_KINDS`), the
        sender's index (-1: none) and the index of its wave (-1: none).
    wave_initiator, wave_start
        Per wave: the initiator's agent index and the start time.
    horizon
        End of the replay: the run's horizon, or the last instant kept.
    metrics
        Metric name to ``(time, value)`` arrays.
    notes
        What was left out, in words (empty when the run is shown whole).
    layout
        ``"positions"`` or the layout used for a graph without them.
    """

    run_id: str
    title: str
    agents: list[Any]
    x: np.ndarray
    y: np.ndarray
    edges: np.ndarray
    one_way: np.ndarray
    time: np.ndarray
    agent: np.ndarray
    kind: np.ndarray
    sender: np.ndarray
    wave: np.ndarray
    wave_initiator: np.ndarray
    wave_start: np.ndarray
    horizon: float
    metrics: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    layout: str = "positions"


def write_replay(
    results: str | Path,
    out: str | Path,
    run_id: str | None = None,
    *,
    max_events: int = MAX_EVENTS,
) -> Replay:
    """Write the replay page of one run of a results directory to ``out`` (HTML).

    Parameters
    ----------
    results
        A results directory written with traces (``[output] traces = true``).
    out
        The HTML file to write (one self-contained file: nothing is fetched).
    run_id
        The run (default: the first run with a trace, in ``runs`` order).
    max_events
        Most events the page holds (:data:`MAX_EVENTS`; see the module docstring).

    Returns
    -------
    Replay
        What the page shows; its :attr:`~Replay.notes` say what was left out.

    Raises
    ------
    ConfigError
        Not a results directory, no such run, no trace, or a run too large to show.
    """
    from wospp_des.analysis.replay_page import write_page

    replay = load_replay(results, run_id, max_events=max_events)
    write_page(replay, out)
    return replay


def load_replay(
    results: str | Path, run_id: str | None = None, *, max_events: int = MAX_EVENTS
) -> Replay:
    """Gather one run of a results directory for the replay page (see :func:`write_replay`)."""
    folder = Path(results)
    runs = _runs(folder)
    rid = _pick_run(folder, runs, run_id)
    trace = _trace(folder, rid)
    graph = _graph(folder, rid)
    row = runs[runs["run_id"] == rid].iloc[0]
    horizon = float(row["horizon"]) if pd.notna(row.get("horizon")) else float("nan")
    replay = _assemble(rid, graph, trace, horizon, max_events)
    replay.title = _title(row)
    replay.metrics = _metrics(folder, rid)
    return replay


def layout(graph: nx.Graph) -> tuple[dict[Any, tuple[float, float]], str]:
    """Positions for a graph: its ``pos``, or a layout when a node has none.

    Returns the positions by node and ``"positions"``, ``"spring layout"`` (up to
    :data:`SPRING_LIMIT` nodes; seeded, so the same graph is laid out the same way) or
    ``"circular layout"``.
    """
    pos = nx.get_node_attributes(graph, "pos")
    if len(pos) == graph.number_of_nodes():
        return {n: (float(p[0]), float(p[1])) for n, p in pos.items()}, "positions"
    if graph.number_of_nodes() <= SPRING_LIMIT:
        laid = nx.spring_layout(graph.to_undirected(as_view=True), seed=0)
        name = "spring layout"
    else:
        laid = nx.circular_layout(graph)
        name = "circular layout"
    return {n: (float(p[0]), float(p[1])) for n, p in laid.items()}, name


# -- reading -----------------------------------------------------------------------------
def _runs(folder: Path) -> pd.DataFrame:
    path = folder / "runs.parquet"
    if not folder.is_dir():
        raise ConfigError("not a results directory (no such folder)", source=str(folder))
    if not path.exists():
        raise ConfigError("not a results directory: missing runs.parquet", source=str(folder))
    try:
        return pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several unrelated types
        raise ConfigError(f"cannot read Parquet table: {exc}", source=str(path)) from exc


def _trace_parts(folder: Path) -> dict[str, Path]:
    """The trace part of each run that has one (``part-<run_id>.parquet``)."""
    base = folder / "traces.parquet"
    if not base.is_dir():
        return {}
    parts = {}
    for part in sorted(base.glob("part-*.parquet")):
        rid = part.stem.removeprefix("part-")
        if rid != "0-schema":
            parts[rid] = part
    return parts


def _pick_run(folder: Path, runs: pd.DataFrame, run_id: str | None) -> str:
    parts = _trace_parts(folder)
    ids = [str(r) for r in runs["run_id"]]
    if run_id is not None:
        if run_id not in ids:
            shown = ", ".join(ids[:5]) + (", ..." if len(ids) > 5 else "")
            raise ConfigError(f"--run: no run {run_id!r} (runs: {shown})", source=str(folder))
        if run_id not in parts:
            raise ConfigError(
                f"run {run_id} has no trace (traces.parquet); {_TRACE_HINT}", source=str(folder)
            )
        return run_id
    for rid in ids:
        if rid in parts:
            return rid
    raise ConfigError(f"no run has a trace (traces.parquet); {_TRACE_HINT}", source=str(folder))


def _trace(folder: Path, rid: str) -> pd.DataFrame:
    import pyarrow.parquet as pq

    path = _trace_parts(folder)[rid]
    columns = ["time", "agent", "event", "sender", "wave_initiator", "wave_start"]
    try:
        return pq.read_table(path, columns=columns).to_pandas()
    except Exception as exc:  # pyarrow raises several unrelated types
        raise ConfigError(f"cannot read the run's trace: {exc}", source=str(path)) from exc


def _graph(folder: Path, rid: str) -> nx.Graph:
    """The run's topology, rebuilt from the config copy with the run's seed."""
    from wospp_des.engine.rng import topology_rng
    from wospp_des.experiment.validate import parse_config
    from wospp_des.topology import build_topology

    copy = folder / "experiment.toml"
    if not copy.is_file():
        raise ConfigError(
            "the config copy experiment.toml is missing: cannot rebuild the topology",
            source=str(folder),
        )
    text = copy.read_text(encoding="utf-8")
    errors = []
    # Relative topology files resolve against the config's folder: the copy's folder
    # first, then the working directory (where `wospp run` usually ran).
    for path in (copy, None):
        try:
            exp = parse_config(text, path=path, allow_import=False, dry_run=True)
            spec = next(s for s in exp.runs() if s.run_id == rid)
            base = Path(spec.base_dir) if spec.base_dir is not None else None
            return build_topology(
                spec.config["topology"], rng=topology_rng(spec.seed), base_dir=base
            )
        except ConfigError as exc:
            errors.append(str(exc))
        except StopIteration:
            errors.append(f"run {rid} is not a run of the config copy")
    raise ConfigError(
        f"cannot rebuild the run's topology from experiment.toml: {errors[-1]} (a "
        "relative topology path is looked up from the results folder, then from the "
        "working directory: run wospp view where wospp run ran)",
        source=str(folder),
    )


def _metrics(folder: Path, rid: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    import pyarrow.parquet as pq

    base = folder / "metrics.parquet"
    part = base / f"part-{rid}.parquet"
    try:
        if part.is_file():
            table = pq.read_table(part, columns=["time", "metric", "value"]).to_pandas()
        elif base.exists():
            table = pd.read_parquet(base, filters=[("run_id", "==", rid)])
        else:
            return {}
    except Exception:  # a damaged metrics table: the page goes without series
        return {}
    out = {}
    for name, rows in table.groupby("metric", sort=False):
        rows = rows.sort_values("time", kind="stable")
        out[str(name)] = (
            rows["time"].to_numpy(dtype=np.float64),
            pd.to_numeric(rows["value"], errors="coerce").to_numpy(dtype=np.float64),
        )
    return out


def _title(row: pd.Series) -> str:
    bits = [str(row.get("primitive", "")), f"run {row['run_id']}"]
    if "topology.kind" in row and pd.notna(row["topology.kind"]):
        bits.append(f"topology {row['topology.kind']}")
    for key in ("n_agents", "seed", "channel.p_loss"):
        if key in row and pd.notna(row[key]):
            bits.append(f"{key} {row[key]}")
    return ", ".join(b for b in bits if b)


# -- assembling --------------------------------------------------------------------------
def _assemble(
    rid: str, graph: nx.Graph, trace: pd.DataFrame, horizon: float, max_events: int
) -> Replay:
    n = graph.number_of_nodes()
    if n > MAX_AGENTS:
        raise ConfigError(
            f"run {rid} has {n:,} agents; the replay page shows at most {MAX_AGENTS:,}"
        )
    agents = list(graph.nodes())
    pos, how = layout(graph)
    x = np.array([pos[a][0] for a in agents], dtype=np.float64)
    y = np.array([pos[a][1] for a in agents], dtype=np.float64)
    notes: list[str] = []
    index = {a: i for i, a in enumerate(agents)}
    edges, one_way = _edges(graph, index, notes)

    trace = trace.sort_values("time", kind="stable")
    kind = pd.Categorical(trace["event"].astype(str), categories=EVENT_KINDS).codes
    time = trace["time"].to_numpy(dtype=np.float64)
    keep = np.ones(time.size, dtype=bool)
    if time.size > max_events:
        quiet = np.isin(kind, [EVENT_KINDS.index(k) for k in QUIET_KINDS])
        keep = ~quiet
        notes.append(
            f"{int(quiet.sum()):,} hear/busy events left out (the run has {time.size:,} "
            f"events; a page holds at most {max_events:,})"
        )
        if keep.sum() > max_events:
            kept_times = time[keep]
            cut = kept_times[max_events]  # first time that does not fit whole
            keep &= time < cut
            horizon = float(time[keep].max()) if keep.any() else 0.0
            notes.append(f"events from t = {cut:g} on left out: the replay ends at t = {horizon:g}")
    sel = trace[keep]
    agent = _indices(sel["agent"], index)
    if (agent < 0).any():
        stranger = sel["agent"].iloc[int(np.argmax(agent < 0))]
        raise ConfigError(
            f"run {rid}: the trace names agent {stranger}, which the topology rebuilt "
            "from experiment.toml does not have (did a topology file change?)"
        )
    w0 = _indices(sel["wave_initiator"], index)
    ws = sel["wave_start"].to_numpy(dtype=np.float64)
    has_wave = w0 >= 0
    wave = np.full(w0.size, -1, dtype=np.int64)
    pairs = np.column_stack([w0[has_wave].astype(np.float64), ws[has_wave]])
    uniques, codes = np.unique(pairs.reshape(-1, 2), axis=0, return_inverse=True)
    wave[has_wave] = codes.reshape(-1)
    wave_initiator = uniques[:, 0].astype(np.int64)
    wave_start = uniques[:, 1].astype(np.float64)
    if not np.isfinite(horizon):
        horizon = float(time.max()) if time.size else 0.0
    return Replay(
        run_id=rid,
        title="",
        agents=agents,
        x=x,
        y=y,
        edges=edges,
        one_way=one_way,
        time=time[keep],
        agent=agent,
        kind=kind[keep].astype(np.int8),
        sender=_indices(sel["sender"], index),
        wave=wave,
        wave_initiator=wave_initiator,
        wave_start=wave_start,
        horizon=horizon,
        notes=notes,
        layout=how,
    )


def _indices(column: pd.Series, index: dict[Any, int]) -> np.ndarray:
    """Agent indices of a node-id column (-1 where missing or not a node of the graph)."""
    ids = list(index)
    if pd.api.types.is_numeric_dtype(column.dtype) and all(type(a) is int for a in ids):
        nodes = np.array(ids, dtype=np.int64)  # integer ids: look them up sorted
        order = np.argsort(nodes, kind="stable")
        values = pd.to_numeric(column).to_numpy(dtype=np.float64, na_value=np.nan)
        at = np.clip(np.searchsorted(nodes[order], values), 0, len(ids) - 1)
        return np.where(nodes[order][at] == values, order[at], -1).astype(np.int64)
    text = np.array([_node(v) for v in column.to_numpy(dtype=object)], dtype=object).astype(str)
    uniq, inverse = np.unique(text, return_inverse=True)
    by_text = {str(a): i for a, i in index.items()}
    lookup = np.array([by_text.get(u, -1) for u in uniq], dtype=np.int64)
    return lookup[inverse] if text.size else np.empty(0, dtype=np.int64)


def _node(value: Any) -> Any:
    """A node id as the graph has it (a float column's 3.0 is node 3; missing: None)."""
    if value is None or (isinstance(value, float) and np.isnan(value)) or value is pd.NA:
        return None
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def _edges(
    graph: nx.Graph, index: dict[Any, int], notes: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    pairs, one_way = [], []
    directed = graph.is_directed()
    for u, v in graph.edges():
        if u == v:
            continue
        back = directed and graph.has_edge(v, u)
        if back and index[u] > index[v]:
            continue  # a two-way link of a directed graph is drawn once
        pairs.append((index[u], index[v]))
        one_way.append(directed and not back)
    if len(pairs) > MAX_EDGES:
        notes.append(f"{len(pairs):,} links not drawn (a page draws at most {MAX_EDGES:,})")
        pairs, one_way = [], []
    edges = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    return edges, np.array(one_way, dtype=bool)
