"""The ``wospp`` command line: run, dry run, exit statuses, kill and resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from wospp_des.cli.main import main
from wospp_des.experiment.runner import run_experiment
from wospp_des.experiment.validate import load_config

ROOT = Path(__file__).resolve().parents[2]
TESTS = Path(__file__).resolve().parents[1]
QUICKSTART = ROOT / "experiments" / "quickstart.toml"

SWEEP = """\
[experiment]
name = "resume"
seeds = 6
horizon = "10 tp_max"

[primitive]
name = "size_estimation"

[params]
t_ref = 3
tp_max = 50

[topology]
kind = "random_disc"
n = 12
radius = 1.5

[sweep]
"channel.p_loss" = [0.0, 0.1, 0.2, 0.3, 0.4]
"""

SINGLE = """\
[experiment]
name = "single"
horizon = 100

[primitive]
name = "leader_election"

[params]
t_ref = 4
tp_max = 20

[topology]
kind = "random_disc"
n = 10
radius = 1.5
"""


def write(tmp_path: Path, text: str, name: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def subprocess_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT), str(TESTS), *filter(None, [env.get("PYTHONPATH")])]
    )
    return env


def children_of(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (Linux /proc; empty elsewhere)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def alive(pid: int) -> bool:
    """True if ``pid`` runs and is not a zombie."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def read(out: Path, table: str) -> pd.DataFrame:
    df = pd.read_parquet(out / f"{table}.parquet")
    df = df.drop(columns=[c for c in ("wall_s", "sim_wall_s") if c in df.columns])
    keys = [c for c in ("run_id", "time", "metric") if c in df.columns]
    return df.sort_values(keys, kind="stable").reset_index(drop=True)


def test_dry_run_lists_runs_and_count(capsys):
    assert main(["run", str(QUICKSTART), "--dry-run"]) == 0
    out = capsys.readouterr().out
    exp = load_config(QUICKSTART)
    assert f"{exp.n_runs} run(s)" in out
    assert "channel.p_loss" in out
    for spec in exp.runs():
        assert spec.run_id in out


def test_quickstart_runs(tmp_path, capsys):
    out = tmp_path / "qs"
    assert main(["run", str(QUICKSTART), "--out", str(out), "--workers", "1"]) == 0
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == load_config(QUICKSTART).n_runs
    assert set(runs["status"]) == {"ok"}
    printed = capsys.readouterr().out
    assert "12 done now" in printed
    # one overview line per swept loss value, with the primitive's own metrics
    assert "mean ± sd over seeds" in printed
    assert printed.count("(n=4)") == 3 and "dphi_max_final" in printed


@pytest.mark.slow
def test_quickstart_results_feed_the_report_verb(tmp_path, capsys):
    pytest.importorskip("wospp_des.cli.report", reason="the analysis package is not there")
    pytest.importorskip("matplotlib")
    out = tmp_path / "qs"
    assert main(["run", str(QUICKSTART), "--out", str(out), "--workers", "1"]) == 0
    assert main(["report", str(out), "--out", str(tmp_path / "report")]) == 0
    assert (tmp_path / "report" / "report.md").is_file()


def test_default_out_is_results_slash_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = write(tmp_path, SINGLE, "single.toml")
    assert main(["run", str(config), "--workers", "1", "--no-progress"]) == 0
    assert (tmp_path / "results" / "single" / "runs.parquet").is_dir()


def test_single_run_prints_its_summary(tmp_path, capsys):
    config = write(tmp_path, SINGLE, "single.toml")
    code = main(["run", str(config), "--out", str(tmp_path / "o"), "--no-progress"])
    assert code == 0
    out = capsys.readouterr().out
    assert "candidates_final" in out and "time_to_one_leader" in out and "status" in out


