"""Sweeps expand lazily: points are made when asked for, the size is capped before.

A grid of 10⁶ points yields its first points at once, and a config of 10⁷ points is
refused (points x seeds above ``--max-runs``) without expanding a single point; both
are checked with :mod:`tracemalloc` (a materialised point takes hundreds of bytes, so a
few megabytes of Python allocations mean nothing was expanded in advance).
"""

from __future__ import annotations

import itertools
import tracemalloc

import pytest

from wospp_des.errors import ConfigError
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
