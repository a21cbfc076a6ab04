"""Outcomes (leader_found, synced, time_to_* up to the horizon) and the re-entry warning.

The leader-election cases use the Intel lab deployment with delay 1, where circulating
waves retire every candidate in some seeds (docs/waves.md); the expected times are
read from the trace, independently of the primitive's own bookkeeping.
"""

from __future__ import annotations

import math
import re

import networkx as nx
import pandas as pd
import pytest

from wospp_des import ChannelSpec, Params, Simulation
from wospp_des.cli.main import main
from wospp_des.cli.run import format_overview, reentry_warning
from wospp_des.primitives import LeaderElection, Synchronization
from wospp_des.topology import load_dataset


def intel_lab_election(seed: int):
    sim = Simulation(
        load_dataset("intel_lab"),
        LeaderElection,
        params=Params(t_ref=10, tp_max=100),
        channel=ChannelSpec(delay=1),
        seed=seed,
        trace=True,
    )
    return sim.run("10 tp_max")


def one_candidate_times(res) -> tuple[float, float]:
    """From the trace: first time one candidate was left, and the time of the last change.

    Every agent starts as a candidate and stops at its first relay, so the count after
    each first relay is N minus the number of agents that have relayed.
    """
    relays = res.trace[res.trace["event"] == "relay"]
    first = relays.groupby("agent")["time"].min().sort_values(kind="stable")
    n = res.summary["n_agents"]
    counts = n - pd.Series(range(1, len(first) + 1), index=first.values)
    ones = counts[counts == 1]
    return (float(ones.index[0]) if len(ones) else math.nan), float(first.max())


def test_time_to_one_leader_is_nan_when_a_later_relay_took_the_last_candidate():
    res = intel_lab_election(7)
    first_one, _ = one_candidate_times(res)
    assert not math.isnan(first_one)  # there was a moment with one candidate ...
    assert res.summary["candidates_final"] == 0  # ... that a re-entered wave ended
    assert res.summary["reentries"] > 0
    assert res.summary["leader_found"] is False
    assert math.isnan(res.summary["time_to_one_leader"])
    assert res.summary["leader"] is None


def test_time_to_one_leader_when_a_leader_is_left():
    res = intel_lab_election(8)
    first_one, last_change = one_candidate_times(res)
    assert res.summary["leader_found"] is True
    assert res.summary["candidates_final"] == 1
    # one candidate from the relay that left one until the horizon: no later change
    assert res.summary["time_to_one_leader"] == first_one == last_change
    leader = res.agents.loc[res.agents["candidate"], "agent"].tolist()
    assert leader == [res.summary["leader"]]


def test_single_agent_is_the_leader_from_time_zero():
    g = nx.Graph()
    g.add_node(0)
    res = Simulation(g, LeaderElection, params=Params(tp_max=10), seed=1).run(50)
    assert res.summary["leader_found"] is True
    assert res.summary["time_to_one_leader"] == 0.0


def test_synced_matches_time_to_sync():
    g = nx.path_graph(6)
    ok = Simulation(g, Synchronization, params=Params(t_ref=5, tp_max=50), seed=1).run(1000)
    assert ok.summary["synced"] is True and ok.summary["time_to_sync"] >= 0
    # every ping lost: the timers never align, so never synced and no time to sync
    deaf = Simulation(
        g,
        Synchronization,
        params=Params(t_ref=5, tp_max=50),
        channel=ChannelSpec(p_loss=1.0),
        seed=1,
    ).run(1000)
    assert deaf.summary["synced"] is False and math.isnan(deaf.summary["time_to_sync"])


def test_reentry_warning_text():
    assert reentry_warning([0, 0, None]) == ""
    msg = reentry_warning([0, 3, 1, float("nan")])
    assert "2 of 3 run(s)" in msg and "docs/waves.md" in msg


CONFIG = """
[experiment]
name = "ring_election"
seeds = 3
horizon = "5 tp_max"
sample_every = 10

[primitive]
name = "leader_election"

[params]
t_ref = 1
tp_max = 20

[topology]
kind = "ring"
n = 8

[sweep]
"params.t_ref" = [1, 8]
"""


def test_run_warns_about_reentry_and_prints_success_rates(tmp_path, capsys):
    # Undirected ring of 8, delay 0: with t_ref = 1 a neighbour's echo is heard (the
    # lossless bound is t_ref > 1), with t_ref = 8 nothing can re-enter (8 > 8 * 1 - 1).
    cfg = tmp_path / "ring.toml"
    cfg.write_text(CONFIG)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    captured = capsys.readouterr()
    runs = pd.read_parquet(out / "runs.parquet")
    hit = runs.loc[runs["params.t_ref"] == 1, "reentries"]
    assert (hit > 0).all()
    assert (runs.loc[runs["params.t_ref"] == 8, "reentries"] == 0).all()
    assert "a wave re-entered in 3 of 6 run(s)" in captured.err
    assert "docs/waves.md" in captured.err
    found = int(runs.loc[runs["params.t_ref"] == 8, "leader_found"].sum())
    assert f"params.t_ref=8 (n=3): leader_found {found}/3" in captured.out
    # no statistics of node ids
    assert re.search(r"(^|[ ;:])leader ", captured.out) is None
    text = format_overview(out)
    assert text.startswith("success rate")


def test_overview_leaves_out_all_nan_columns(tmp_path):
    cfg = tmp_path / "deaf.toml"
    cfg.write_text(
        CONFIG.replace('"params.t_ref" = [1, 8]', '"channel.p_loss" = [1.0]').replace(
            "t_ref = 1", "t_ref = 8"
        )
    )
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    text = format_overview(out)
    # every ping lost: nobody is ever left alone, so time_to_one_leader is NaN everywhere
    assert "time_to_one_leader" not in text
    assert "leader_found 0/3" in text


def test_overview_of_a_sweep_over_primitives_shows_each_ones_metrics(tmp_path):
    # a column is chosen per primitive: taking the first three numeric columns of the
    # whole table gave the later primitives' lines nothing
    cfg = tmp_path / "mixed.toml"
    cfg.write_text(
        CONFIG.replace("seeds = 3", "seeds = 2")
        .replace("t_ref = 1", "t_ref = 8")
        .replace(
            '"params.t_ref" = [1, 8]',
            '"primitive.name" = ["leader_election", "size_estimation", "synchronization"]',
        )
    )
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    lines = {line.split(" (n=")[0].strip(): line for line in format_overview(out).splitlines()}
    assert "candidates_final" in lines["primitive=leader_election"]
    size = lines["primitive=size_estimation"]
    assert "n_est_mean" in size and "candidates_final" not in size
    assert "dphi_max_final" in lines["primitive=synchronization"]
    # every primitive's line has its own metrics and no other primitive's
    assert "n_est_mean" not in lines["primitive=leader_election"]


@pytest.mark.parametrize(
    ("t_ref", "verdict"),
    [("7", "fails"), ("8", "holds on lossless links"), ("106", "holds for any loss")],
)
def test_topology_info_reentry_bound(capsys, t_ref, verdict):
    assert main(["topology", "info", "intel_lab", "--t-ref", t_ref, "--delay", "1"]) == 0
    out = capsys.readouterr().out
    assert "cannot re-enter iff t_ref > 7" in out
    assert "t_ref > 105" in out  # 53 agents, hop weight 2: 53 * 2 - 1
    assert verdict in out


def test_topology_info_rejects_a_negative_delay(capsys):
    assert main(["topology", "info", "intel_lab", "--delay", "-1"]) == 2
    assert "--delay" in capsys.readouterr().err
