"""A primitive for tests whose worker process kills itself (SIGKILL) when told to.

Configs name it as ``primitive.name = "helpers.mortal:Mortal"``. With
``die = true`` the first initiation of a run sends SIGKILL to its own process; with
``once`` set to a file path it does so only if that file does not exist yet (creating
it), so the run dies on its first attempt and lives on the second. ``how`` says what
"die" means: ``"kill"`` (SIGKILL), ``"stop"`` (SIGSTOP: the process stays alive, every
thread stopped) ``"hang"`` (sleep for an hour: the process beats, the run never ends) or ``"spin"``
(loop for ever in Python). ``MortalBatch`` is
size estimation that does the same when its agents are set up, and whose runs batch on
the vector engine (a group of runs is one task there).
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

from wospp_des.primitives import Primitive, SizeEstimation

__all__ = ["Mortal", "MortalBatch", "pool_workers"]


def _maybe_die(opts: dict[str, Any]) -> None:
    """SIGKILL this process if ``die`` (only once, with ``once`` naming a marker file)."""
    if not opts["die"]:
        return
    once = opts["once"]
    try:
        if once:
            os.close(os.open(once, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return
    how = opts.get("how", "kill")
    if how == "hang":
        time.sleep(3600)
    while how == "spin":  # a Python loop that never ends
        pass
    os.kill(os.getpid(), signal.SIGSTOP if how == "stop" else signal.SIGKILL)


class Mortal(Primitive):
    """Counts initiations; kills its own process at the first one if ``die``."""

    name = "mortal"
    options = {"die": False, "once": "", "how": "kill"}
    vector_agents = True  # its blocks run on the vector engine's agent views as they are

    def setup(self, agent: Any) -> None:
        agent.mem = 0
        agent.random_timer()

    def initiate(self, agent: Any) -> None:
        _maybe_die(self.opts)
        agent.mem += 1
        agent.random_timer()

    def sample(self, sim: Any) -> dict[str, float]:
        return {"initiated": sum(a.mem for a in sim.agents)}

    def summarize(self, sim: Any, metrics: Any) -> dict[str, Any]:
        return {"initiated_total": sum(a.mem for a in sim.agents)}


class MortalBatch(SizeEstimation):
    """Size estimation that kills its own process when its agents are set up, if ``die``."""

    name = "mortal_batch"
    options = {**SizeEstimation.options, "die": False, "once": "", "how": "kill"}
    vector_batch = True
    vector_batch_tp_max = True

    def setup(self, agent: Any) -> None:
        _maybe_die(self.opts)
        super().setup(agent)

    def vector_setup(self, vs: Any) -> None:
        _maybe_die(self.opts)
        super().vector_setup(vs)


def pool_workers(driver: int) -> list[int]:
    """Pids of the spawned pool workers of ``driver`` (not its resource tracker)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == driver and b"spawn_main" in cmdline:
            found.append(int(stat.parent.name))
    return found
