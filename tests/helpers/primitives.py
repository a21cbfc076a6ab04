"""Primitives written for tests.

* :class:`OneShot`: chosen agents initiate once at chosen times and nothing else
  happens, so a run has waves whose every step can be worked out by hand.
* :class:`Exploding`: raises in its Initiate block when told to. Configs name it as
  ``primitive.name = "helpers.primitives:Exploding"``; pool workers import it because
  they inherit the test process's import path (see :mod:`helpers`).
"""

from __future__ import annotations

from typing import Any

from wospp_des.primitives import Primitive

__all__ = ["Exploding", "OneShot", "OneShotViews"]


class OneShot(Primitive):
    """Agents in ``start`` initiate once at the given time; nothing else happens."""

    name = "one_shot"
    options = {"start": {}, "relay_timer": None}

    def setup(self, agent: Any) -> None:
        t = self.opts["start"].get(agent.label)
        if t is None:
            agent.deactivate_timer()
        else:
            agent.set_timer(t)

    def relay(self, agent: Any, pings: Any) -> None:
        if self.opts["relay_timer"] is not None:
            agent.set_timer(self.opts["relay_timer"])


class OneShotViews(OneShot):
    """:class:`OneShot` that also runs on the vector engine (its blocks on agent views)."""

    name = "one_shot_views"
    vector_agents = True


class Exploding(Primitive):
    """Counts initiations; raises ``RuntimeError`` at the first one if ``explode``."""

    name = "exploding"
    options = {"explode": False}

    def setup(self, agent: Any) -> None:
        agent.mem = 0
        agent.random_timer()

    def initiate(self, agent: Any) -> None:
        if self.opts["explode"]:
            raise RuntimeError("boom: exploding primitive")
        agent.mem += 1
        agent.random_timer()

    def sample(self, sim: Any) -> dict[str, float]:
        return {"initiated": sum(a.mem for a in sim.agents)}

    def summarize(self, sim: Any, metrics: Any) -> dict[str, Any]:
        return {"initiated_total": sum(a.mem for a in sim.agents)}
