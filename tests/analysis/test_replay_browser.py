"""The replay page in a real browser: what it draws is what the trace says.

One headless Chromium for the module (``helpers.browser``); the tests skip when it is
not installed, and fail instead in CI (``CI=true``). The agents' states at a time are
computed here from the stored trace by the pictures' own reconstruction
(:func:`wospp_des.analysis.swarm_view.agent_states`), and compared with the colour of
the canvas pixel at each agent's centre.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import wospp_des as w
from wospp_des.analysis.replay import write_replay
from wospp_des.analysis.replay_page import COLOURS
from wospp_des.analysis.swarm_view import agent_states

from helpers.browser import Browser, need_browser


def _rgb(hex_colour: str) -> tuple[int, int, int]:
    return tuple(int(hex_colour[i : i + 2], 16) for i in (1, 3, 5))  # type: ignore[return-value]


def _close(a, b, tol=10) -> bool:
    return all(abs(int(x) - int(y)) <= tol for x, y in zip(a, b, strict=True))


@pytest.fixture(scope="module")
def browser():
    b = Browser(need_browser())
    yield b
    b.close()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A traced run of 14 agents under loss, its trace and its page."""
    folder = tmp_path_factory.mktemp("replay-browser")
    config = {
        "experiment": {"name": "page", "seeds": 1, "horizon": "3 tp_max", "sample_every": 10},
        "primitive": {"name": "synchronization"},
        "params": {"t_ref": 10, "tp_max": 60},
        "topology": {"kind": "random_disc", "n": 14, "radius": 2.0},
        "channel": {"p_loss": 0.3},
        "output": {"traces": True},
    }
    res = w.run_config(config, folder / "res")
    page = folder / "page.html"
    replay = write_replay(folder / "res", page)
    trace = res.traces[res.traces["run_id"] == replay.run_id].drop(columns="run_id")
    return {"page": page, "replay": replay, "trace": trace, "url": page.as_uri()}


def _pixels(browser) -> dict:
    """Each agent's pixel position on the canvas (``x``, ``y``, ``radius``)."""
    where = browser.js("replay.agents.map((a) => replay.agentPixel(a))")
    return dict(zip(browser.js("replay.agents"), where, strict=True))


def _isolated(pixels: dict, gap: float) -> list:
    """Agents whose centre is at least ``gap`` canvas pixels from every other centre."""
    out = []
    for a, p in pixels.items():
        d = min(math.hypot(p["x"] - q["x"], p["y"] - q["y"]) for b, q in pixels.items() if b != a)
        if d >= gap:
            out.append(a)
    return out


def _check_colours(browser, trace, t: float) -> int:
    pixels = _pixels(browser)
    states = agent_states(trace, list(pixels), [t]).iloc[0]
    colours = browser.pixels("replay.canvas", [(p["x"], p["y"]) for p in pixels.values()])
    for a, got in zip(pixels, colours, strict=True):
        assert _close(got, _rgb(COLOURS[states[a]])), (t, a, states[a], got)
    return len(pixels)


