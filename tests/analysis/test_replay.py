"""The replay page's data (``wospp view``): what it holds, what it leaves out, bad input.

The page's data block is decoded here in Python and compared with the trace as stored;
the page's drawing is checked in a real browser by ``test_replay_browser.py``.
"""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pandas as pd
import pytest

import wospp_des as w
from wospp_des.analysis.replay import load_replay, write_replay
from wospp_des.cli.main import main
from wospp_des.errors import ConfigError


def _config(name: str, traces: bool, topology: dict | None = None) -> dict:
    return {
        "experiment": {"name": name, "seeds": 2, "horizon": "4 tp_max", "sample_every": 10},
        "primitive": {"name": "synchronization"},
        "params": {"t_ref": 10, "tp_max": 50},
        "topology": topology or {"kind": "random_disc", "n": 12, "radius": 1.6},
        "channel": {"p_loss": 0.3},
        "output": {"traces": traces},
    }


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "traced"
    w.run_config(_config("traced", True), out)
    return out


def _block(html: str) -> dict:
    body = re.search(r'<script id="replay-data" type="application/json">(.*?)</script>', html, re.S)
    assert body is not None
    return json.loads(body.group(1))


def _array(entry, dtype=None) -> np.ndarray:
    if isinstance(entry, dict):
        dtype = {"u8": "<u1", "u16": "<u2", "u32": "<u4"}[entry["type"]]
        entry = entry["data"]
    return np.frombuffer(base64.b64decode(entry), dtype=dtype)


def test_the_page_holds_the_run_trace_event_by_event(traced, tmp_path):
    runs = pd.read_parquet(traced / "runs.parquet")
    rid = str(runs["run_id"].iloc[1])
    page = tmp_path / "page.html"
    replay = write_replay(traced, page, rid)
    data = _block(page.read_text())
    trace = pd.read_parquet(traced / "traces.parquet")
    trace = trace[trace["run_id"] == rid].sort_values("time", kind="stable")
    ids = data["agents"]
    counts = _array(data["instant_count"], "<u4")
    times = np.repeat(_array(data["instant_time"], "<f8"), counts)
    kinds = np.array(data["kinds"])[_array(data["kind"], "<u1")]
    agents = np.array(ids)[_array(data["agent"])]
    sender = _array(data["sender"]).astype(int)
    senders = [ids[s - 1] if s else None for s in sender]
    assert data["run_id"] == rid and not data["notes"] and replay.notes == []
    np.testing.assert_array_equal(times, trace["time"].to_numpy())
    assert list(kinds) == list(trace["event"].astype(str))
    assert list(agents) == list(trace["agent"])
    expected = [None if pd.isna(s) else int(s) for s in trace["sender"]]
    assert senders == expected
    # waves: initiator and start of each event's wave
    wave = _array(data["wave"]).astype(int)
    wi = np.array(ids)[_array(data["wave_initiator"])]
    ws = _array(data["wave_start"], "<f8")
    assert (wave > 0).all()  # every event of synchronisation belongs to a wave
    assert list(wi[wave - 1]) == list(trace["wave_initiator"])
    np.testing.assert_array_equal(ws[wave - 1], trace["wave_start"].to_numpy())
    # the metric series of the run, and the horizon
    metrics = pd.read_parquet(traced / "metrics.parquet")
    dphi = metrics[(metrics["run_id"] == rid) & (metrics["metric"] == "dphi_max")]
    (series,) = data["metrics"]
    np.testing.assert_array_equal(_array(series["v"], "<f8"), dphi["value"].to_numpy())
    assert data["horizon"] == float(runs["horizon"].iloc[1]) == 200


def test_positions_and_links_are_the_run_topology(traced):
    from wospp_des.engine.rng import topology_rng
    from wospp_des.topology import build_topology

    runs = pd.read_parquet(traced / "runs.parquet")
    rid, seed = str(runs["run_id"].iloc[0]), int(runs["seed"].iloc[0])
    graph = build_topology(_config("x", True)["topology"], rng=topology_rng(seed))
    replay = load_replay(traced, rid)
    assert replay.layout == "positions" and replay.agents == list(graph.nodes())
    for i, a in enumerate(replay.agents):
        assert (replay.x[i], replay.y[i]) == tuple(graph.nodes[a]["pos"])
    drawn = {frozenset((replay.agents[u], replay.agents[v])) for u, v in replay.edges}
    assert drawn == {frozenset(e) for e in graph.edges()}
    assert not replay.one_way.any()
    assert len(graph.edges()) == int(runs["n_edges"].iloc[0])


