"""Size estimation as a numpy time-step loop, the way a researcher would write it.

The benchmark job (``benchmarks/engine.py``) without the framework: agent state in
arrays, the graph as a scipy sparse matrix, and one pass over every agent at every
step (no skipping of idle steps). The model is the engine's (t_activate = 1, delay 0,
refractory ``t_ref`` after the broadcast, timers uniform in 1..tp_max, expiries of busy
agents deferred to the end of their refractory period), so it does the same work: a
free agent hearing a ping relays it and counts the wave, a timer expiry stores the
cycle's count and starts a wave. Draws come from one numpy Generator, so it does not
reproduce the engine's runs bit for bit, only their statistics.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import scipy.sparse as sp


def run(g: nx.Graph, t_ref: int, tp_max: int, horizon: int, seed: int = 1) -> dict:
    """Run the job for ``horizon`` steps; relays, pings sent and the mean estimate."""
    n = g.number_of_nodes()
    a = sp.csr_array(nx.to_scipy_sparse_array(g, nodelist=range(n), format="csr"))
    a.data[:] = 1
    deg = np.asarray(a.sum(axis=1)).ravel().astype(np.int64)
    rng = np.random.default_rng(seed)
    timer = rng.integers(1, tp_max + 1, n)  # expiry time of each agent's timer
    active = np.zeros(n, dtype=bool)
    activated = np.full(n, -1)  # step at which the agent became active
    busy_until = np.zeros(n, dtype=np.int64)  # refractory until (exclusive)
    count = np.zeros(n, dtype=np.int64)
    total = np.zeros(n, dtype=np.int64)
    cycles = np.zeros(n, dtype=np.int64)
    relays = pings = 0
    estimates = []
    for t in range(horizon + 1):
        # broadcasts: agents active since the previous step; their pings arrive now
        sending = active & (activated == t - 1)
        active[sending] = False
        busy_until[sending] = t + t_ref
        pings += int(deg[sending].sum())
        heard = a @ sending.astype(np.int64)
        free = ~active & (busy_until <= t)
        relay = (heard > 0) & free
        active[relay] = True
        activated[relay] = t
        count[relay] += 1
        relays += int(relay.sum())
        # timers: free agents initiate, busy ones wait until they are free
        due = timer == t
        start = due & ~active & (busy_until <= t)
        wait = due & ~start
        timer[wait] = np.maximum(busy_until[wait], t + 1)
        total[start] += count[start]
        cycles[start] += 1
        count[start] = 0
        timer[start] = t + rng.integers(1, tp_max + 1, int(start.sum()))
        active[start] = True
        activated[start] = t
        if t % tp_max == 0:
            ok = cycles > 0
            estimates.append(float((total[ok] / cycles[ok]).mean()) if ok.any() else 0.0)
    return {"relays": relays, "pings": pings, "n_est_mean": estimates[-1]}