def test_the_page_opens_at_the_time_of_its_hash(browser, run):
    t = float(run["trace"]["time"].iloc[len(run["trace"]) // 2])
    browser.open(f"{run['url']}#t={t:g}")
    assert browser.js("replay.time()") == t
    assert _check_colours(browser, run["trace"], t) == 14
    browser.js("location.hash = '#t=50'")
    browser.js("new Promise((done) => setTimeout(done, 50))")  # the hashchange event
    assert browser.js("replay.time()") == 50
    browser.open(run["url"])
    assert browser.js("replay.time()") == 0


def test_playing_advances_the_time_at_the_chosen_speed(browser, run):
    browser.open(f"{run['url']}#t=0")
    elapsed = browser.js(
        """new Promise((done) => {
          const speed = document.getElementById("speed");
          speed.value = "100"; replay.seek(0);
          const t0 = performance.now(); replay.play();
          setTimeout(() => { replay.pause(); done((performance.now() - t0) / 1000); }, 500);
        })"""
    )
    advanced = browser.js("replay.time()")
    # frames advance by the real time they took (at most 0.25 s each, for a slow machine)
    assert 0.1 * 100 * elapsed < advanced <= 1.05 * 100 * elapsed
    assert not browser.js("replay.playing()")


def test_agents_are_drawn_in_the_colours_of_their_state_at_each_time(browser, run):
    browser.open(run["url"])
    trace = run["trace"]
    active = trace[trace["event"].isin(["initiate", "relay"])]["time"]
    times = sorted({*active.iloc[:: max(1, len(active) // 5)], 0.0, 45.5, 179.0})
    for t in times:
        assert browser.js(f"replay.seek({t})") == t
        _check_colours(browser, trace, t)
    # the page's own state scan agrees with the pictures' reconstruction
    for t in times:
        states = agent_states(trace, browser.js("replay.agents"), [t]).iloc[0]
        assert browser.js(f"replay.stateAt({t})") == list(states)


def test_a_broadcast_shows_at_its_instant_and_not_just_before(browser, run):
    browser.open(run["url"])
    trace = run["trace"]
    pixels = _pixels(browser)
    radius = pixels[next(iter(pixels))]["radius"]
    lone = _isolated(pixels, 2 * radius + 12)
    sent = trace[(trace["event"] == "broadcast") & trace["agent"].isin(lone)]
    assert len(sent) >= 3, "the layout leaves too few agents apart to see their halo"
    gold = _rgb(COLOURS["broadcast"])
    for _, row in sent.iloc[:: max(1, len(sent) // 6)].iterrows():
        a, tb = int(row["agent"]), float(row["time"])
        ring = browser.js(f"replay.haloPixel({a})")
        browser.js(f"replay.seek({tb})")
        assert _close(browser.pixel("replay.canvas", ring["x"], ring["y"]), gold), (a, tb)
        browser.js(f"replay.seek({tb - 1})")
        assert not _close(browser.pixel("replay.canvas", ring["x"], ring["y"]), gold, 40)
        browser.js(f"replay.seek({tb + 1})")
        assert not _close(browser.pixel("replay.canvas", ring["x"], ring["y"]), gold, 40)


def test_steps_go_to_the_next_instant_and_the_next_wave(browser, run):
    browser.open(f"{run['url']}#t=0")
    trace = run["trace"]
    instants = np.unique(trace["time"].to_numpy())
    for k in range(4):
        assert browser.js("replay.stepInstant(1)") == instants[k]
    assert browser.js("replay.stepInstant(-1)") == instants[2]
    starts = np.unique(trace["wave_start"].dropna().to_numpy())
    browser.js("replay.seek(0)")
    for k in range(3):
        assert browser.js("replay.stepWave(1)") == starts[k]
    assert browser.js("replay.stepWave(-1)") == starts[1]


def test_hovering_an_agent_tells_its_id_state_and_events(browser, run):
    trace = run["trace"]
    row = trace[trace["event"] == "relay"].iloc[0]
    a, t = int(row["agent"]), float(row["time"])
    browser.open(f"{run['url']}#t={t:g}")
    p = browser.js(f"replay.agentPixel({a})")
    box = browser.js(
        "(() => { const b = replay.canvas.getBoundingClientRect(); return [b.left, b.top]; })()"
    )
    browser.call(
        "Input.dispatchMouseEvent", type="mouseMoved", x=box[0] + p["x"], y=box[1] + p["y"]
    )
    info = browser.js("replay.info()")
    state = agent_states(trace, [a], [t]).iloc[0][a]
    assert f"agent {a}: {state} at t = {t:g}" in info
    n = int((trace["agent"] == a).sum())
    assert f"({n} events;" in info and "relay" in info


def test_the_metric_cursor_follows_the_time(browser, run):
    browser.open(run["url"])
    red = _rgb("#d00000")
    for t in (0.0, 60.0, 150.0):
        browser.js(f"replay.seek({t})")
        x = browser.js("replay.cursorX()")
        assert _close(browser.pixel("replay.series", x, 30), red, 40), t
        assert not _close(browser.pixel("replay.series", x + 6, 30), red, 40)


def test_the_page_makes_no_network_request(browser, run):
    before = len(browser.requests())
    browser.open(f"{run['url']}#t=30")
    browser.js("replay.play()")
    browser.js("new Promise((done) => setTimeout(done, 300))")
    browser.js("replay.pause()")
    urls = browser.requests()[before:]
    assert run["url"] in [u.split("#")[0] for u in urls]  # the watch sees the page itself
    outside = [u for u in urls if not u.startswith(("file:", "data:", "about:"))]
    assert outside == []
    assert browser.js("replay.time()") > 30  # it played
    thrown = [p for m, p in browser.events if m == "Runtime.exceptionThrown"]
    assert thrown == [], "the page's script raised"


def test_trace_states_change_between_the_times_checked(run):
    # the colour checks above would pass on a page that draws every agent inactive if
    # the run had no activity at the times checked: make sure it has
    trace = run["trace"]
    active = trace[trace["event"].isin(["initiate", "relay"])]["time"]
    states = agent_states(trace, run["replay"].agents, sorted(set(active.iloc[:10])))
    assert (states == "active").to_numpy().any() and (states == "refractory").to_numpy().any()
    assert isinstance(states, pd.DataFrame)


def test_a_large_swarm_is_drawn_pixel_by_pixel_in_its_states(browser, tmp_path):
    """Over 2,000 agents the page writes the dots into the pixels: check that path too."""
    from wospp_des.analysis.replay import Replay
    from wospp_des.analysis.replay_page import write_page
    from wospp_des.engine.trace import EVENT_KINDS

    side = 55  # 3,025 agents on a grid, far enough apart on the canvas to tell apart
    n = side * side
    ids = np.arange(n)
    rng = np.random.default_rng(3)
    code = {k: i for i, k in enumerate(EVENT_KINDS)}
    start = rng.integers(0, 50, size=n).astype(float)
    rows = [(start, "relay"), (start + 2, "broadcast"), (start + 12, "inactive")]
    fail = ids[rng.random(n) < 0.05]
    time_ = np.concatenate([t for t, _ in rows] + [np.full(fail.size, 30.0)])
    kind = np.concatenate(
        [np.full(n, code[k]) for _, k in rows] + [np.full(fail.size, code["fail"])]
    )
    agent = np.concatenate([ids, ids, ids, fail])
    order = np.argsort(time_, kind="stable")
    replay = Replay(
        run_id="grid",
        title="grid",
        agents=list(ids),
        x=(ids % side).astype(float),
        y=(ids // side).astype(float),
        edges=np.empty((0, 2), dtype=np.int64),
        one_way=np.empty(0, dtype=bool),
        time=time_[order],
        agent=agent[order],
        kind=kind[order].astype(np.int8),
        sender=np.full(time_.size, -1),
        wave=np.full(time_.size, -1),
        wave_initiator=np.empty(0, dtype=np.int64),
        wave_start=np.empty(0),
        horizon=80.0,
    )
    page = write_page(replay, tmp_path / "grid.html")
    trace = pd.DataFrame(
        {"time": time_[order], "agent": agent[order], "event": np.array(EVENT_KINDS)[kind[order]]}
    )
    browser.open(f"{page.as_uri()}#t=31")
    sample = [int(a) for a in rng.choice(n, size=400, replace=False)]
    colours = browser.js(
        f"""(() => {{
        const c = replay.canvas, data = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        return {sample}.map((a) => {{
          const p = replay.agentPixel(a), k = 4 * (Math.floor(p.y) * c.width + Math.floor(p.x));
          return [data[k], data[k + 1], data[k + 2]];
        }});
      }})()"""
    )
    states = agent_states(trace, list(ids), [31.0]).iloc[0]
    assert {"active", "refractory", "inactive", "failed"} <= set(states)
    for a, got in zip(sample, colours, strict=True):
        assert _close(got, _rgb(COLOURS[states[a]]), 0), (a, states[a], got)


def test_one_way_links_are_dashed_arrows_and_two_way_ones_plain_lines(browser, tmp_path):
    from wospp_des.analysis.replay import Replay
    from wospp_des.analysis.replay_page import write_page

    replay = Replay(
        run_id="links",
        title="links",
        agents=[0, 1, 2],
        x=np.array([0.0, 10.0, 0.0]),
        y=np.array([0.0, 0.0, 10.0]),
        edges=np.array([[0, 1], [0, 2]]),
        one_way=np.array([False, True]),
        time=np.empty(0),
        agent=np.empty(0, dtype=np.int64),
        kind=np.empty(0, dtype=np.int8),
        sender=np.empty(0, dtype=np.int64),
        wave=np.empty(0, dtype=np.int64),
        wave_initiator=np.empty(0, dtype=np.int64),
        wave_start=np.empty(0),
        horizon=10.0,
    )
    page = write_page(replay, tmp_path / "links.html")
    browser.open(page.as_uri())
    p = [browser.js(f"replay.agentPixel({a})") for a in (0, 1, 2)]

    def along(a, b, steps=120):
        """The darkest of 3 pixels across the segment from a to b, along it (dots left out)."""
        ux, uy = p[b]["x"] - p[a]["x"], p[b]["y"] - p[a]["y"]
        nx, ny = -uy / math.hypot(ux, uy), ux / math.hypot(ux, uy)
        points = [
            (p[a]["x"] + f * ux + k * nx, p[a]["y"] + f * uy + k * ny)
            for f in np.linspace(0.15, 0.85, steps)
            for k in (-1, 0, 1)
        ]
        got = browser.pixels("replay.canvas", points)
        return [min(got[i : i + 3], key=sum) for i in range(0, len(got), 3)]

    white = (255, 255, 255)
    two_way = along(0, 1)
    one_way = along(0, 2)
    assert all(not _close(c, white, 8) and c[0] == c[1] == c[2] for c in two_way)  # solid grey
    gaps = sum(_close(c, white, 8) for c in one_way)
    assert 0.2 * len(one_way) < gaps < 0.7 * len(one_way)  # dashed
    assert all(c[2] > c[0] + 15 for c in one_way if not _close(c, white, 8))  # blue
    # the arrowhead: blue pixels just short of the target's dot, none at the source's
    head = browser.pixel("replay.canvas", p[2]["x"] + 2, p[2]["y"] + p[2]["radius"] + 7)
    tail = browser.pixel("replay.canvas", p[0]["x"] + 2, p[0]["y"] - p[0]["radius"] - 7)
    assert head[2] > head[0] + 40 and _close(tail, white, 8)


def test_the_page_decodes_its_data_without_native_base64_too(browser, run):
    """Browsers without Uint8Array.fromBase64 take the atob path: same pixels."""
    script = browser.call(
        "Page.addScriptToEvaluateOnNewDocument", source="delete Uint8Array.fromBase64;"
    )
    try:
        t = float(run["trace"]["time"].iloc[len(run["trace"]) // 3])
        browser.open(f"{run['url']}#t={t:g}")
        assert browser.js("typeof Uint8Array.fromBase64") == "undefined"
        assert _check_colours(browser, run["trace"], t) == 14
    finally:
        browser.call("Page.removeScriptToEvaluateOnNewDocument", identifier=script["identifier"])


def test_a_page_cut_to_its_limit_says_so_and_ends_where_the_events_do(browser, run, tmp_path):
    folder = run["page"].parent / "res"
    page = tmp_path / "cut.html"
    replay = write_replay(folder, page, run["replay"].run_id, max_events=60)
    browser.open(page.as_uri())
    shown = browser.js(
        "document.getElementById('notes').hidden ? '' : document.getElementById('notes').textContent"
    )
    assert shown.startswith("Not shown whole: ") and "hear/busy events left out" in shown
    assert "the replay ends at" in shown
    assert browser.js("replay.end") == replay.horizon < run["replay"].horizon
    assert browser.js("replay.nEvents") == replay.time.size <= 60
    browser.open(run["url"])  # a page shown whole says nothing
    assert browser.js("document.getElementById('notes').hidden")
