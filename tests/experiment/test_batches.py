"""Vector-engine runs done in groups: which runs go together, and that nothing changes.

:func:`group_runs` puts runs that differ only in topology and seed into one task;
:func:`run_group` does a group as one batch. The result tables must be those of the
runs done alone (``batch=False``) and those of the SimPy engine, bit for bit; a run that
cannot be built, or a batch that raises, must leave every run's row as it is without
grouping.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

import wospp_des.engine.vector.batch as batch_module
from wospp_des.experiment import batches
from wospp_des.experiment.batches import MAX_AGENTS, MAX_RUNS, MIN_SPLIT, group_runs
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.spec import RunSpec
from wospp_des.experiment.validate import load_config

from helpers.results import read

SWEPT = """\
[experiment]
name = "grouped"
seeds = 3
horizon = "3 tp_max"
engine = "{engine}"

[primitive]
name = "size_estimation"

[params]
t_ref = 5
tp_max = 40

[topology]
kind = "random_disc"
n = 10
radius = 1.0
{topology}

[sweep]
{sweep}

[output]
traces = false
"""

#: Three swarm sizes at two loss rates: two groups of nine runs.
SIZES = '"topology.n" = [6, 10, 14]\n"channel.p_loss" = [0.0, 0.2]'


def write(
    tmp_path: Path, *, engine: str = "vector", sweep: str = SIZES, topology: str = ""
) -> Path:
    path = tmp_path / f"grouped-{engine}.toml"
    path.write_text(SWEPT.format(engine=engine, sweep=sweep, topology=topology), encoding="utf-8")
    return path


def tables(out: Path) -> dict[str, pd.DataFrame]:
    """The runs and metrics tables without wall times and the engine column."""
    runs = read(out, "runs")
    return {
        "runs": runs.drop(
            columns=[c for c in ("experiment.engine", "engine") if c in runs.columns]
        ),
        "metrics": read(out, "metrics"),
    }


def assert_same_tables(a: Path, b: Path) -> None:
    ta, tb = tables(a), tables(b)
    for name in ta:
        pd.testing.assert_frame_equal(ta[name], tb[name], check_exact=True)


@pytest.fixture
def batch_calls(monkeypatch) -> list[int]:
    """The sizes of the batches run in this process (``run_batch`` spied on)."""
    calls: list[int] = []
    real = batch_module.run_batch

    def spy(simulations, until):
        calls.append(len(simulations))
        return real(simulations, until)

    monkeypatch.setattr(batch_module, "run_batch", spy)
    return calls


# --- which runs go together -------------------------------------------------------


def spec(i: int, *, n: int | None = 10, **sections) -> RunSpec:
    """A run spec whose resolved config is a vector run, with ``sections`` replaced."""
    config = {
        "experiment": {"engine": "vector", "horizon": 100},
        "primitive": {"name": "size_estimation"},
        "params": {"t_ref": 5, "tp_max": 20},
        "topology": {"kind": "random_disc", "radius": 1.0, **({"n": n} if n is not None else {})},
        "channel": {"p_loss": 0.0},
        "output": {"traces": False},
    }
    for key, value in sections.items():
        config[key] = {**config.get(key, {}), **value}
    return RunSpec(f"r{i}", 0, i, "hash", {}, config, {}, None)


def ids(groups) -> list[list[str]]:
    return [[s.run_id for s in g] for g in groups]


def test_runs_differing_only_in_topology_and_seed_go_in_one_group_in_order():
    specs = [spec(0, n=10), spec(1, n=20), spec(2, topology={"kind": "ring"}, n=7)]
    specs.append(spec(3, params={"t_ref": 6}))  # another point of the sweep
    specs.append(spec(4, n=30))
    assert ids(group_runs(specs, 1)) == [["r0", "r1", "r2", "r4"], ["r3"]]


def test_runs_of_other_periods_and_horizons_go_together_longest_first():
    """Size estimation declares that tp_max may vary in a batch; every run keeps its own
    horizon, and runs of equal horizon stay in sweep order."""
    specs = [
        spec(0, params={"tp_max": 10}, experiment={"horizon": "5 tp_max"}),
        spec(1, params={"tp_max": 30}, experiment={"horizon": "5 tp_max"}),
        spec(2, experiment={"horizon": 300}),
        spec(3, params={"tp_max": 30}, experiment={"horizon": "5 tp_max"}),
    ]
    assert ids(group_runs(specs, 1)) == [["r2", "r1", "r3", "r0"]]
    # leader election's vector forms read tp_max directly: its periods go apart
    led = [
        spec(i, primitive={"name": "leader_election"}, params={"tp_max": 10 + i}) for i in range(2)
    ]
    assert ids(group_runs(led, 1)) == [["r0"], ["r1"]]


@pytest.mark.parametrize(
    "sections",
    [
        {"experiment": {"engine": "simpy"}},
        {"output": {"traces": True}},
        {"faults": {"crash": 0.1}},
    ],
    ids=["simpy", "traces", "faults"],
)
def test_simpy_runs_traced_runs_and_runs_with_faults_go_alone(sections):
    specs = [spec(i, **sections) for i in range(4)]
    assert ids(group_runs(specs, 1)) == [[f"r{i}"] for i in range(4)]


def test_runs_of_other_params_channel_sampling_or_base_dir_go_apart():
    specs = [
        spec(0),
        spec(1, params={"t_ref": 6}),
        spec(2, channel={"p_loss": 0.1}),
        spec(3, experiment={"sample_every": 7}),
        spec(4, params={"t_ref": 5.0}),  # 5.0 is not the config's 5
        spec(5),
    ]
    specs.append(RunSpec("r6", 0, 6, "hash", {}, specs[0].config, {}, "/elsewhere"))
    assert ids(group_runs(specs, 1)) == [["r0", "r5"], ["r1"], ["r2"], ["r3"], ["r4"], ["r6"]]


def test_a_group_holds_at_most_max_runs():
    specs = [spec(i, n=1) for i in range(2 * MAX_RUNS + 1)]
    sizes = [len(g) for g in group_runs(specs, 1)]
    assert sizes == [MAX_RUNS, MAX_RUNS, 1]
    assert [s.run_id for g in group_runs(specs, 1) for s in g] == [s.run_id for s in specs]


def test_a_group_holds_at_most_max_agents():
    big = MAX_AGENTS // 3 + 1  # three of them are one too many
    specs = [spec(i, n=big) for i in range(5)]
    assert ids(group_runs(specs, 1)) == [["r0", "r1"], ["r2", "r3"], ["r4"]]
    # a run larger than the cap goes alone; so does one whose size the section hides
    specs = [spec(0, n=MAX_AGENTS + 1), spec(1, n=None), spec(2, n=MAX_AGENTS), spec(3, n=5)]
    assert ids(group_runs(specs, 1)) == [["r0"], ["r1"], ["r2"], ["r3"]]


def test_groups_are_split_for_idle_workers_but_not_below_min_split():
    specs = [spec(i) for i in range(8 * MIN_SPLIT)]
    assert [len(g) for g in group_runs(specs, 1)] == [8 * MIN_SPLIT]
    assert [len(g) for g in group_runs(specs, 2)] == [2 * MIN_SPLIT] * 4
    # eight workers would want sixteen groups; halves of ten are the smallest made
    assert [len(g) for g in group_runs(specs, 8)] == [MIN_SPLIT] * 8
    assert [s.run_id for g in group_runs(specs, 8) for s in g] == [s.run_id for s in specs]
    # a group smaller than two halves of MIN_SPLIT stays whole
    few = specs[: 2 * MIN_SPLIT - 1]
    assert [len(g) for g in group_runs(few, 4)] == [2 * MIN_SPLIT - 1]
    # the largest is split first (the first of equals); one worker splits nothing
    other = [spec(100 + i, params={"t_ref": 6}) for i in range(2 * MIN_SPLIT)]
    groups = group_runs(specs[: 4 * MIN_SPLIT] + other, 2)
    # (then ordered longest first: the halves of the first half are the short ones)
    assert [len(g) for g in groups] == [2 * MIN_SPLIT, 2 * MIN_SPLIT, MIN_SPLIT, MIN_SPLIT]
    assert [g[0].run_id for g in groups] == ["r20", "r100", "r0", "r10"]
    assert [len(g) for g in group_runs(specs[: 4 * MIN_SPLIT] + other, 1)] == [40, 20]
    assert batches.runs_alone(specs[:3]) == [(s,) for s in specs[:3]]


def test_with_several_workers_the_longest_groups_come_first():
    """Horizon times agents decides; ties keep sweep order; one worker keeps sweep order."""
    short = [spec(i, params={"t_ref": 1}) for i in range(3)]
    long_ = [spec(10 + i, params={"t_ref": 2}, experiment={"horizon": 400}) for i in range(3)]
    big = [spec(20 + i, params={"t_ref": 3}, n=50) for i in range(3)]
    both = short + long_ + big
    one = [["r0", "r1", "r2"], ["r10", "r11", "r12"], ["r20", "r21", "r22"]]
    assert ids(group_runs(both, 1)) == one
    # work 100 * 31, 400 * 31 and 100 * 151
    assert ids(group_runs(both, 2)) == [one[2], one[1], one[0]]


# --- the same tables -----------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_grouped_runs_give_the_tables_of_runs_alone_and_of_the_simpy_engine(
    tmp_path, workers, batch_calls
):
    exp = load_config(write(tmp_path))
    assert [len(g) for g in group_runs(list(exp.runs()), workers)] == [9, 9]
    run_experiment(exp, tmp_path / "grouped", workers=workers, progress=False)
    if workers == 1:
        assert batch_calls == [9, 9]
    run_experiment(exp, tmp_path / "alone", workers=1, progress=False, batch=False)
    simpy = load_config(write(tmp_path, engine="simpy"))
    run_experiment(simpy, tmp_path / "simpy", workers=1, progress=False)
    assert (read(tmp_path / "grouped", "runs")["status"] == "ok").all()
    assert_same_tables(tmp_path / "grouped", tmp_path / "alone")
    assert_same_tables(tmp_path / "grouped", tmp_path / "simpy")


def test_a_run_that_cannot_be_built_fails_alone_with_the_error_it_gives_alone(
    tmp_path, batch_calls
):
    # 10 agents in a disc of radius 0.5 always connect; in one of radius 50 never
    config = write(tmp_path, sweep='"topology.radius" = [0.5, 50.0]', topology="max_tries = 2")
    exp = load_config(config)
    assert [len(g) for g in group_runs(list(exp.runs()), 1)] == [6]
    run_experiment(exp, tmp_path / "grouped", workers=1, progress=False)
    assert batch_calls == [3]
    run_experiment(exp, tmp_path / "alone", workers=1, progress=False, batch=False)
    runs = read(tmp_path / "grouped", "runs")
    assert (runs["status"] == runs["topology.radius"].map({0.5: "ok", 50.0: "failed"})).all()
    assert runs["error"].dropna().str.contains("no connected placement").all()
    assert_same_tables(tmp_path / "grouped", tmp_path / "alone")


def test_a_batch_that_raises_is_redone_run_by_run(tmp_path, monkeypatch):
    raised: list[int] = []

    def broken(simulations, until):
        raised.append(len(simulations))
        raise RuntimeError("the batch broke")

    monkeypatch.setattr(batch_module, "run_batch", broken)
    exp = load_config(write(tmp_path, sweep='"topology.n" = [6, 10]'))
    run_experiment(exp, tmp_path / "grouped", workers=1, progress=False)
    assert raised == [6]
    run_experiment(exp, tmp_path / "alone", workers=1, progress=False, batch=False)
    assert (read(tmp_path / "grouped", "runs")["status"] == "ok").all()
    assert_same_tables(tmp_path / "grouped", tmp_path / "alone")


def test_a_group_the_engine_refuses_is_run_one_by_one(tmp_path, monkeypatch, batch_calls):
    monkeypatch.setattr(batch_module, "batch_problem", lambda sims: "not these")
    exp = load_config(write(tmp_path, sweep='"topology.n" = [6, 10]'))
    run_experiment(exp, tmp_path / "grouped", workers=1, progress=False)
    assert batch_calls == []
    run_experiment(exp, tmp_path / "alone", workers=1, progress=False, batch=False)
    assert_same_tables(tmp_path / "grouped", tmp_path / "alone")


def test_a_pool_task_whose_rows_are_too_large_for_the_pipe_sends_them_as_a_file(
    tmp_path, monkeypatch
):
    from wospp_des.experiment import executors

    group = tuple(load_config(write(tmp_path, sweep='"topology.n" = [6, 10]')).runs())
    folder = tmp_path / "metrics"
    folder.mkdir()
    direct = executors._received(executors._staged_group(group, {"metrics": str(folder)}))
    monkeypatch.setattr(executors, "PIPE_BYTES", 0)
    sent = executors._staged_group(group, {"metrics": str(folder)})
    assert isinstance(sent, str) and Path(sent).parent == folder
    received = executors._received(sent)
    assert not Path(sent).exists()
    assert [o.run_id for o in received] == [s.run_id for s in group]
    for a, b in zip(direct, received, strict=True):
        assert {**a.row, "wall_s": 0} == {**b.row, "wall_s": 0}
        pd.testing.assert_frame_equal(pd.read_parquet(a.metrics), pd.read_parquet(b.metrics))


def test_a_batch_problem_that_raises_means_run_by_run(tmp_path, monkeypatch, batch_calls):
    def broken(simulations):
        raise RuntimeError("cannot tell")

    monkeypatch.setattr(batch_module, "batch_problem", broken)
    exp = load_config(write(tmp_path, sweep='"topology.n" = [6, 10]'))
    run_experiment(exp, tmp_path / "grouped", workers=1, progress=False)
    assert batch_calls == []
    run_experiment(exp, tmp_path / "alone", workers=1, progress=False, batch=False)
    assert (read(tmp_path / "grouped", "runs")["status"] == "ok").all()
    assert_same_tables(tmp_path / "grouped", tmp_path / "alone")


def test_sizes_come_from_the_topology_section_and_unknown_ones_go_alone():
    grid = [spec(i, n=None, topology={"kind": "grid", "rows": 100, "cols": 100}) for i in range(4)]
    assert [len(g) for g in group_runs(grid, 1)] == [2, 2]  # 10,000 agents each
    files = [
        spec(10 + i, n=None, topology={"kind": "graphml", "path": "net.graphml"}) for i in range(3)
    ]
    assert ids(group_runs(files, 1)) == [["r10"], ["r11"], ["r12"]]
