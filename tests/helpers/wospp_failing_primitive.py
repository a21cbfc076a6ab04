"""A primitive for tests that raises in its Initiate block when told to.

Configs name it as ``primitive.name = "wospp_failing_primitive:Exploding"``; tests put
this folder on ``sys.path`` (and on ``PYTHONPATH`` for subprocesses) so that worker
processes can import it.
"""

from __future__ import annotations

from typing import Any

from wospp_des.primitives import Primitive

__all__ = ["Exploding"]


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
