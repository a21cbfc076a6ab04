"""Pictures: legends of the state colours, the wave trail, one-way links (artists, not pixels)."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pandas as pd
import pytest

import wospp_des as w
from wospp_des.analysis import drawing
from wospp_des.analysis.swarm_view import SwarmView
from wospp_des.errors import ConfigError
from wospp_des.primitives import REGISTRY

pytest.importorskip("matplotlib")
from matplotlib.collections import PathCollection
from matplotlib.colors import to_rgba
from matplotlib.quiver import Quiver

POSITIONS = pd.DataFrame({"time": 0.0, "agent": [0, 1, 2], "x": [0.0, 1.0, 2.0], "y": 0.0})


def small_view(events: list[tuple[float, int, str]], horizon: float = 20.0) -> SwarmView:
    """Three agents on a line with a hand-written trace."""
    trace = pd.DataFrame(events, columns=["time", "agent", "event"])
    return SwarmView(
        agents=[0, 1, 2],
        positions=POSITIONS,
        trace=trace,
        history=None,
        final=pd.DataFrame({"agent": [0, 1, 2]}),
        horizon=horizon,
        edges=[(0, 1), (1, 2)],
    )


WAVE = [
    (5.0, 0, "initiate"),
    (6.0, 0, "broadcast"),
    (6.0, 1, "relay"),
    (7.0, 1, "broadcast"),
    (7.0, 2, "relay"),
    (8.0, 2, "broadcast"),
    (9.0, 0, "inactive"),
    (10.0, 1, "inactive"),
    (11.0, 2, "inactive"),
]


def legend_entries(fig) -> dict[str, tuple]:
    """Label -> face colour of every entry of the figure's legend."""
    (legend,) = fig.legends
    return {
        text.get_text(): to_rgba(handle.get_markerfacecolor())
        if hasattr(handle, "get_markerfacecolor")
        else None
        for text, handle in zip(legend.get_texts(), legend.legend_handles, strict=True)
    }


def halo_offsets(ax) -> np.ndarray:
    """Positions of the gold halos drawn on ``ax`` (empty if none)."""
    gold = to_rgba(drawing.TRAIL_COLOUR, 0.6)
    for art in ax.collections:
        if isinstance(art, PathCollection) and len(art.get_offsets()):
            faces = art.get_facecolors()
            if len(faces) and np.allclose(faces[0], gold):
                return np.asarray(art.get_offsets())
    return np.empty((0, 2))


def test_recent_broadcasts_windows_are_half_open():
    trace = pd.DataFrame(WAVE, columns=["time", "agent", "event"])
    recent = drawing.recent_broadcasts(trace, [0, 1, 2], [5, 6, 7, 8, 9, 12], window=2)
    # agent a broadcast at 6 + a; it counts at t when 6 + a is in (t - 2, t]
    expected = {a: [t - 2 < 6 + a <= t for t in [5, 6, 7, 8, 9, 12]] for a in range(3)}
    assert {a: recent[a].tolist() for a in range(3)} == expected
    assert not drawing.recent_broadcasts(trace, [0, 1, 2], [6, 7], window=0).to_numpy().any()
    assert not drawing.recent_broadcasts(None, [0], [6], window=5).to_numpy().any()


def test_snapshot_legend_names_every_state_colour():
    fig = drawing.snapshot_figure(small_view(WAVE), [0, 6, 7])
    entries = legend_entries(fig)
    assert list(entries) == ["inactive", "active", "refractory"]  # no agent failed
    for state, colour in entries.items():
        assert colour == to_rgba(drawing.STATE_COLOURS[state])


def test_failed_state_and_trail_enter_the_legend():
    v = small_view([*WAVE, (12.0, 2, "fail")])
    fig = drawing.snapshot_figure(v, [7, 13], trail=3)
    entries = legend_entries(fig)
    assert entries["failed"] == to_rgba(drawing.STATE_COLOURS["failed"])
    assert entries["broadcast in the last 3 steps"] == to_rgba(drawing.TRAIL_COLOUR)


def test_trail_halos_the_agents_that_broadcast_within_it():
    fig = drawing.snapshot_figure(small_view(WAVE), [7, 8, 15], trail=2)
    at7, at8, at15 = fig.axes[:3]
    # t = 7: agents 0 (at 6) and 1 (at 7); t = 8: 1 and 2; t = 15: nobody
    assert halo_offsets(at7).tolist() == [[0.0, 0.0], [1.0, 0.0]]
    assert halo_offsets(at8).tolist() == [[1.0, 0.0], [2.0, 0.0]]
    assert halo_offsets(at15).size == 0
    no_trail = drawing.snapshot_figure(small_view(WAVE), [7])
    assert halo_offsets(no_trail.axes[0]).size == 0
    assert "broadcast in the last" not in " ".join(legend_entries(no_trail))


