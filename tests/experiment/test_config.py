"""Experiment configs: parsing, validation messages, sweep expansion, seeds."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from wospp_des.errors import ConfigError
from wospp_des.experiment.build import primitive_class
from wospp_des.experiment.sweep import canonical_json, run_id, run_seed
from wospp_des.experiment.validate import load_config, parse_config

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "experiments"

BASE = """\
[experiment]
name = "t"
seeds = 2
horizon = "2 tp_max"

[primitive]
name = "synchronization"

[params]
t_ref = 5
tp_max = 20

[topology]
kind = "random_disc"
n = 8
radius = 1.0

[channel]
p_loss = 0.0
"""


def write(tmp_path: Path, text: str, name: str = "exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def error_of(tmp_path: Path, text: str) -> str:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    return str(info.value)


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


# -- parsing -----------------------------------------------------------------------------
def test_base_config_parses(tmp_path):
    exp = load_config(write(tmp_path, BASE))
    assert exp.name == "t"
    assert exp.replicates == (0, 1)
    assert exp.root_seed == 0
    assert exp.n_runs == 2
    assert exp.sweep_keys == ()
    (point,) = exp.points
    assert point.values == {}
    cols = point.columns
    assert cols["primitive"] == "synchronization"
    assert cols["params.t_ref"] == 5
    assert cols["params.t_activate"] == 1  # default filled in
    assert cols["params.threshold"] is None  # primitive option default
    assert cols["topology.kind"] == "random_disc"
    assert cols["channel.p_loss"] == 0.0
    assert cols["channel.sectors"] == 0
    assert cols["experiment.sample_every"] == 2  # engine default tp_max // 10


def test_name_defaults_to_file_stem(tmp_path):
    text = BASE.replace('name = "t"\n', "")
    assert load_config(write(tmp_path, text, "my_study.toml")).name == "my_study"


def test_seeds_list_gives_replicate_indices(tmp_path):
    count = load_config(write(tmp_path, BASE.replace("seeds = 2", "seeds = 5"), "a.toml"))
    listed = load_config(write(tmp_path, BASE.replace("seeds = 2", "seeds = [1, 4]"), "b.toml"))
    seeds = {s.replicate: s.seed for s in count.runs()}
    assert [(s.replicate, s.seed) for s in listed.runs()] == [(1, seeds[1]), (4, seeds[4])]


def test_module_class_primitive():
    cls = primitive_class("helpers.primitives:Exploding")
    assert cls.__name__ == "Exploding"
    with pytest.raises(ConfigError, match="cannot import module"):
        primitive_class("no_such_module_xyz:Thing")
    with pytest.raises(ConfigError, match="not a Primitive subclass"):
        primitive_class("helpers.primitives:Nope")


# -- validation: one test per kind of error ----------------------------------------------
def test_toml_syntax_error_names_file_and_line(tmp_path):
    text = BASE.replace("t_ref = 5", "t_ref = = 5")
    msg = error_of(tmp_path, text)
    assert "exp.toml:" in msg and "not valid TOML" in msg
    assert f":{line_of(text, 't_ref = = 5')}:" in msg


def test_unknown_section(tmp_path):
    text = BASE.replace("[channel]", "[chanel]")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, '[chanel]')}:" in msg
    assert "chanel" in msg and "did you mean 'channel'" in msg


def test_unknown_key_in_experiment(tmp_path):
    text = BASE.replace("seeds = 2", "seeds = 2\nhorizn = 5")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'horizn')}: experiment.horizn" in msg
    assert "did you mean 'horizon'" in msg


def test_unknown_params_key(tmp_path):
    text = BASE.replace("tp_max = 20", "tp_mx = 20")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'tp_mx')}: params.tp_mx" in msg
    assert "did you mean 'tp_max'" in msg


def test_unknown_channel_key(tmp_path):
    text = BASE.replace("p_loss = 0.0", "ploss = 0.0")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'ploss')}: channel.ploss" in msg
    assert "did you mean 'p_loss'" in msg


def test_unknown_topology_parameter(tmp_path):
    text = BASE.replace("radius = 1.0", "radios = 1.0")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'radios')}:" in msg
    assert "topology.radios" in msg and "radius" in msg


def test_wrong_type_of_seeds(tmp_path):
    text = BASE.replace("seeds = 2", 'seeds = "ten"')
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'seeds')}: experiment.seeds" in msg
    assert "a string" in msg


def test_wrong_type_of_param(tmp_path):
    text = BASE.replace("t_ref = 5", 't_ref = "5"')
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 't_ref')}:" in msg and "params.t_ref" in msg


def test_out_of_range_param(tmp_path):
    text = BASE.replace("tp_max = 20", "tp_max = 0")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'tp_max = 0')}:" in msg
    assert "params.tp_max must be >= 1" in msg


def test_out_of_range_channel(tmp_path):
    text = BASE.replace("p_loss = 0.0", "p_loss = 1.5")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'p_loss = 1.5')}:" in msg
    assert "channel.p_loss must be a probability" in msg


def test_bad_horizon(tmp_path):
    text = BASE.replace('"2 tp_max"', '"two tp_max"')
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'horizon')}:" in msg and "experiment.horizon" in msg


def test_missing_horizon(tmp_path):
    text = BASE.replace('horizon = "2 tp_max"\n', "")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, '[experiment]')}:" in msg and "horizon is missing" in msg


def test_missing_primitive_and_topology_kind(tmp_path):
    text = BASE.replace('name = "synchronization"', "")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, '[primitive]')}:" in msg and "primitive.name is missing" in msg
    text = BASE.replace('kind = "random_disc"', "")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, '[topology]')}:" in msg and "topology.kind is missing" in msg


def test_required_keys_may_come_from_the_sweep(tmp_path):
    text = BASE.replace('horizon = "2 tp_max"\n', "") + (
        '\n[sweep]\n"experiment.horizon" = [10, "1 tp_max"]\n'
    )
    exp = load_config(write(tmp_path, text))
    assert [p.columns["experiment.horizon"] for p in exp.points] == [10, "1 tp_max"]


def test_unknown_primitive(tmp_path):
    text = BASE.replace('"synchronization"', '"synchronisation"')
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'synchronisation')}: primitive.name" in msg
    assert "did you mean 'synchronization'" in msg


def test_sweep_key_naming_nothing(tmp_path):
    text = BASE + '\n[sweep]\n"channel.ploss" = [0.0, 0.1]\n'
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'channel.ploss')}:" in msg
    assert "names nothing" in msg and "did you mean 'channel.p_loss'" in msg


def test_sweep_key_in_unknown_section(tmp_path):
    text = BASE + '\n[sweep]\n"param.t_ref" = [1, 2]\n'
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'param.t_ref')}:" in msg
    assert "names nothing" in msg and "did you mean 'params'" in msg


def test_sweep_params_key_naming_nothing(tmp_path):
    text = BASE + '\n[sweep]\n"params.tp_mx" = [10, 20]\n'
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'params.tp_mx')}:" in msg
    assert "params.tp_mx" in msg and "did you mean 'tp_max'" in msg


def test_sweep_value_must_be_a_list(tmp_path):
    text = BASE + '\n[sweep]\n"channel.p_loss" = 0.5\n'
    msg = error_of(tmp_path, text)
    line = line_of(text, "= 0.5")
    assert f"exp.toml:{line}: sweep.channel.p_loss" in msg
    assert "non-empty list" in msg


def test_bad_swept_value_is_caught_before_running(tmp_path):
    text = BASE + '\n[sweep]\n"channel.p_loss" = [0.1, 2.0]\n'
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, '[0.1, 2.0]')}:" in msg
    assert "channel.p_loss must be a probability" in msg
    assert "sweep point channel.p_loss = 2" in msg


def test_duplicate_sweep_value(tmp_path):
    text = BASE + '\n[sweep]\n"channel.p_loss" = [0.1, 0.1]\n'
    assert "twice" in error_of(tmp_path, text)


def test_point_conflicting_with_grid(tmp_path):
    text = BASE + '\n[sweep]\n"params.t_ref" = [1, 2]\npoints = [{ "params.t_ref" = 3 }]\n'
    msg = error_of(tmp_path, text)
    assert "both a grid key and set by a point" in msg
    assert f"exp.toml:{line_of(text, 'points')}:" in msg


def test_bad_value_in_points(tmp_path):
    text = (
        BASE + '\n[sweep]\npoints = [\n  { "params.t_ref" = 3 },\n  { "params.t_ref" = -1 },\n]\n'
    )
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, '-1')}:" in msg and "params.t_ref must be >= 0" in msg


def test_unknown_option_of_swept_primitive(tmp_path):
    text = (
        BASE.replace("t_ref = 5", "t_ref = 5\nthreshold = 0.5")
        + '\n[sweep]\n"primitive.name" = ["synchronization", "size_estimation"]\n'
    )
    msg = error_of(tmp_path, text)
    assert "params.threshold: unknown key" in msg and "size_estimation" in msg


def test_line_comes_from_the_error_key_in_a_sweep_point(tmp_path):
    # The second point's value is bad: the line is that point's, found from the key the
    # error carries ("channel.p_loss"), not from the text of the message.
    text = BASE + (
        '\n[sweep]\npoints = [\n  { "channel.p_loss" = 0.1 },\n  { "channel.p_loss" = 2.5 },\n]\n'
    )
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, '2.5')}: channel.p_loss must be a probability" in msg
    assert "(in sweep point channel.p_loss = 2.5)" in msg
    with pytest.raises(ConfigError) as info:
        load_config(write(tmp_path, text))
    assert info.value.key == "channel.p_loss"  # the key stays data for the caller


def test_line_of_a_primitive_option_is_its_params_line(tmp_path):
    # The message says primitive.threshold, the key is params.threshold: its line is found.
    text = BASE.replace("t_ref = 5", "t_ref = 5\nthreshold = 10.0")
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'threshold = 10.0')}: primitive.threshold" in msg


def test_line_of_a_faults_key(tmp_path):
    text = BASE + "\n[faults]\nfail_rate = 2.0\n"
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'fail_rate')}: faults.fail_rate must be a probability" in msg


def test_faults_selector_must_be_a_table(tmp_path):
    text = BASE + "\n[faults]\nabsent = 5\n"
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'absent')}: faults.absent must be a table" in msg
    text = BASE + "\n[faults]\nabsent = { agents = [[1, 2]] }\n"
    msg = error_of(tmp_path, text)
    assert (
        f"exp.toml:{line_of(text, 'absent')}: faults.absent.agents must be a list of node ids"
        in msg
    )


def test_wrong_type_of_topology_parameter(tmp_path):
    text = BASE.replace("n = 8", 'n = "eight"')
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'eight')}: topology.n must be an integer" in msg
    text = BASE.replace('kind = "random_disc"\nn = 8\nradius = 1.0', 'kind = "edgelist"\npath = 1')
    msg = error_of(tmp_path, text)  # not a file descriptor
    assert f"exp.toml:{line_of(text, 'path = 1')}: topology.path must be a file path" in msg
    text = BASE.replace("n = 8", "n = 0")
    msg = error_of(tmp_path, text)  # the generator's own check, made without drawing
    assert f"exp.toml:{line_of(text, 'n = 0')}: topology.n must be an integer >= 1, got 0" in msg


def test_option_clashing_with_the_timing_is_caught_before_running(tmp_path):
    # size_estimation's correction needs tp_max > t_activate + t_ref + quiet_margin + 1;
    # only one point of the sweep breaks it.
    text = (
        BASE.replace('"synchronization"', '"size_estimation"').replace(
            "tp_max = 20", "tp_max = 20\ncorrect = true"
        )
        + '\n[sweep]\n"params.quiet_margin" = [2, 30]\n'
    )
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'correct = true')}: primitive.correct needs tp_max" in msg
    assert "params.quiet_margin = 30" in msg


def test_missing_topology_file_is_named(tmp_path):
    text = BASE.replace(
        'kind = "random_disc"\nn = 8\nradius = 1.0', 'kind = "graphml"\npath = "nowhere.graphml"'
    )
    msg = error_of(tmp_path, text)
    assert f"exp.toml:{line_of(text, 'nowhere')}: topology.path: file not found" in msg
    assert str(tmp_path / "nowhere.graphml") in msg


def test_topology_file_is_parsed_once_and_checked_for_positions(tmp_path, monkeypatch):
    import wospp_des.experiment.checks as checks

    (tmp_path / "g.edgelist").write_text("0 1\n1 2\n2 0\n", encoding="utf-8")
    text = BASE.replace(
        'kind = "random_disc"\nn = 8\nradius = 1.0', 'kind = "edgelist"\npath = "g.edgelist"'
    )
    calls = []
    real = checks.build_topology
    monkeypatch.setattr(checks, "build_topology", lambda *a, **k: calls.append(1) or real(*a, **k))
    swept = text + '\n[sweep]\n"channel.p_loss" = [0.0, 0.1, 0.2]\n'
    assert load_config(write(tmp_path, swept)).n_runs == 6
    assert len(calls) == 1
    # swarm_center uses the direction of arrival: the file has no positions
    msg = error_of(tmp_path, text.replace('"synchronization"', '"swarm_center"'))
    assert f"exp.toml:{line_of(text, '[topology]')}:" in msg
    assert "needs direction of arrival" in msg


def test_large_generated_topology_validates_without_drawing_it(tmp_path, monkeypatch):
    import time

    import wospp_des.topology.generators as generators

    def never(*args, **kwargs):
        raise AssertionError("validation drew the topology")

    monkeypatch.setattr(generators, "_disc_points", never)
    monkeypatch.setattr(generators, "geometric_graph", never)
    text = BASE.replace("n = 8", "n = 1_000_000").replace("radius = 1.0", "radius = 250.0")
    text += '\n[sweep]\n"params.t_ref" = [1, 2, 3, 4, 5]\n'
    t0 = time.perf_counter()
    exp = load_config(write(tmp_path, text))
    assert time.perf_counter() - t0 < 1.0
    assert exp.n_runs == 10 and exp.points[0].columns["topology.n"] == 1_000_000


def test_type_error_inside_the_code_is_not_invalid_input(tmp_path, monkeypatch):
    from wospp_des.primitives.synchronization import Synchronization

    def broken(self):
        raise TypeError("a bug, not the user's input")

    monkeypatch.setattr(Synchronization, "validate", broken)
    with pytest.raises(TypeError, match="a bug"):
        load_config(write(tmp_path, BASE))


# -- expansion ---------------------------------------------------------------------------
def test_grid_expands_as_full_product_in_order(tmp_path):
    text = BASE + '\n[sweep]\n"channel.p_loss" = [0.0, 0.5]\n"topology.n" = [5, 6, 7]\n'
    exp = load_config(write(tmp_path, text))
    assert exp.sweep_keys == ("channel.p_loss", "topology.n")
    assert [p.values for p in exp.points] == [
        {"channel.p_loss": a, "topology.n": b} for a in (0.0, 0.5) for b in (5, 6, 7)
    ]
    assert exp.n_runs == 12
    assert exp.points[4].config["topology"]["n"] == 6
    assert exp.points[4].columns["channel.p_loss"] == 0.5


def test_points_combine_with_grid_and_tables_replace(tmp_path):
    text = BASE + textwrap.dedent(
        """
        [sweep]
        "channel.p_loss" = [0.0, 0.5]
        topology = [{ kind = "random_disc", n = 5, radius = 1.0 }, { kind = "line", n = 4 }]
        points = [
            { "primitive.name" = "synchronization", "params.t_ref" = 3 },
            { "primitive.name" = "leader_election", "params.t_ref" = 4 },
        ]
        """
    )
    exp = load_config(write(tmp_path, text))
    assert len(exp.points) == 2 * 2 * 2
    assert exp.sweep_keys[:2] == ("primitive", "params.t_ref")
    assert {"topology.kind", "topology.n", "topology.radius", "channel.p_loss"} <= set(
        exp.sweep_keys
    )
    line_point = next(p for p in exp.points if p.values["topology"]["kind"] == "line")
    assert line_point.config["topology"] == {"kind": "line", "n": 4}
    assert "topology.radius" not in line_point.columns
    assert {p.columns["primitive"] for p in exp.points} == {
        "synchronization",
        "leader_election",
    }


def test_canonical_json_ignores_int_float_and_key_order():
    assert canonical_json({"b": 1.0, "a": [0, 2.5]}) == canonical_json({"a": [0.0, 2.5], "b": 1})


# -- seeds and ids -----------------------------------------------------------------------
def _ids(exp):
    return {(canonical_json(s.point), s.replicate): (s.run_id, s.seed) for s in exp.runs()}


def test_seeds_stable_when_sweep_grows(tmp_path):
    small = load_config(
        write(tmp_path, BASE + '\n[sweep]\n"channel.p_loss" = [0.0, 0.2]\n', "a.toml")
    )
    big = load_config(
        write(tmp_path, BASE + '\n[sweep]\n"channel.p_loss" = [0.0, 0.1, 0.2, 0.3]\n', "b.toml")
    )
    assert small.config_hash == big.config_hash
    old, new = _ids(small), _ids(big)
    assert old.items() <= new.items()
    assert len(new) == 8


def test_seeds_stable_when_seeds_grow(tmp_path):
    text = BASE + '\n[sweep]\n"topology.n" = [5, 6]\n'
    few = load_config(write(tmp_path, text, "a.toml"))
    many = load_config(write(tmp_path, text.replace("seeds = 2", "seeds = 7"), "b.toml"))
    assert few.config_hash == many.config_hash
    assert _ids(few).items() <= _ids(many).items()
    assert len({seed for _, seed in _ids(many).values()}) == 14


def test_seed_and_hash_depend_on_what_matters(tmp_path):
    a = load_config(write(tmp_path, BASE, "a.toml"))
    b = load_config(write(tmp_path, BASE.replace("seeds = 2", "seeds = 2\nseed = 1"), "b.toml"))
    c = load_config(write(tmp_path, BASE.replace("t_ref = 5", "t_ref = 6"), "c.toml"))
    renamed = load_config(write(tmp_path, BASE.replace('name = "t"', 'name = "u"'), "d.toml"))
    assert a.config_hash != b.config_hash != c.config_hash
    assert renamed.config_hash == a.config_hash
    assert [s.seed for s in a.runs()] != [s.seed for s in b.runs()]
    # the root seed and the point decide the seed; the rest of the config does not
    assert [s.seed for s in a.runs()] == [s.seed for s in c.runs()]
    assert [s.run_id for s in a.runs()] != [s.run_id for s in c.runs()]


def test_run_seed_and_id_are_fixed_functions():
    assert run_seed(0, {}, 0) == run_seed(0, {}, 0)
    assert run_seed(0, {"channel.p_loss": 0}, 0) == run_seed(0, {"channel.p_loss": 0.0}, 0)
    assert run_seed(0, {}, 0) != run_seed(0, {}, 1)
    assert 0 <= run_seed(123, {"x": 1}, 5) < 2**63
    assert len(run_id("abc", {}, 0)) == 16


def test_parse_config_without_file():
    exp = parse_config(BASE)
    assert exp.path is None and exp.n_runs == 2


# -- shipped experiments -----------------------------------------------------------------
SHIPPED = sorted(EXPERIMENTS.glob("*.toml"))


def _needs_intel_lab(path: Path) -> bool:
    return "intel_lab" in path.read_text(encoding="utf-8")


def _has_intel_lab() -> bool:
    try:
        from wospp_des.topology import KINDS
    except ImportError:
        return False
    return "intel_lab" in KINDS


@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_config_validates(path):
    if _needs_intel_lab(path) and not _has_intel_lab():
        pytest.skip("the topology package with the intel_lab dataset is not available")
    exp = load_config(path)
    assert exp.n_runs >= 1


def test_shipped_configs_cover_the_paper():
    names = {p.stem for p in SHIPPED}
    assert {
        "quickstart",
        "fig04_leader_election",
        "fig05_synchronization",
        "fig08_size_estimation",
        "fig09_size_estimation",
        "resilience",
    } <= names


def test_figure_9_grid():
    exp = load_config(EXPERIMENTS / "fig09_size_estimation.toml")
    ns = sorted({p.columns["topology.n"] for p in exp.points})
    tps = sorted({p.columns["params.tp_max"] for p in exp.points})
    assert ns == list(range(10, 101, 10))
    assert tps == list(range(100, 1501, 100))
    assert {p.columns["topology.radius"] for p in exp.points} == {1.0}
    assert {p.columns["params.t_ref"] for p in exp.points} == {5}
    assert {p.columns["experiment.horizon"] for p in exp.points} == {"25 tp_max"}
