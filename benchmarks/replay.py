"""The replay page (``wospp view``): time to write it, and to load and seek it in a browser.

1. Writes the page of a traced synchronisation run of 2,000 agents (geometric graph,
   mean degree 10) over 10 tp_max and prints the run's and the page's write times.
2. Builds a synthetic replay of 10,000 agents and 1,000,000 events (waves sweeping the
   swarm; each agent relays, broadcasts, hears, turns inactive), writes its page, opens
   it in headless Chromium (the system's ``chromium``) and prints the page's size, its
   load time (navigation start to the load event, and the script's own set-up), the
   mean time of a seek to a random time (states from the nearest checkpoint, the whole
   canvas redrawn) and of one frame while playing.

The browser is driven over the DevTools protocol by the tests' own client
(``tests/helpers/browser.py``; ``websocket-client``, of the ``test`` extra).

Usage::

    python benchmarks/replay.py              # both parts (about half a minute)
    python benchmarks/replay.py --agents 2000 --events 200000   # a smaller page
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the browser client of the tests

from wospp_des.analysis.replay import Replay, write_replay  # noqa: E402
from wospp_des.analysis.replay_page import write_page  # noqa: E402
from wospp_des.api import run_config  # noqa: E402
from wospp_des.engine.trace import EVENT_KINDS  # noqa: E402

from helpers.browser import Browser, browser_path  # noqa: E402

RUN = {
    "experiment": {"name": "replay-bench", "seeds": 1, "horizon": "10 tp_max", "sample_every": 10},
    "primitive": {"name": "synchronization"},
    "params": {"t_ref": 20, "tp_max": 100},
    "topology": {"kind": "geometric", "n": 2000, "mean_degree": 10},
    "output": {"traces": True},
}


def synthetic(agents: int, events: int, seed: int = 0) -> Replay:
    """Waves crossing a square of ``agents`` agents: 5 events per agent and wave.

    Each agent is linked to its 4 nearest neighbours.
    """
    rng = np.random.default_rng(seed)
    x, y = rng.random(agents) * 100, rng.random(agents) * 100
    waves = max(1, events // (5 * agents))
    code = {k: i for i, k in enumerate(EVENT_KINDS)}
    t, a, k, s, wv = [], [], [], [], []
    ids = np.arange(agents)
    for w in range(waves):
        start = 60.0 * w
        origin = int(rng.integers(agents))
        reach = start + np.floor(np.hypot(x - x[origin], y - y[origin]) / 2)
        sender = rng.integers(agents, size=agents)
        for offset, kind, who in (
            (0, "hear", sender),
            (0, "relay", ids * 0 - 1),
            (1, "broadcast", ids * 0 - 1),
            (1, "hear", sender),
            (21, "inactive", ids * 0 - 1),
        ):
            t.append(reach + offset)
            a.append(ids)
            k.append(np.full(agents, code[kind]))
            s.append(who)
            wv.append(np.full(agents, w))
    time_ = np.concatenate(t)
    order = np.argsort(time_, kind="stable")
    _, near = cKDTree(np.column_stack([x, y])).query(np.column_stack([x, y]), k=5)
    edges = np.column_stack([np.repeat(ids, 4), near[:, 1:].reshape(-1)])
    edges = np.unique(np.sort(edges, axis=1), axis=0)  # each link once
    return Replay(
        run_id="synthetic",
        title=f"synthetic: {agents:,} agents, {time_.size:,} events",
        agents=list(range(agents)),
        x=x,
        y=y,
        edges=edges,
        one_way=np.zeros(len(edges), dtype=bool),
        time=time_[order],
        agent=np.concatenate(a)[order],
        kind=np.concatenate(k)[order].astype(np.int8),
        sender=np.concatenate(s)[order],
        wave=np.concatenate(wv)[order],
        wave_initiator=rng.integers(agents, size=waves),
        wave_start=60.0 * np.arange(waves),
        horizon=float(time_.max()),
        metrics={
            "active": (np.arange(0, time_.max(), 10.0), rng.random(int(time_.max() // 10) + 1))
        },
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=10_000)
    parser.add_argument("--events", type=int, default=1_000_000)
    parser.add_argument("--seeks", type=int, default=50)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        run_config(RUN, folder / "run")
        t1 = time.perf_counter()
        replay = write_replay(folder / "run", folder / "run.html")
        t2 = time.perf_counter()
        print(
            f"2,000 agents, 10 tp_max: run {t1 - t0:.1f} s, page written in {t2 - t1:.2f} s "
            f"({replay.time.size:,} events, {(folder / 'run.html').stat().st_size / 1e6:.1f} MB)"
        )
        page = folder / "synthetic.html"
        t0 = time.perf_counter()
        big = synthetic(args.agents, args.events)
        write_page(big, page)
        t1 = time.perf_counter()
        print(
            f"{args.agents:,} agents, {big.time.size:,} events: page written in "
            f"{t1 - t0:.1f} s, {page.stat().st_size / 1e6:.1f} MB"
        )
        binary = browser_path()
        if binary is None:
            print("no chromium on PATH: browser timings skipped")
            return
        browser = Browser(binary)
        try:
            browser.open(page.as_uri())
            nav = browser.js(
                "(() => { const n = performance.getEntriesByType('navigation')[0];"
                " return [n.domContentLoadedEventEnd, n.loadEventEnd]; })()"
            )
            setup = browser.js("replay.loadMs")
            seek = browser.js(
                f"(() => {{ const n = {args.seeks}, t0 = performance.now();"
                " for (let i = 0; i < n; i++) replay.seek(Math.random() * replay.end);"
                " return (performance.now() - t0) / n; })()"
            )
            fps = browser.js(
                "new Promise((done) => { let n = 0; const t0 = performance.now();"
                " replay.seek(0); replay.play();"
                " function tick() { n++; if (performance.now() - t0 < 2000) requestAnimationFrame(tick);"
                " else { replay.pause(); done(n / ((performance.now() - t0) / 1000)); } }"
                " requestAnimationFrame(tick); })"
            )
        finally:
            browser.close()
        print(
            f"headless chromium: loaded in {nav[1]:.0f} ms (set-up script {setup:.0f} ms), "
            f"seek {seek:.1f} ms on average over {args.seeks} random times, "
            f"{fps:.0f} frames/s while playing"
        )


if __name__ == "__main__":
    main()