def test_snapshot_files_and_formats(tmp_path):
    v = small_view(WAVE)
    for name in ("s.png", "s.svg", "s.pdf"):
        out = drawing.snapshot(v, [0, 7], tmp_path / name, trail=1)
        assert out.stat().st_size > 500
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "s.pdf").read_bytes()[:4] == b"%PDF"
    with pytest.raises(ConfigError, match=r"supported formats: \.png, \.svg, \.pdf"):
        drawing.snapshot(v, [0], tmp_path / "s.jpgx")
    with pytest.raises(ConfigError, match="trail"):
        drawing.snapshot(v, [0], tmp_path / "t.png", trail=-1)


def test_default_trail_shows_every_broadcast_of_a_real_run_in_some_frame():
    g = w.random_disc(20, 1.6, rng=np.random.default_rng(3))
    sim = w.Simulation(
        g, REGISTRY["synchronization"], params=w.Params(t_ref=3, tp_max=60), seed=1, trace=True
    )
    res = sim.run(400)
    v = drawing.view(res, sim)
    times = drawing.frame_times(v, 13)
    trail = drawing.default_trail(times)
    assert trail == max(np.diff(times)) and trail > 3 * sim.params.t_activate
    recent = drawing.recent_broadcasts(v.trace, v.agents, times, trail)
    sent = res.trace[res.trace["event"] == "broadcast"]
    assert len(sent) > 50
    for agent, t in zip(sent["agent"], sent["time"], strict=True):
        frames = [k for k, tk in enumerate(times) if tk - trail < t <= tk]
        assert frames and any(recent.iloc[k][agent] for k in frames), (agent, t)
    # and frames at these times without the trail would show almost no active agent
    states = drawing.agent_states(v.trace, v.agents, times)
    assert (states == "active").to_numpy().sum() < recent.to_numpy().sum()


def test_animation_frames_have_the_legend_and_the_trail(tmp_path):
    v = small_view(WAVE, horizon=16)
    anim = drawing.animation_frames(v, frames=5)
    assert anim.times == [0.0, 4.0, 8.0, 12.0, 16.0] and anim.trail == 4.0
    assert list(legend_entries(anim.figure))[:3] == ["inactive", "active", "refractory"]
    anim.draw(2)  # t = 8: every agent broadcast in (4, 8]
    assert len(halo_offsets(anim.figure.axes[0])) == 3
    anim.draw(3)  # t = 12: nobody in (8, 12]
    assert halo_offsets(anim.figure.axes[0]).size == 0
    assert legend_entries(anim.figure)  # the legend survives the frame's redraw
    out = drawing.animate(v, tmp_path / "a.gif", frames=5, fps=4, dpi=30)
    from PIL import Image

    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == 5
    with pytest.raises(ConfigError, match=r"\.gif"):
        drawing.animate(v, tmp_path / "a.png", frames=2)


def test_topology_plot_draws_one_way_links_as_arrows(tmp_path):
    from wospp_des.topology.summary import plot_topology

    g = nx.DiGraph([(0, 1), (1, 0), (1, 2), (2, 0), (2, 3), (3, 2)])
    for v, xy in enumerate([(0, 0), (1, 0), (0, 1), (1, 1)]):
        g.nodes[v]["pos"] = xy
    fig = plot_topology(g, tmp_path / "g.png")
    ax = fig.axes[0]
    quivers = [a for a in ax.collections if isinstance(a, Quiver)]
    one_way = [q for q in quivers if q.get_label().startswith("one-way")]
    assert len(one_way) == 1 and one_way[0].get_label() == "one-way links (2)"
    tails = sorted(map(tuple, one_way[0].get_offsets().tolist()))
    assert tails == [(0.0, 1.0), (1.0, 0.0)]  # the tails of 2 -> 0 and 1 -> 2
    assert ax.get_legend() is not None
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["one-way links (2)"]
    both = nx.DiGraph([(0, 1), (1, 0)])
    for v in both:
        both.nodes[v]["pos"] = (v, 0)
    fig = plot_topology(both, tmp_path / "b.png")
    assert not [a for a in fig.axes[0].collections if a.get_label().startswith("one-way")]
    assert fig.axes[0].get_legend() is None
