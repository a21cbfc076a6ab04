"""Reports label points by every swept key and draw only what varies.

A sweep over whole channel tables varies several keys at once (loss model, p_loss,
Gilbert-Elliott parameters, delay); a legend naming p_loss alone made a bursty, delayed
point read as "p_loss=0". Setup facts (n_agents, n_edges, horizon) drawn against p_loss
and single points drawn "against" a key said nothing.
"""

from __future__ import annotations

import math

import networkx as nx

from wospp_des.analysis import write_report
from wospp_des.analysis.figures import group_label
from wospp_des.api import run_config
from wospp_des.topology.summary import plot_topology

BASE = {
    "experiment": {"name": "labels", "seeds": 2, "horizon": "4 tp_max"},
    "primitive": {"name": "synchronization"},
    "params": {"t_ref": 5, "tp_max": 40},
    "topology": {"kind": "random_disc", "n": 8, "radius": 1.2},
}
BURSTY = {
    "loss_model": "gilbert_elliott",
    "gilbert_elliott": {"p_good_bad": 0.1, "p_bad_good": 0.3, "loss_good": 0.0, "loss_bad": 0.8},
    "delay": 1,
}


def test_a_label_leaves_out_keys_a_point_does_not_set():
    keys = ["channel.loss_model", "channel.p_loss", "channel.gilbert_elliott.loss_bad"]
    assert group_label(keys, ["bernoulli", 0.2, math.nan]) == "loss_model=bernoulli, p_loss=0.2"
    assert group_label(keys, ["gilbert_elliott", 0.0, 0.8]) == (
        "loss_model=gilbert_elliott, p_loss=0, loss_bad=0.8"
    )


def test_a_sweep_over_channel_tables_is_labelled_by_every_key_and_not_drawn_against_one(
    tmp_path,
):
    config = {**BASE, "sweep": {"channel": [{"loss_model": "bernoulli", "p_loss": 0.2}, BURSTY]}}
    run_config(config, tmp_path / "res")
    names = {p.name for p in write_report(tmp_path / "res", tmp_path / "rep")}
    text = (tmp_path / "rep" / "report.md").read_text()
    # the two points differ in every key at once: no curve of single points against one
    assert not any(
        n.startswith(("resilience_", "convergence_", "outcome_synced_vs")) for n in names
    )
    assert "No figure: no line has values at two settings of p_loss" in text
    # the series is drawn, one line per point, named by all the keys that differ
    assert "series_dphi_max.png" in names
    assert "lines: mean over runs of each point of channel.loss_model, channel.p_loss" in text
    assert "channel.gilbert_elliott.loss_bad" in text and "channel.delay" in text


def test_setup_facts_are_not_drawn_against_p_loss(tmp_path):
    config = {**BASE, "sweep": {"channel.p_loss": [0.0, 0.4]}}
    run_config(config, tmp_path / "res")
    names = {p.name for p in write_report(tmp_path / "res", tmp_path / "rep")}
    assert "resilience_dphi_max_final.png" in names and "resilience_pings_lost.png" in names
    for fact in ("n_agents", "n_edges", "horizon"):
        assert f"resilience_{fact}.png" not in names


def test_topology_plots_label_the_axes_with_the_unit(tmp_path):
    g = nx.Graph()
    g.add_node(0, pos=(0.0, 0.0))
    g.add_node(1, pos=(0.5, 0.0))
    g.add_edge(0, 1)
    axes = plot_topology(g, tmp_path / "g.png").axes[0]
    assert axes.get_xlabel() == "x (r, the perception range)" and axes.get_ylabel().startswith(
        "y ("
    )
    g.graph["units"] = "m"
    assert plot_topology(g, tmp_path / "m.png").axes[0].get_xlabel() == "x (m)"
