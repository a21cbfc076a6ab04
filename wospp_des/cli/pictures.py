"""``wospp snapshot`` and ``wospp animate``: run one run of a config and draw it.

The running happens here (the experiment layer builds the run, with its ``[faults]``);
the drawing is :mod:`wospp_des.analysis.drawing`. Both are imported when a verb runs,
so ``wospp --help`` loads neither matplotlib nor the engine.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wospp_des.errors import ConfigError

if TYPE_CHECKING:
    from wospp_des.engine.simulation import Result, Simulation

__all__ = ["register_cli", "run_for_pictures"]


def _parse_times(text: str, tp_max: int) -> list[float]:
    from wospp_des.engine.simulation import parse_horizon

    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            out.append(float(part))
        except ValueError:
            out.append(parse_horizon(part, tp_max))
    if not out:
        raise ConfigError(f"--times: no times in {text!r}")
    return out


def run_for_pictures(
    config_path: str | Path, *, seed: int | None = None, point: int = 0
) -> tuple[Simulation, Result]:
    """Run one run of an experiment config with traces on; return ``(sim, result)``.

    Parameters
    ----------
    config_path
        An experiment config (``wospp_des.experiment.validate.load_config``).
    seed
        Seed of the run (default: the seed of the config's first run of ``point``).
    point
        Index of the sweep point (default 0, the first).
    """
    from wospp_des.experiment.build import build_simulation
    from wospp_des.experiment.validate import load_config

    exp = load_config(config_path)
    if not 0 <= point < len(exp.points):
        raise ConfigError(f"--point must be in 0..{len(exp.points) - 1}, got {point}")
    specs = [s for s in exp.runs() if s.point == exp.points[point].values]
    spec = specs[0]
    config = {k: dict(v) for k, v in spec.config.items()}
    config.setdefault("output", {})["traces"] = True
    run_seed = spec.seed if seed is None else seed
    base = Path(spec.base_dir) if spec.base_dir is not None else None
    sim, horizon = build_simulation(config, run_seed, base_dir=base)  # applies [faults]
    return sim, sim.run(horizon)


def _cmd_snapshot(args: argparse.Namespace) -> int:
    from wospp_des.analysis.drawing import snapshot, view

    sim, result = run_for_pictures(args.config, seed=args.seed, point=args.point)
    times = _parse_times(args.times, sim.params.tp_max)
    snapshot(view(result, sim, title=sim.primitive.name), times, args.output)
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from wospp_des.analysis.drawing import animate, view

    sim, result = run_for_pictures(args.config, seed=args.seed, point=args.point)
    animate(
        view(result, sim, title=sim.primitive.name), args.output, frames=args.frames, fps=args.fps
    )
    return 0


def register_cli(subparsers: Any) -> None:
    """Add ``snapshot`` and ``animate`` to an ``argparse`` subparsers object.

    Each verb's parser sets ``func`` (``args.func(args) -> int``); invalid input
    raises :class:`~wospp_des.errors.ConfigError`, which ``wospp`` turns into exit
    status 2::

        wospp snapshot CONFIG -o FILE.png --times 0,2500,"4 tp_max" [--seed K] [--point I]
        wospp animate CONFIG -o FILE.gif [--seed K] [--frames N] [--fps F] [--point I]
    """
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("config", help="experiment config (TOML); one run of it is drawn")
    common.add_argument("--seed", type=int, default=None, help="seed (default: first run's)")
    common.add_argument("--point", type=int, default=0, help="sweep point index (default 0)")
    snap = subparsers.add_parser(
        "snapshot", parents=[common], help="draw the swarm at given times into a PNG"
    )
    snap.add_argument("-o", "--output", required=True, help="output PNG file")
    snap.add_argument("--times", required=True, help="comma-separated times: steps or '<k> tp_max'")
    snap.set_defaults(func=_cmd_snapshot)
    anim = subparsers.add_parser(
        "animate", parents=[common], help="animate one run of a config into a GIF"
    )
    anim.add_argument("-o", "--output", required=True, help="output GIF file")
    anim.add_argument("--frames", type=int, default=60, help="number of frames (default 60)")
    anim.add_argument("--fps", type=int, default=10, help="frames per second (default 10)")
    anim.set_defaults(func=_cmd_animate)
