"""Size estimation as an idiomatic Mesa model (``pip install 'wospp-des[bench]'``).

The benchmark job (``benchmarks/engine.py``) written the way the Mesa documentation
writes agent-based models: one :class:`mesa.discrete_space.CellAgent` per node on a
:class:`~mesa.discrete_space.Network`, a ``step`` method per agent, and the model
stepping every agent once per time step (no skipping of idle steps). Pings are put in
the neighbours' inboxes and read at the same step (delay 0), in a second pass, so the
model is the engine's (t_activate = 1, refractory ``t_ref`` after the broadcast, timers
uniform in 1..tp_max, expiries of busy agents deferred). Draws come from the model's
random generator, so runs match the engine's in their statistics, not bit for bit.
"""

from __future__ import annotations

import mesa
import networkx as nx
from mesa.discrete_space import CellAgent, Network


class Node(CellAgent):
    """One agent: its timer, refractory end and the waves it counted this cycle."""

    def __init__(self, model: SizeModel, cell) -> None:
        super().__init__(model)
        self.cell = cell
        self.timer = model.random.randint(1, model.tp_max)
        self.active_since: int | None = None
        self.busy_until = 0
        self.count = 0
        self.total = 0
        self.cycles = 0
        self.inbox = 0

    def broadcast(self) -> None:
        """Phase 1: an agent active since the previous step pings its neighbours."""
        m = self.model
        if self.active_since is not None and self.active_since == m.now - 1:
            self.active_since = None
            self.busy_until = m.now + m.t_ref
            for cell in self.cell.neighborhood:
                for other in cell.agents:
                    other.inbox += 1
                    m.pings += 1

    def step(self) -> None:
        """Phase 2: hear the pings of this step, then the timer."""
        m = self.model
        free = self.active_since is None and self.busy_until <= m.now
        if self.inbox and free:
            self.active_since = m.now
            self.count += 1
            m.relays += 1
            free = False
        self.inbox = 0
        if self.timer == m.now:
            if free:
                self.total += self.count
                self.cycles += 1
                self.count = 0
                self.timer = m.now + m.random.randint(1, m.tp_max)
                self.active_since = m.now
            else:
                self.timer = max(self.busy_until, m.now + 1)


class SizeModel(mesa.Model):
    """The swarm: a network of :class:`Node` agents stepped once per time step."""

    def __init__(self, g: nx.Graph, t_ref: int, tp_max: int, seed: int = 1) -> None:
        super().__init__(rng=seed)
        self.t_ref = t_ref
        self.tp_max = tp_max
        self.now = 0
        self.relays = 0
        self.pings = 0
        self.grid = Network(g, random=self.random)
        for node in g.nodes:
            Node(self, self.grid[node])

    def step(self) -> None:
        """One time step: every agent broadcasts, then every agent hears and times."""
        self.agents.do("broadcast")
        self.agents.do("step")
        self.now += 1


def run(g: nx.Graph, t_ref: int, tp_max: int, horizon: int, seed: int = 1) -> dict:
    """Run the job for ``horizon`` steps; relays and pings sent."""
    model = SizeModel(g, t_ref, tp_max, seed)
    for _ in range(horizon + 1):
        model.step()
    return {"relays": model.relays, "pings": model.pings}
