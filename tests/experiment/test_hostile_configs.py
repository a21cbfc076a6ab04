"""Hostile configs: out-of-range integers, runaway sizes, deep nesting, code, full disks.

Every case must end with a clear message and exit status (2 for bad input, 1 for the
environment), never a traceback, and must leave results already written untouched.
"""

from __future__ import annotations

import errno
import os
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from wospp_des.analysis import load_results
from wospp_des.cli.main import main
from wospp_des.errors import ConfigError
from wospp_des.experiment import parts
from wospp_des.experiment.validate import parse_config

BASE = """\
[experiment]
name = "hostile"
seeds = 2
horizon = 30

[primitive]
name = "synchronization"

[params]
t_ref = 2
tp_max = 10

[topology]
kind = "line"
n = 4
"""


def write(tmp_path: Path, text: str, name: str = "exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of ``wospp`` (stderr must hold no traceback)."""
    status = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return status, out, err


def dry(capsys, path: Path, *extra: str) -> tuple[int, str, str]:
    return run(capsys, "run", str(path), "--dry-run", *extra)


def part_files(out: Path) -> dict[str, bytes]:
    """Every stored part of a results folder, by path, with its bytes."""
    return {
        str(p.relative_to(out)): p.read_bytes()
        for p in sorted(out.rglob("*.parquet"))
        if p.is_file() and not p.name.startswith(".")
    }


# -- integers fit int64 ------------------------------------------------------------------
@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("horizon = 30", "horizon = 30\nseed = 1000000000000000000000", "experiment.seed"),
        ("seeds = 2", "seeds = [0, 100000000000000000000]", "experiment.seeds"),
        ("tp_max = 10", "tp_max = 100000000000000000000", "params.tp_max"),
        ("tp_max = 10", "tp_max = 1e20", "params.tp_max"),
        ("t_ref = 2", "t_ref = 1e300", "params.t_ref"),
        ("t_ref = 2", "t_ref = 2\nt_activate = 1e19", "params.t_activate"),
        ("n = 4", "n = 10000000000000000000", "topology.n"),
        ("n = 4", "n = 4\nmax_tries = 10000000000000000000", "topology.max_tries"),
    ],
)
def test_integers_beyond_int64_are_refused_naming_the_key(tmp_path, capsys, old, new, key):
    path = write(tmp_path, BASE.replace(old, new))
    status, _, err = dry(capsys, path)
    assert status == 2
    assert key in err and "64-bit" in err
    assert str(path) in err


def test_channel_sectors_beyond_int64_are_refused(tmp_path, capsys):
    path = write(tmp_path, BASE + "\n[channel]\nsectors = 9223372036854775808\n")
    status, _, err = dry(capsys, path)
    assert status == 2 and "channel.sectors" in err and "64-bit" in err


def test_largest_int64_seed_is_accepted(tmp_path, capsys):
    path = write(tmp_path, BASE.replace("horizon = 30", f"horizon = 30\nseed = {2**63 - 1}"))
    status, out, _ = dry(capsys, path)
    assert status == 0 and "2 run(s)" in out


# -- sizes bounded before anything is expanded --------------------------------------------
def test_a_sweep_of_a_billion_points_is_refused_before_expanding(tmp_path, capsys):
    values = ", ".join(str(i) for i in range(1000))
    sweep = (
        f'\n[sweep]\n"params.t_ref" = [{values}]\n"channel.p_loss" = [{values}]\n'
        f'"topology.n" = [{values}]\n'
    )
    path = write(tmp_path, BASE + sweep)
    start = time.perf_counter()
    status, _, err = dry(capsys, path)
    assert time.perf_counter() - start < 10
    assert status == 2
    assert f"{1000**3 * 2} runs" in err and "--max-runs" in err


def test_max_runs_flag_lowers_and_raises_the_cap(tmp_path, capsys):
    path = write(tmp_path, BASE + '\n[sweep]\n"params.t_ref" = [1, 2, 3]\n')
    status, _, err = dry(capsys, path, "--max-runs", "5")
    assert status == 2 and "3 point(s) x 2 seed(s) = 6 runs" in err
    status, out, _ = dry(capsys, path, "--max-runs", "6")
    assert status == 0 and "6 run(s)" in out
    status, _, err = dry(capsys, path, "--max-runs", "0")
    assert status == 2 and "--max-runs" in err


def test_ten_million_seeds_are_refused_without_listing_them(tmp_path, capsys):
    path = write(tmp_path, BASE.replace("seeds = 2", "seeds = 10000000"))
    start = time.perf_counter()
    status, _, err = dry(capsys, path)
    assert time.perf_counter() - start < 10
    assert status == 2 and "experiment.seeds" in err and "--max-runs" in err


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("horizon = 30", "horizon = 1e300", "experiment.horizon"),
        ("horizon = 30", 'horizon = "2000000 tp_max"', "experiment.horizon"),
        ("horizon = 30", "horizon = 30\nsample_every = 1e-9", "experiment.sample_every"),
        ("n = 4", "n = 4\nmax_tries = 1000000000", "topology.max_tries"),
    ],
)
def test_runaway_lengths_are_refused_naming_the_key(tmp_path, capsys, old, new, key):
    path = write(tmp_path, BASE.replace(old, new))
    status, _, err = dry(capsys, path)
    assert status == 2 and key in err


