"""Pictures: state reconstruction from traces, PNG snapshots, GIF animations, CLI verbs."""

from __future__ import annotations

import textwrap

import numpy as np
import pandas as pd
import pytest

import wospp_des as w
from wospp_des.analysis import drawing as viz
from wospp_des.cli import pictures
from wospp_des.errors import ConfigError
from wospp_des.primitives import REGISTRY, SizeEstimation

PNG = b"\x89PNG\r\n\x1a\n"


def _run(primitive="swarm_center", n=25, horizon=200, **options):
    g = w.random_disc(n, 1.8, rng=np.random.default_rng(0))
    sim = w.Simulation(
        g,
        REGISTRY[primitive],
        params=w.Params(t_ref=3, tp_max=80),
        seed=0,
        trace=True,
        sample_every=10,
        options=options,
    )
    return sim, sim.run(horizon)


def test_agent_states_follow_the_trace():
    tr = pd.DataFrame(
        {
            "time": [1.0, 2.0, 4.0, 5.0, 6.0, 8.0, 9.0, 9.0, 12.0],
            "agent": [0, 0, 0, 1, 1, 1, 1, 0, 1],
            "event": [
                "relay",
                "broadcast",
                "inactive",
                "initiate",
                "silent",
                "fail",
                "inactive",
                "initiate",
                "join",
            ],
        }
    )
    st = viz.agent_states(tr, [0, 1], [0, 1, 3, 4, 5, 6, 9, 12])
    assert st[0].tolist() == [
        "inactive",
        "active",
        "refractory",
        "inactive",
        "inactive",
        "inactive",
        "active",
        "active",
    ]
    assert st[1].tolist() == [
        "inactive",
        "inactive",
        "inactive",
        "inactive",
        "active",
        "inactive",
        "failed",
        "inactive",
    ]
    empty = viz.agent_states(None, [0], [3])
    assert empty.iloc[0, 0] == "inactive"


def test_states_of_a_real_run_are_consistent():
    _sim, res = _run()
    times = list(range(0, 60))
    st = viz.agent_states(res.trace, list(res.agents["agent"]), times)
    counts = st.apply(lambda row: row.value_counts(), axis=1).fillna(0)
    assert (counts.sum(axis=1) == 25).all()
    assert counts.get("active", pd.Series(0)).sum() > 0
    assert counts.get("refractory", pd.Series(0)).sum() > 0


def test_snapshot_writes_a_png(tmp_path):
    sim, res = _run()
    out = viz.snapshot((sim, res), [0, 50, 200], tmp_path / "s.png")
    data = out.read_bytes()
    assert data.startswith(PNG) and len(data) > 1000


def test_snapshot_from_result_only_and_periphery(tmp_path):
    sim, res = _run("periphery")
    out = viz.snapshot(res, [0, 200], tmp_path / "p.png")
    assert out.read_bytes().startswith(PNG)
    v = viz.view(res, sim)
    assert v.column_at("periphery", 200) is not None
    assert viz.view(res).column_at("periphery", 100) is None  # final only at the horizon


def test_animate_writes_a_gif(tmp_path):
    sim, res = _run("localize_object", n=20, horizon=100)
    out = viz.animate((sim, res), tmp_path / "a.gif", frames=4, fps=5, dpi=40)
    data = out.read_bytes()
    assert data[:6] in (b"GIF87a", b"GIF89a") and len(data) > 500


def test_pictures_need_positions():
    import networkx as nx

    res = w.Simulation(nx.path_graph(3), SizeEstimation, params=w.Params(tp_max=10)).run(20)
    with pytest.raises(ConfigError, match="positions"):
        viz.view(res)


def test_cli_verbs(tmp_path):
    import argparse

    cfg = tmp_path / "c.toml"
    cfg.write_text(
        textwrap.dedent(
            """
            [experiment]
            name = "pic"
            seeds = 1
            horizon = 120
            sample_every = 20
            [primitive]
            name = "swarm_center"
            [params]
            t_ref = 3
            tp_max = 60
            [topology]
            kind = "random_disc"
            n = 15
            radius = 1.5
            [output]
            traces = false
            """
        )
    )
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    pictures.register_cli(sub)
    png = tmp_path / "x.png"
    args = parser.parse_args(["snapshot", str(cfg), "-o", str(png), "--times", "0,1 tp_max"])
    assert args.func(args) == 0
    assert png.read_bytes().startswith(PNG)
    gif = tmp_path / "x.gif"
    args = parser.parse_args(["animate", str(cfg), "-o", str(gif), "--frames", "3", "--seed", "4"])
    assert args.func(args) == 0
    assert gif.read_bytes()[:3] == b"GIF"
    args = parser.parse_args(["snapshot", str(cfg), "-o", str(png), "--times", "soon"])
    with pytest.raises(ConfigError):
        args.func(args)