def test_one_way_links_of_a_directed_graph_without_positions(tmp_path):
    links = tmp_path / "links.txt"
    links.write_text("0 1\n1 0\n1 2\n2 3\n3 0\n")  # 0-1 both ways, the rest one way
    topology = {"kind": "edgelist", "path": str(links), "directed": True}
    out = tmp_path / "res"
    w.run_config(_config("directed", True, topology), out)
    replay = load_replay(out)
    pairs = {
        (replay.agents[u], replay.agents[v]): bool(o)
        for (u, v), o in zip(replay.edges, replay.one_way, strict=True)
    }
    assert pairs == {(0, 1): False, (1, 2): True, (2, 3): True, (3, 0): True}
    assert replay.layout == "spring layout"
    assert len(set(zip(replay.x, replay.y, strict=True))) == 4  # four distinct places


def test_a_run_over_the_event_limit_loses_hear_and_busy_first_then_its_end(traced, tmp_path):
    full = load_replay(traced)
    quiet = np.isin(full.kind, [1, 6])  # hear, busy
    loud = int((~quiet).sum())
    some = load_replay(traced, max_events=loud)  # room for every state event
    assert some.time.size == loud and some.horizon == full.horizon
    assert "hear/busy events left out" in some.notes[0] and len(some.notes) == 1
    few = load_replay(traced, max_events=loud // 2)
    assert few.time.size <= loud // 2 and few.horizon < full.horizon
    assert "the replay ends at" in few.notes[-1]
    # whole instants only: every kept instant has all its (state) events
    cut = full.time[~quiet]
    assert few.time.size == int((cut <= few.horizon).sum())
    page = tmp_path / "few.html"
    assert main(["view", str(traced), "-o", str(page), "--max-events", str(loud // 2)]) == 0
    assert _block(page.read_text())["notes"] == few.notes


def test_view_says_on_stderr_what_was_left_out(traced, tmp_path, capsys):
    page = tmp_path / "cut.html"
    assert main(["view", str(traced), "-o", str(page), "--max-events", "10"]) == 0
    captured = capsys.readouterr()
    assert "not shown whole" in captured.err and "hear/busy events left out" in captured.err
    assert "the replay ends at" in captured.err
    assert f"wrote {page}" in captured.out


def test_a_run_without_a_trace_is_refused_with_how_to_record_one(tmp_path, capsys):
    out = tmp_path / "untraced"
    w.run_config(_config("untraced", False), out)
    assert main(["view", str(out), "-o", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "no run has a trace" in err and "traces = true" in err and "[output]" in err
    assert not (tmp_path / "x.html").exists()
    with pytest.raises(ConfigError, match="traces = true"):
        write_replay(out, tmp_path / "x.html")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--run", "nosuchrun"], "no run 'nosuchrun'"),
        (["--max-events", "0"], "--max-events must be >= 1"),
    ],
)
def test_bad_options_exit_2(traced, tmp_path, capsys, argv, message):
    assert main(["view", str(traced), "-o", str(tmp_path / "p.html"), *argv]) == 2
    assert message in capsys.readouterr().err


def test_bad_output_and_folder_exit_2(traced, tmp_path, capsys):
    assert main(["view", str(traced), "-o", str(tmp_path / "p.png")]) == 2
    assert "supported formats: .html" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "nothing"), "-o", str(tmp_path / "p.html")]) == 2
    assert "not a results directory" in capsys.readouterr().err


def test_the_page_names_no_url_and_escapes_its_data(traced, tmp_path):
    page = tmp_path / "page.html"
    write_replay(traced, page)
    html = page.read_text()
    assert not re.search(r"https?://", html), "the page must fetch nothing"
    assert not re.search(r"<(link|img|iframe)\b|\bsrc=", html)
    assert html.count("</script>") == 2  # the data block and the code, nothing else


def test_a_topology_file_that_cannot_be_found_is_named(tmp_path, monkeypatch, capsys):
    links = tmp_path / "cfg" / "links.txt"
    links.parent.mkdir()
    links.write_text("0 1\n1 2\n2 0\n")
    monkeypatch.chdir(links.parent)  # the run resolves links.txt here
    out = tmp_path / "res"
    w.run_config(_config("rel", True, {"kind": "edgelist", "path": "links.txt"}), out)
    assert len(load_replay(out).agents) == 3  # found from the working directory
    monkeypatch.chdir(tmp_path)
    assert main(["view", str(out), "-o", str(tmp_path / "p.html")]) == 2
    err = capsys.readouterr().err
    assert "links.txt" in err and "where wospp run ran" in err


def test_a_topology_file_changed_since_the_run_is_refused(tmp_path, capsys):
    links = tmp_path / "links.txt"
    links.write_text("0 1\n1 2\n2 3\n3 0\n")
    out = tmp_path / "res"
    w.run_config(_config("changed", True, {"kind": "edgelist", "path": str(links)}), out)
    links.write_text("0 1\n1 2\n2 0\n")  # agent 3 is gone
    assert main(["view", str(out), "-o", str(tmp_path / "p.html")]) == 2
    assert "names agent 3" in capsys.readouterr().err