def test_limits_leave_long_but_finite_runs_alone(tmp_path):
    """10**6 timer periods and 10**7 samples are the limits themselves, so accepted."""
    text = BASE.replace("horizon = 30", 'horizon = "1000000 tp_max"\nsample_every = 0.99')
    with pytest.raises(ConfigError, match="sample_every"):
        parse_config(text)
    with pytest.raises(ConfigError, match="timer periods"):
        parse_config(BASE.replace("horizon = 30", 'horizon = "1000001 tp_max"'))
    ok = BASE.replace("horizon = 30", 'horizon = "1000000 tp_max"\nsample_every = 1')
    assert parse_config(ok).n_runs == 2


# -- self-defeating combinations ---------------------------------------------------------
def test_refractory_covering_the_timer_range_warns(tmp_path, capsys):
    path = write(tmp_path, BASE.replace("t_ref = 2", "t_ref = 10"))
    status, _, err = dry(capsys, path)
    assert status == 0
    assert "warning" in err and "params.t_ref >= params.tp_max" in err
    status, _, err = dry(capsys, write(tmp_path, BASE, "fine.toml"))
    assert status == 0 and "warning" not in err


@pytest.mark.parametrize("flag", [(), ("--allow-import",)])
def test_the_primitive_base_class_is_refused(tmp_path, capsys, flag):
    text = BASE.replace('"synchronization"', '"wospp_des.engine.primitive:Primitive"')
    path = write(tmp_path, text)
    status, _, err = dry(capsys, path, *flag)
    assert status == 2 and "base class" in err
    status, _, err = run(capsys, "run", str(path), "--out", str(tmp_path / "o"), *flag)
    assert status == 2 and "base class" in err


# -- nesting and huge lines --------------------------------------------------------------
@pytest.mark.parametrize(
    "deep",
    [
        "x = " + "[" * 100_000 + "]" * 100_000,
        "x = " + "{a = " * 100_000 + "1" + "}" * 100_000,
        "x = " + "[" * 40 + "]" * 40,
    ],
    ids=["lists-1e5", "tables-1e5", "lists-40"],
)
def test_deeply_nested_toml_is_a_config_error_naming_the_file(tmp_path, capsys, deep):
    path = write(tmp_path, BASE.replace("[params]", f"[params]\n{deep}"))
    status, _, err = dry(capsys, path)
    assert status == 2 and str(path) in err and "nested" in err


def test_a_megabyte_line_is_not_echoed_whole(tmp_path, capsys):
    path = write(tmp_path, BASE.replace('name = "hostile"', 'name = "a/' + "x" * 1_000_000 + '"'))
    status, _, err = dry(capsys, path)
    assert status == 2 and "experiment.name" in err
    assert len(err) < 1000 and "..." in err


# -- code from configs is opt-in ---------------------------------------------------------
MODULE = """\
from pathlib import Path

from wospp_des.primitives import Synchronization

Path({marker!r}).write_text("imported")


class Marked(Synchronization):
    pass
"""


