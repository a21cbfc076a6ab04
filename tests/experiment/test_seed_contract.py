"""The seed derivation is part of the result contract: pinned to literal values.

The literals are the ones ``docs/results.md`` ("Which seed gives which run") states; a
shifted replicate, another hash of the point, another spawn key or purpose order fails
here with the run it moved. Each value is also recomputed from the documented recipe
with hashlib and numpy alone, so the recipe the page gives is the one the code follows.
"""

from __future__ import annotations

import hashlib
import json
import zlib
from pathlib import Path

import numpy as np
import pytest

from wospp_des.engine.rng import PURPOSES, Keys, topology_rng
from wospp_des.experiment.sweep import run_seed
from wospp_des.experiment.validate import load_config, parse_config

QUICKSTART = Path(__file__).resolve().parents[2] / "experiments" / "quickstart.toml"

#: (root seed, point, replicate) -> run seed, as docs/results.md states them.
PINNED = [
    (0, {}, 0, 3383007042798803290),
    (0, {}, 1, 4974897408606140710),
    (0, {"channel.p_loss": 0.2}, 0, 4396948742944159062),
    (0, {"channel.p_loss": 0.2}, 1, 6177221061385816754),
    (7, {"channel.p_loss": 0.2}, 3, 4282937146228485400),
]


def documented_run_seed(root: int, point: dict, replicate: int) -> int:
    """The run seed by the recipe of docs/results.md, without the package's code."""
    text = json.dumps(point, sort_keys=True, separators=(",", ":"))
    words = [
        int.from_bytes(hashlib.sha256(text.encode()).digest()[4 * i : 4 * i + 4], "little")
        for i in range(4)
    ]
    seq = np.random.SeedSequence(root, spawn_key=(*words, replicate))
    return int(seq.generate_state(1, np.uint64)[0]) >> 1


@pytest.mark.parametrize(("root", "point", "replicate", "seed"), PINNED)
def test_run_seed_is_the_documented_literal(root, point, replicate, seed):
    assert run_seed(root, point, replicate) == seed
    assert documented_run_seed(root, point, replicate) == seed


def test_integral_floats_in_a_point_hash_as_integers():
    assert run_seed(0, {"topology.n": 10.0}, 0) == run_seed(0, {"topology.n": 10}, 0)
    assert run_seed(0, {"topology.n": 10}, 0) == documented_run_seed(0, {"topology.n": 10}, 0)


def test_experiment_runs_get_the_seed_of_their_own_point_and_replicate():
    runs = {
        (r.point["channel.p_loss"], r.replicate): r.seed for r in load_config(QUICKSTART).runs()
    }
    assert len(runs) == 12
    assert runs[(0.2, 0)] == 4396948742944159062
    assert runs[(0.2, 1)] == 6177221061385816754
    # a listed replicate is the same run as in the full sweep
    text = QUICKSTART.read_text(encoding="utf-8").replace("seeds = 4", "seeds = [1]")
    listed = {(r.point["channel.p_loss"], r.replicate): r.seed for r in parse_config(text).runs()}
    assert listed == {k: v for k, v in runs.items() if k[1] == 1}


def test_purpose_keys_follow_the_documented_spawn_keys():
    seed = 3383007042798803290
    keys = Keys(seed)
    assert keys.timer == 9867039109550541785
    assert keys.burst == 2469060559176669011
    for i, purpose in enumerate(PURPOSES):
        child = np.random.SeedSequence(seed, spawn_key=(1000 + i,))
        assert getattr(keys, purpose) == int(child.generate_state(1, np.uint64)[0]), purpose
    # a new purpose goes at the end, so the keys of the earlier ones never move
    assert PURPOSES == ("timer", "loss", "delay", "noise", "primitive", "fault", "burst", "clock")


def test_topology_generator_is_spawned_by_crc32_of_its_name():
    seed = 3383007042798803290
    assert zlib.crc32(b"topology") == 295198988
    expected = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(295198988,)))
    assert topology_rng(seed).random(4).tolist() == expected.random(4).tolist()
    assert topology_rng(seed).random() == 0.4963111542217702
