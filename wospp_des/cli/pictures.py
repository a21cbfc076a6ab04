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
    from wospp_des.engine.vector.simulation import VectorSimulation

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
) -> tuple[Simulation | VectorSimulation, Result]:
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


def _check_trail(trail: float | None) -> None:
    if trail is not None and not trail >= 0:
        raise ConfigError(f"--trail must be a number >= 0, got {trail}")


def _cmd_snapshot(args: argparse.Namespace) -> int:
    from wospp_des.analysis.drawing import snapshot, view
    from wospp_des.cli.options import IMAGE_FORMATS, check_output_format

    out = check_output_format(args.output, "-o/--output", IMAGE_FORMATS)
    _check_trail(args.trail)
    sim, result = run_for_pictures(args.config, seed=args.seed, point=args.point)
    times = _parse_times(args.times, sim.params.tp_max)
    trail = args.trail or 0.0
    snapshot(view(result, sim, title=sim.primitive.name), times, out, trail=trail)
    shown = ", ".join(f"{t:g}" for t in times)
    lit = f"; gold halo: broadcast in the last {trail:g} steps" if trail else ""
    print(f"wrote {out} ({len(times)} panel(s) at t = {shown}; {len(result.agents)} agents{lit})")
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from wospp_des.analysis.drawing import animate, default_trail, frame_times, view
    from wospp_des.cli.options import ANIMATION_FORMATS, check_output_format

    out = check_output_format(args.output, "-o/--output", ANIMATION_FORMATS)
    if args.frames < 1:
        raise ConfigError(f"--frames must be >= 1, got {args.frames}")
    if args.fps < 1:
        raise ConfigError(f"--fps must be >= 1, got {args.fps}")
    _check_trail(args.trail)
    sim, result = run_for_pictures(args.config, seed=args.seed, point=args.point)
    v = view(result, sim, title=sim.primitive.name)
    times = frame_times(v, args.frames)
    trail = default_trail(times) if args.trail is None else args.trail
    animate(v, out, times=times, fps=args.fps, trail=trail)
    lit = f"; gold halo: broadcast in the last {trail:g} steps" if trail else ""
    print(
        f"wrote {out} ({len(times)} frame(s), t = {times[0]:g} to {times[-1]:g}, "
        f"{args.fps} fps; {len(result.agents)} agents{lit})"
    )
    return 0


def register_cli(subparsers: Any) -> None:
    """Add ``snapshot`` and ``animate`` to an ``argparse`` subparsers object.

    Each verb's parser sets ``func`` (``args.func(args) -> int``); invalid input
    (including an output format the verb does not write) raises
    :class:`~wospp_des.errors.ConfigError`, which ``wospp`` turns into exit status 2.
    Each prints the file it wrote, with its panels or frames::

        wospp snapshot CONFIG -o FILE.png --times 0,2500,"4 tp_max" [--trail T] [--seed K]
        wospp animate CONFIG -o FILE.gif [--frames N] [--fps F] [--trail T] [--seed K]
    """
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "config", metavar="CONFIG", help="experiment config (TOML); one run of it is drawn"
    )
    common.add_argument(
        "--seed", metavar="K", type=int, default=None, help="seed (default: first run's)"
    )
    common.add_argument(
        "--point", metavar="I", type=int, default=0, help="sweep point index (default 0)"
    )
    snap = subparsers.add_parser(
        "snapshot",
        parents=[common],
        help="draw the swarm at given times into a picture (PNG, SVG, PDF)",
        description=(
            "Run one run of CONFIG with traces on and draw the swarm at each of TIMES "
            "side by side: agents coloured by state (inactive black, active red, "
            "refractory green, failed grey), with a legend. With --trail T, agents that "
            "broadcast in the last T steps before a panel get a gold halo."
        ),
    )
    snap.add_argument(
        "-o", "--output", metavar="FILE", required=True, help="picture file (.png, .svg or .pdf)"
    )
    snap.add_argument(
        "--times",
        metavar="TIMES",
        required=True,
        help="comma-separated times: steps or '<k> tp_max'",
    )
    snap.add_argument(
        "--trail",
        metavar="T",
        type=float,
        default=None,
        help="halo agents that broadcast in the last T steps before each panel (default: none)",
    )
    snap.set_defaults(func=_cmd_snapshot)
    anim = subparsers.add_parser(
        "animate",
        parents=[common],
        help="animate one run of a config into a GIF",
        description=(
            "Run one run of CONFIG with traces on and animate it into a GIF: N frames "
            "evenly spaced over the horizon, agents coloured by state, with a legend. "
            "Waves show as a trail: agents that broadcast in the last T steps before a "
            "frame get a gold halo; by default T is the time between two frames, so every "
            "broadcast shows in some frame."
        ),
    )
    anim.add_argument("-o", "--output", metavar="FILE", required=True, help="GIF file (.gif)")
    anim.add_argument(
        "--frames", metavar="N", type=int, default=60, help="number of frames (default 60)"
    )
    anim.add_argument(
        "--fps", metavar="F", type=int, default=10, help="frames per second (default 10)"
    )
    anim.add_argument(
        "--trail",
        metavar="T",
        type=float,
        default=None,
        help="halo agents that broadcast in the last T steps before each frame "
        "(default: the time between frames; 0: no halo)",
    )
    anim.set_defaults(func=_cmd_animate)