def test_invalid_config_exits_2_without_traceback(tmp_path):
    config = write(tmp_path, SINGLE.replace("tp_max = 20", "tp_max = -3"), "bad.toml")
    proc = subprocess.run(
        [sys.executable, "-m", "wospp_des.cli.main", "run", str(config), "--dry-run"],
        capture_output=True,
        text=True,
        env=subprocess_env(),
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert f"bad.toml:{10}: params.tp_max" in proc.stderr


def test_missing_config_file_exits_2(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml" in capsys.readouterr().err


def test_usage_errors_exit_2(capsys):
    assert main(["run"]) == 2
    assert main([]) == 2
    assert main(["--help"]) == 0


def test_failed_runs_exit_1_with_a_count(tmp_path, capsys):
    text = SINGLE.replace('"leader_election"', '"helpers.primitives:Exploding"').replace(
        "t_ref = 4", "t_ref = 4\nexplode = true"
    )
    config = write(tmp_path, text, "fail.toml")
    out = str(tmp_path / "o")
    assert main(["run", str(config), "--out", out, "--no-progress", "--allow-import"]) == 1
    err = capsys.readouterr().err
    assert "1 of 1 run(s) failed" in err and "runs.parquet" in err


def test_other_config_into_same_out_exits_2_unless_forced(tmp_path, capsys):
    out = tmp_path / "o"
    first = write(tmp_path, SINGLE, "a.toml")
    second = write(tmp_path, SINGLE.replace("n = 10", "n = 11"), "b.toml")
    assert main(["run", str(first), "--out", str(out), "--no-progress"]) == 0
    assert main(["run", str(second), "--out", str(out), "--no-progress"]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["run", str(second), "--out", str(out), "--no-progress", "--force"]) == 0


def test_internal_errors_exit_1_without_traceback(tmp_path, monkeypatch, capsys):
    import wospp_des.experiment.runner

    def broken(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(wospp_des.experiment.runner, "run_experiment", broken)
    config = write(tmp_path, SINGLE, "a.toml")
    assert main(["run", str(config), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "internal error: RuntimeError: disk on fire" in err and "Traceback" not in err
    assert main(["--debug", "run", str(config), "--out", str(tmp_path / "o")]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_internal_type_error_exits_1_not_2(tmp_path, monkeypatch, capsys):
    from wospp_des.primitives.leader_election import LeaderElection

    def broken(self):
        raise TypeError("a bug, not the user's input")

    monkeypatch.setattr(LeaderElection, "validate", broken)
    config = write(tmp_path, SINGLE, "a.toml")
    assert main(["run", str(config), "--dry-run"]) == 1
    assert "internal error: TypeError: a bug" in capsys.readouterr().err


def test_missing_topology_file_fails_the_dry_run(tmp_path, capsys):
    text = SINGLE.replace(
        'kind = "random_disc"\nn = 10\nradius = 1.5', 'kind = "graphml"\npath = "gone.graphml"'
    )
    config = write(tmp_path, text, "a.toml")
    assert main(["run", str(config), "--dry-run"]) == 2
    err = capsys.readouterr().err
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "gone.graphml" in s)
    assert f"a.toml:{line}: topology.path: file not found" in err and "gone.graphml" in err


def test_extension_verbs_are_wired_in(capsys):
    assert main(["run", "--help"]) == 0
    for module, verb in (
        ("wospp_des.cli.topology", "topology"),
        ("wospp_des.cli.report", "report"),
    ):
        try:
            __import__(module)
        except ModuleNotFoundError:
            continue  # that subsystem is not there: its verb is skipped
        assert main([verb, "--help"]) == 0, verb
    capsys.readouterr()


@pytest.mark.slow  # 26-28 s: three sweeps, two of them in subprocesses
def test_kill_and_resume_equals_an_uninterrupted_run(tmp_path):
    config = write(tmp_path, SWEEP, "resume.toml")
    exp = load_config(config)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "wospp_des.cli.main", "run", str(config), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--workers", "2", "--no-progress"],
        env=subprocess_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    parts = out / "runs.parquet"
    workers: list[int] = []
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            if parts.is_dir() and len(list(parts.glob("part-*.parquet"))) >= 4:
                workers = children_of(proc.pid)
                break
            if proc.poll() is not None:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "the sweep finished before it could be killed"
    # the killed driver's pool workers notice and exit (they are not left running)
    while workers and time.monotonic() < deadline:
        workers = [pid for pid in workers if alive(pid)]
        time.sleep(0.1)
    assert not workers, f"orphaned workers {workers}"
    finished = len(list(parts.glob("part-*.parquet"))) - 1
    assert 0 < finished < exp.n_runs
    # the interrupted tables are readable: only complete parts are visible
    assert len(pd.read_parquet(parts)) == finished
    resumed = subprocess.run(
        [*cmd, "--workers", "1", "--no-progress"],
        env=subprocess_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"{finished} already there" in resumed.stdout
    run_experiment(exp, tmp_path / "whole", workers=1, progress=False)
    for table in ("runs", "metrics"):
        pd.testing.assert_frame_equal(read(out, table), read(tmp_path / "whole", table))
    assert read(out, "runs")["run_id"].is_unique


@pytest.mark.parametrize("verb", ["run"])
def test_help_of_verbs(verb, capsys):
    assert main([verb, "--help"]) == 0
    assert "--executor" in capsys.readouterr().out
