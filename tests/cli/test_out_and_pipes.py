"""Output the command cannot write, and output nobody reads.

An ``--out`` folder that is a file or lies under one exits with status 2 and a message
naming the path; a reader that closes the pipe early (``wospp ... | head``) ends the
command quietly with status 141, without a traceback or an "internal error".
"""

from __future__ import annotations

import errno
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wospp_des.cli.main import STDOUT_CLOSED, main
from wospp_des.cli.out_paths import check_writable_folder, out_error
from wospp_des.errors import ConfigError

from helpers.results import ROOT, subprocess_env, write_small


@pytest.fixture
def blocker(tmp_path) -> Path:
    """A regular file where a folder is wanted."""
    path = tmp_path / "somefile"
    path.write_text("not a folder\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("under", [False, True], ids=["a-file", "under-a-file"])
def test_run_out_on_a_file_exits_2_naming_it(tmp_path, capsys, blocker, under):
    out = blocker / "sub" if under else blocker
    config = write_small(tmp_path)
    status = main(["run", str(config), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2
    assert "internal error" not in err and "Traceback" not in err
    assert "--out" in err and str(blocker) in err and "is a file" in err
    assert blocker.read_text(encoding="utf-8") == "not a folder\n"


@pytest.mark.parametrize("under", [False, True], ids=["a-file", "under-a-file"])
def test_report_out_on_a_file_exits_2_naming_it(tmp_path, capsys, blocker, under):
    out = blocker / "sub" / "deeper" if under else blocker
    status = main(["report", str(tmp_path), "-o", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert "internal error" not in err and str(blocker) in err and "is a file" in err


@pytest.mark.parametrize("verb", ["plot", "export"])
def test_a_file_written_under_a_file_exits_2_naming_it(capsys, blocker, verb):
    target = blocker / ("x.png" if verb == "plot" else "x.graphml")
    status = main(["topology", verb, "line:n=5", "-o", str(target)])
    err = capsys.readouterr().err
    assert status == 2
    assert "internal error" not in err and str(target) in err and "is a file" in err


def test_a_writable_folder_passes(tmp_path):
    check_writable_folder(tmp_path / "new" / "deeper")
    check_writable_folder(tmp_path)


@pytest.mark.parametrize("code", [errno.EROFS, errno.EACCES, errno.ENOTDIR, errno.ENOENT])
def test_write_errors_of_the_out_path_become_config_errors(tmp_path, code):
    exc = OSError(code, "refused", str(tmp_path / "out" / "runs.parquet"))
    error = out_error(exc, tmp_path / "out")
    assert isinstance(error, ConfigError)
    assert str(tmp_path / "out") in str(error) and "runs.parquet" in str(error)
    assert out_error(OSError(errno.EIO, "io"), tmp_path) is None  # not about the path


def _closed_early(*args: str) -> subprocess.CompletedProcess:
    """Run ``wospp ARGS`` with standard output a pipe whose reader closed at once."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "wospp_des", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=subprocess_env(),
        cwd=ROOT,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader leaves before the first line is written
    try:
        err = proc.stderr.read().decode("utf-8", "replace")
        proc.wait(timeout=120)
    finally:
        proc.kill()
    return subprocess.CompletedProcess(proc.args, proc.returncode, "", err)


@pytest.mark.parametrize(
    "args",
    [
        ("primitives",),
        ("run", "experiments/fig09_size_estimation.toml", "--dry-run"),
    ],
    ids=["primitives", "dry-run-of-a-sweep"],
)
def test_output_into_a_closed_pipe_ends_quietly(args):
    start = time.perf_counter()
    proc = _closed_early(*args)
    assert time.perf_counter() - start < 120
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr, proc.stderr
    assert "BrokenPipeError" not in proc.stderr and "Exception ignored" not in proc.stderr
    assert proc.stderr == ""
    assert proc.returncode == STDOUT_CLOSED == 141


def test_a_reader_that_reads_a_little_then_leaves(tmp_path):
    """``wospp run --dry-run SWEEP | head -1``: the first line arrives, then quiet."""
    head = subprocess.run(
        f"{sys.executable} -m wospp_des run experiments/fig09_size_estimation.toml "
        "--dry-run | head -n 1; exit ${PIPESTATUS[0]}",
        shell=True,
        executable="/bin/bash",
        capture_output=True,
        text=True,
        env=subprocess_env(),
        cwd=ROOT,
        timeout=120,
    )
    assert head.stdout.startswith("experiment 'fig09_size_estimation'")
    assert head.stdout.count("\n") == 1
    assert head.stderr == "" and head.returncode == 141