@pytest.fixture
def code_config(tmp_path, monkeypatch):
    """A config naming a module that leaves a marker file when it is imported."""
    marker = tmp_path / "imported.txt"
    name = f"hostile_mod_{os.getpid()}_{tmp_path.name}".replace("-", "_")
    (tmp_path / f"{name}.py").write_text(MODULE.format(marker=str(marker)), encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield write(tmp_path, BASE.replace('"synchronization"', f'"{name}:Marked"')), marker
    sys.modules.pop(name, None)


def test_a_config_naming_code_is_refused_without_permission(tmp_path, capsys, code_config):
    path, marker = code_config
    status, _, err = run(capsys, "run", str(path), "--out", str(tmp_path / "o"), "--no-progress")
    assert status == 2
    assert "names code" in err and "--allow-import" in err and "allow_import" in err
    assert not marker.exists() and not (tmp_path / "o").exists()


def test_dry_run_of_a_config_naming_code_imports_nothing(capsys, code_config):
    path, marker = code_config
    for extra in ((), ("--allow-import",)):
        status, out, _ = dry(capsys, path, *extra)
        assert status == 0 and "names code" in out and "imported when the runs run" in out
        assert not marker.exists()


def test_allow_import_flag_or_key_loads_the_code(tmp_path, capsys, code_config):
    path, marker = code_config
    out = tmp_path / "o"
    status, _, _ = run(
        capsys,
        "run",
        str(path),
        "--out",
        str(out),
        "--no-progress",
        "--workers",
        "1",
        "--allow-import",
    )
    assert status == 0 and marker.exists()
    marker.unlink()
    keyed = write(
        tmp_path,
        path.read_text().replace("horizon = 30", "horizon = 30\nallow_import = true"),
        "keyed.toml",
    )
    status, _, _ = run(
        capsys, "run", str(keyed), "--out", str(tmp_path / "k"), "--no-progress", "--workers", "1"
    )
    assert status == 0


def test_an_import_path_with_bad_syntax_is_refused_in_a_dry_run(tmp_path, capsys):
    path = write(tmp_path, BASE.replace('"synchronization"', '"os; rm:X"'))
    status, _, err = dry(capsys, path)
    assert status == 2 and "import path" in err


# -- writing results ---------------------------------------------------------------------
SWEEP = BASE + '\n[sweep]\n"params.t_ref" = [1, 2]\n'


def _failing_writes(monkeypatch, code: int, after: int, times: int | None = None):
    """Make parquet writes raise OSError(code) after the first ``after`` of them.

    Opening a results folder writes the schema parts of ``runs`` and ``metrics`` (two
    writes); each run then writes its metrics part and its runs part. ``times`` limits
    how many writes fail (default: every later one).
    """
    real = pq.write_table
    calls = {"n": 0, "failed": 0}

    def write_table(table, where, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > after and (times is None or calls["failed"] < times):
            calls["failed"] += 1
            raise OSError(code, os.strerror(code))
        return real(table, where, *args, **kwargs)

    monkeypatch.setattr(parts.pq, "write_table", write_table)
    return calls


def test_disk_full_stops_cleanly_and_keeps_finished_runs(tmp_path, capsys, monkeypatch):
    path = write(tmp_path, SWEEP)
    out = tmp_path / "o"
    argv = ["run", str(path), "--out", str(out), "--no-progress", "--workers", "1"]
    _failing_writes(monkeypatch, errno.ENOSPC, after=2 + 4)  # schemas, then two runs
    status, _, err = run(capsys, *argv)
    assert status == 1
    assert "disk full" in err and str(out) in err
    before = part_files(out)
    stored = load_results(out).runs
    assert 1 <= len(stored) < 4 and set(stored["status"]) == {"ok"}
    monkeypatch.undo()
    status, _, _ = run(capsys, *argv)
    assert status == 0
    assert len(load_results(out).runs) == 4
    after = part_files(out)
    assert all(after[name] == data for name, data in before.items())


def test_a_per_run_write_failure_fails_that_run_only(tmp_path, capsys, monkeypatch):
    path = write(tmp_path, SWEEP)
    out = tmp_path / "o"
    argv = ["run", str(path), "--out", str(out), "--no-progress", "--workers", "1"]
    _failing_writes(monkeypatch, errno.EFBIG, after=2, times=1)  # first run's metrics part
    status, _, err = run(capsys, *argv)
    assert status == 1 and "1 of 4 run(s) failed" in err
    runs = load_results(out).runs
    assert len(runs) == 4
    failed = runs[runs["status"] == "failed"]
    assert len(failed) == 1 and "cannot store" in failed["error"].iloc[0]


@pytest.mark.parametrize(
    "name", ["bad\0name", "x" * 300, "/".join(["y" * 200] * 30)], ids=["nul", "long", "deep"]
)
def test_bad_out_paths_exit_2_naming_the_path(tmp_path, capsys, name):
    path = write(tmp_path, BASE)
    status, _, err = run(capsys, "run", str(path), "--out", str(tmp_path / name), "--no-progress")
    assert status == 2 and "--out" in err
    assert len(err) < 1000


@pytest.mark.parametrize("name", ["net\0.gml", "n" * 300 + ".gml"], ids=["nul", "long"])
def test_bad_topology_paths_exit_2(tmp_path, capsys, name):
    text = BASE.replace('kind = "line"\nn = 4', f'kind = "gml"\npath = "{name}"').replace(
        "\0", "\\u0000"
    )
    path = write(tmp_path, text)
    status, _, err = dry(capsys, path)
    assert status == 2 and "topology" in err


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("horizon = 30", "horizon = 30\nseed = 100000000000000000000"),
        ("horizon = 30", "horizon = 1e300"),
        ('"synchronization"', '"os:Nope"'),
        ("[params]", "[params]\nx = " + "[" * 10_000 + "]" * 10_000),
    ],
    ids=["seed", "horizon", "code", "nesting"],
)
def test_a_hostile_config_leaves_stored_results_untouched(tmp_path, capsys, old, new):
    out = tmp_path / "o"
    good = write(tmp_path, BASE, "good.toml")
    argv = ["--out", str(out), "--no-progress", "--workers", "1"]
    assert run(capsys, "run", str(good), *argv)[0] == 0
    before = part_files(out)
    bad = write(tmp_path, BASE.replace(old, new), "bad.toml")
    status, _, _ = run(capsys, "run", str(bad), *argv, "--force")
    assert status == 2
    assert part_files(out) == before
