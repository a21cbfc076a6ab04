"""Sweeps expand lazily: points are made when asked for, the size is capped before.

A grid of 10⁶ points yields its first points at once, and a config of 10⁷ points is
refused (points x seeds above ``--max-runs``) without expanding a single point; both
are checked with :mod:`tracemalloc` (a materialised point takes hundreds of bytes, so a
few megabytes of Python allocations mean nothing was expanded in advance). An allowed
sweep is validated point by point without keeping them: ``Experiment.points`` makes
each point from its index when it is asked for.
"""

from __future__ import annotations

import itertools
import pickle
import tracemalloc

import pytest

from wospp_des.errors import ConfigError
from wospp_des.experiment.checks import columns
from wospp_des.experiment.spec import Point
from wospp_des.experiment.sweep import sweep_values
from wospp_des.experiment.validate import parse_config


def _peak_bytes(fn) -> int:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_a_huge_grid_yields_its_first_points_without_expanding_the_rest():
    grid = {"a": list(range(100)), "b": list(range(100)), "c": list(range(100))}
    first: list = []
    peak = _peak_bytes(lambda: first.extend(itertools.islice(sweep_values(grid, []), 5)))
    assert [v for _, v in first] == [{"a": 0, "b": 0, "c": c} for c in range(5)]
    assert peak < 2_000_000  # the 10⁶ points expanded would take hundreds of megabytes


def test_points_come_in_product_order_entry_by_entry():
    grid = {"x": [1, 2], "y": ["u", "v"]}
    entries = [{"p": 0}, {"p": 1}]
    got = list(sweep_values(grid, entries))
    want = [
        (i, {"p": i, "x": x, "y": y}) for i in (0, 1) for x, y in itertools.product(*grid.values())
    ]
    assert got == want


CONFIG = """\
[experiment]
name = "huge"
seeds = 1
horizon = 10

[primitive]
name = "synchronization"

[params]
t_ref = 2
tp_max = 10

[topology]
kind = "line"
n = 3

[sweep]
"channel.p_loss" = [{losses}]
"params.t_activate" = [{activations}]
"""


def test_a_sweep_of_ten_million_points_is_refused_before_expanding():
    text = CONFIG.format(
        losses=", ".join(f"{i / 10_000:.4f}" for i in range(10_000)),
        activations=", ".join(str(i) for i in range(1, 1001)),
    )
    errors: list[ConfigError] = []

    def parse() -> None:
        try:
            parse_config(text)
        except ConfigError as exc:
            errors.append(exc)

    peak = _peak_bytes(parse)
    assert errors, "a sweep of 10**7 runs was accepted"
    message = str(errors[0])
    assert "10000000 runs" in message and "--max-runs" in message
    assert peak < 50_000_000  # 10**7 points would take gigabytes


@pytest.mark.parametrize("cap", [3, 4])
def test_the_cap_counts_points_times_seeds(cap):
    text = CONFIG.format(losses="0.0, 0.5", activations="1").replace("seeds = 1", "seeds = 2")
    if cap < 4:
        with pytest.raises(ConfigError, match="4 runs"):
            parse_config(text, max_runs=cap)
    else:
        assert parse_config(text, max_runs=cap).n_runs == 4


def _grid_text(n_loss: int, n_act: int) -> str:
    return CONFIG.format(
        losses=", ".join(f"{i / 10_000:.4f}" for i in range(n_loss)),
        activations=", ".join(str(i) for i in range(1, n_act + 1)),
    )


def _count_points(monkeypatch) -> list[int]:
    """Count every :class:`Point` made from now on (however it is imported)."""
    made = [0]
    init = Point.__init__

    def counting(self, *args, **kwargs):
        made[0] += 1
        init(self, *args, **kwargs)

    monkeypatch.setattr(Point, "__init__", counting)
    return made


def test_a_large_sweep_is_validated_without_making_its_points(monkeypatch):
    made = _count_points(monkeypatch)
    exp = parse_config(_grid_text(100, 50))
    assert len(exp.points) == 5_000 and exp.n_runs == 5_000
    assert made[0] == 0, f"validation kept {made[0]} points made"
    point = exp.points[1234]  # entry-free grid: p_loss index 24, t_activate 35
    assert made[0] == 1
    assert point.values == {"channel.p_loss": 0.0024, "params.t_activate": 35}


def test_validating_a_sweep_takes_memory_that_does_not_grow_with_its_points():
    """Peak Python allocations for 500 and 5 000 points differ by the config's text.

    Kept points take kilobytes each (a deep copy of the config and its columns), so 4 500
    more of them would add well over 10 MB; the longer value lists add some 50 kB.
    """
    small = _peak_bytes(lambda: parse_config(_grid_text(10, 50)))
    large = _peak_bytes(lambda: parse_config(_grid_text(100, 50)))
    assert large - small < 2_000_000, (small, large)


MIXED = """\
[experiment]
name = "mixed"
seeds = 2
horizon = 10

[primitive]
name = "synchronization"

[params]
t_ref = 2
tp_max = 10

[topology]
kind = "line"
n = 3

[channel]
delay = 0

[sweep]
"channel.p_loss" = [0.0, 0.25, 0.5]
"params.t_ref" = [1, 2]
points = [
  {{ topology = {{ kind = "ring", n = 4 }} }},
  {{ topology = {{ kind = "line", n = 5 }}, "channel.delay" = {{ dist = "uniform", low = 0, high = 2 }} }},
]
"""


def test_points_are_made_in_expansion_order_with_their_resolved_config():
    exp = parse_config(MIXED.format())
    grid = {"channel.p_loss": [0.0, 0.25, 0.5], "params.t_ref": [1, 2]}
    entries = [
        {"topology": {"kind": "ring", "n": 4}},
        {
            "topology": {"kind": "line", "n": 5},
            "channel.delay": {"dist": "uniform", "low": 0, "high": 2},
        },
    ]
    want = [values for _, values in sweep_values(grid, entries)]
    points = exp.points
    assert len(points) == len(want) == 12
    assert [p.values for p in points] == want  # iteration
    assert [points[i].values for i in range(12)] == want  # decoding each index
    assert [p.values for p in points[-3:]] == want[-3:]
    assert points[-1] == points[11] and points[::5] == (points[0], points[5], points[10])
    with pytest.raises(IndexError):
        points[12]
    for point, values in zip(points, want, strict=True):
        assert point.config["topology"] == values["topology"]
        assert point.config["params"] == {"t_ref": values["params.t_ref"], "tp_max": 10}
        delay = values.get("channel.delay", 0)
        assert point.config["channel"] == {"delay": delay, "p_loss": values["channel.p_loss"]}
        assert point.columns == columns(point.config)
    # every access makes a fresh point: changing one changes nothing the sweep holds
    points[3].config["topology"]["n"] = 99
    points[3].values.clear()
    assert points[3].config["topology"] == {"kind": "ring", "n": 4} and points[3].values


def test_points_compare_pickle_and_keep_run_identity():
    exp = parse_config(MIXED.format())
    again = pickle.loads(pickle.dumps(exp))
    assert again == exp and again.points == exp.points
    assert again.points == tuple(exp.points) and list(again.runs()) == list(exp.runs())
    other = parse_config(MIXED.format().replace("0.25", "0.3"))
    assert other.points != exp.points
    assert len({r.run_id for r in exp.runs()}) == exp.n_runs == 24
