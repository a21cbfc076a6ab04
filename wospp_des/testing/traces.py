"""Reading traces for tests: from a Result, a DataFrame or a stored ``traces.parquet``.

A *trace source* is any of

- a :class:`~wospp_des.engine.simulation.Result` (its ``trace``; run with ``trace=True``),
- a trace DataFrame (in memory, or read from a results directory; with or without a
  ``run_id`` column),
- the path of a stored ``traces.parquet`` (file or dataset folder) or of the results
  directory that holds it,
- the ``Results`` of :func:`wospp_des.analysis.load_results` (its ``traces``).

Stored traces differ from in-memory ones in their dtypes (``sender`` is a float with
NaN for none, ``event`` a string); :func:`load_trace` makes them alike, so the same
assertion reads both. A trace of several runs is split by ``run_id``
(:func:`runs_of`), and each run is checked on its own.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["STATES", "events", "load_trace", "plain", "runs_of", "state_intervals"]

#: Agent states, as :func:`state_intervals` names them.
STATES = ("inactive", "active", "refractory", "failed")

#: The state an agent is in after each kind of event (events not listed change nothing).
_STATE_AFTER = {
    "initiate": "active",
    "relay": "active",
    "broadcast": "refractory",
    "inactive": "inactive",
    "silent": "inactive",
    "fail": "failed",
    "join": "inactive",
}


def plain(value: Any) -> str:
    """A value as a message shows it: ``1`` for ``np.int64(1)``, ``4`` for ``4.0``.

    Strings keep their quotes (``'a'``), missing values read ``none``.
    """
    if value is None:
        return "none"
    if hasattr(value, "item") and not isinstance(value, str | bytes):
        value = value.item()
    if isinstance(value, float):
        if math.isnan(value):
            return "none"
        return str(int(value)) if value.is_integer() else repr(value)
    if isinstance(value, str):
        return repr(value)
    try:
        import pandas as pd

        if pd.isna(value):
            return "none"
    except (TypeError, ValueError):
        pass
    return str(value)


def _read_parquet(path: Path) -> pd.DataFrame:
    import pandas as pd

    if path.is_dir() and (path / "traces.parquet").exists():
        path = path / "traces.parquet"
    if not path.exists():
        raise FileNotFoundError(f"{path}: file not found (a traces.parquet or its directory)")
    return pd.read_parquet(path)


def load_trace(source: Any) -> pd.DataFrame:
    """The trace of a source (see the module notes), with in-memory dtypes.

    ``event`` becomes the categorical of the in-memory trace, and ``sender`` and
    ``wave_initiator`` nullable integers where every id is an integer. Rows stay in
    their order.
    """
    import numpy as np
    import pandas as pd

    from wospp_des.engine.trace import EVENT_KINDS

    if isinstance(source, str | Path):
        df = _read_parquet(Path(source))
    elif isinstance(source, pd.DataFrame):
        df = source
    elif hasattr(source, "trace"):
        if source.trace is None:
            raise ValueError("this result has no trace: run with trace=True")
        df = source.trace
    elif hasattr(source, "traces") and hasattr(source, "runs"):  # analysis.load_results
        if source.traces is None:
            raise ValueError("these results have no traces: run with traces = true in [output]")
        df = source.traces
    else:
        raise TypeError(f"not a trace source: {type(source).__name__}")
    missing = [c for c in ("time", "agent", "event", "sender") if c not in df.columns]
    if missing:
        raise ValueError(f"not a trace: no column {', '.join(missing)}")
    df = df.copy()
    if not isinstance(df["event"].dtype, pd.CategoricalDtype):
        df["event"] = pd.Categorical(df["event"].astype(str), categories=EVENT_KINDS)
    for col in ("agent", "sender", "wave_initiator"):
        if col not in df.columns or df[col].dtype == "Int64":
            continue
        values = pd.to_numeric(df[col], errors="coerce")
        known = values.notna()
        if (known == df[col].notna()).all() and np.all(np.mod(values[known], 1) == 0):
            df[col] = values.astype("Int64")  # a stored trace marks "no sender" with NaN
    return df


def runs_of(source: Any) -> Iterator[tuple[Any, pd.DataFrame]]:
    """``(run_id, trace)`` for each run of a source; ``run_id`` is None without one."""
    df = load_trace(source)
    if "run_id" not in df.columns:
        yield None, df
        return
    for run_id, rows in df.groupby("run_id", sort=False, observed=True):
        yield run_id, rows.reset_index(drop=True)


def one_run(source: Any, run_id: Any = None) -> pd.DataFrame:
    """The trace of one run: the only one, or the run ``run_id`` of a stored trace."""
    runs = dict(runs_of(source))
    if run_id is not None:
        if run_id not in runs:
            raise KeyError(f"run {run_id!r} is not in this trace")
        return runs[run_id]
    if len(runs) > 1:
        raise ValueError(f"this trace holds {len(runs)} runs: pass run_id=")
    return next(iter(runs.values()))


def events(
    source: Any,
    *,
    agent: Any = None,
    event: str | Iterable[str] | None = None,
    run_id: Any = None,
) -> list[tuple]:
    """Trace rows as ``(time, agent, event, sender)`` tuples, optionally filtered.

    Handy for exact comparisons: ``assert events(tr, agent=1) == [(0.0, 1, "initiate",
    None), ...]``. Values are plain Python values; ``sender`` is ``None`` where the row
    has none. ``run_id`` picks one run of a stored trace of several.
    """
    import pandas as pd

    df = one_run(source, run_id)
    if agent is not None:
        df = df[df["agent"] == agent]
    if event is not None:
        kinds = [event] if isinstance(event, str) else list(event)
        df = df[df["event"].isin(kinds)]

    def py(v: Any) -> Any:
        if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
            return None
        return v.item() if hasattr(v, "item") else v

    return [
        (float(t), py(a), str(e), py(s))
        for t, a, e, s in zip(df["time"], df["agent"], df["event"], df["sender"], strict=True)
    ]


def state_intervals(
    source: Any, *, horizon: float | None = None, agents: Iterable[Any] | None = None
) -> pd.DataFrame:
    """Each agent's states over time, as intervals: columns ``agent, state, start, end``.

    States are ``inactive``, ``active``, ``refractory`` and ``failed`` (:data:`STATES`),
    read from the trace as the pictures read them (``initiate``/``relay`` -> active,
    ``broadcast`` -> refractory, ``inactive``/``silent``/``join`` -> inactive, ``fail``
    -> failed until a ``join``). Every agent starts inactive at time 0. An interval is
    ``[start, end)``; an Initiate that goes silent at once gives an active interval of
    length 0. The last interval of each agent ends at ``horizon``: the run's horizon
    for a Result, else the time of the trace's last event. Agents with no event at
    all are listed (inactive throughout) when ``agents`` names them; a Result lists
    its own. With a ``run_id`` column (a stored trace of several runs) the table gains
    a ``run_id`` column.
    """
    import pandas as pd

    if horizon is None and hasattr(source, "summary"):
        horizon = float(source.summary.get("horizon", math.nan))
    if agents is None and hasattr(source, "agents") and hasattr(source.agents, "columns"):
        agents = source.agents["agent"].tolist()
    frames = []
    for run_id, trace in runs_of(source):
        end_of_run = float(trace["time"].max()) if horizon is None else float(horizon)
        if math.isnan(end_of_run):
            end_of_run = 0.0
        rows: list[tuple] = []
        seen = set()
        kinds = trace["event"].astype(str).to_numpy()
        times = trace["time"].to_numpy(dtype=float)
        for key, idx in trace.groupby("agent", sort=False, observed=True).indices.items():
            agent = key.item() if hasattr(key, "item") else key
            seen.add(agent)
            state, start = "inactive", 0.0
            for i in idx:
                k = kinds[i]
                new = _STATE_AFTER.get(k)
                if new is None or (state == "failed" and k != "join") or new == state:
                    continue
                t = float(times[i])
                rows.append((agent, state, start, t))
                state, start = new, t
            rows.append((agent, state, start, end_of_run))
        rows += [(a, "inactive", 0.0, end_of_run) for a in agents or () if a not in seen]
        df = pd.DataFrame(rows, columns=["agent", "state", "start", "end"])
        df = df[~((df["start"] == df["end"]) & (df["state"] == "inactive"))]
        if run_id is not None:
            df.insert(0, "run_id", run_id)
        frames.append(df)
    out = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    if out.empty:
        return pd.DataFrame(columns=["agent", "state", "start", "end"])
    out["state"] = pd.Categorical(out["state"], categories=STATES)
    if all(isinstance(a, int) for a in out["agent"]):
        out["agent"] = out["agent"].astype("Int64")
    sort = ["run_id", "agent", "start"] if "run_id" in out.columns else ["agent", "start"]
    return out.sort_values(sort, kind="stable", ignore_index=True)
