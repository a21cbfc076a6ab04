"""``wospp_des.run_config``: configs as files or dicts, with overrides, into loaded results."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

import wospp_des as w
from wospp_des.experiment.config_dict import apply_overrides, toml_text

FILE = """\
[experiment]
name = "tiny"
seeds = 2
horizon = 150
sample_every = 10

[primitive]
name = "synchronization"

[params]
t_ref = 3
tp_max = 30

[topology]
kind = "random_disc"
n = 8
radius = 1.2

[channel]
p_loss = 0.1

[sweep]
"channel.delay" = [0, 1]
"""

DICT = {
    "experiment": {"name": "tiny", "seeds": 2, "horizon": 150, "sample_every": 10},
    "primitive": {"name": "synchronization"},
    "params": {"t_ref": 3, "tp_max": 30},
    "topology": {"kind": "random_disc", "n": 8, "radius": 1.2},
    "channel": {"p_loss": 0.1},
    "sweep": {"channel.delay": [0, 1]},
}


def _values(runs: pd.DataFrame) -> pd.DataFrame:
    return runs.drop(columns=["wall_s"]).sort_values("run_id").reset_index(drop=True)


def test_a_dict_gives_the_same_runs_as_the_file(tmp_path: Path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(FILE)
    from_file = w.run_config(path, tmp_path / "a")
    from_dict = w.run_config(DICT, tmp_path / "b")
    assert len(from_file.runs) == 4 and (from_file.runs["status"] == "ok").all()
    pd.testing.assert_frame_equal(_values(from_file.runs), _values(from_dict.runs))
    pd.testing.assert_frame_equal(
        from_file.metrics.sort_values(["run_id", "time"]).reset_index(drop=True),
        from_dict.metrics.sort_values(["run_id", "time"]).reset_index(drop=True),
    )


def test_a_dict_is_refused_as_the_file_is_naming_the_key(tmp_path: Path) -> None:
    bad_file = tmp_path / "bad.toml"
    bad_file.write_text(FILE.replace("p_loss = 0.1", "p_loss = 2.0"))
    with pytest.raises(w.ConfigError) as from_file:
        w.run_config(bad_file, tmp_path / "a")
    bad = {**DICT, "channel": {"p_loss": 2.0}}
    with pytest.raises(w.ConfigError) as from_dict:
        w.run_config(bad, tmp_path / "b")
    assert from_dict.value.key == from_file.value.key == "channel.p_loss"
    file_text = str(from_file.value).split(": ", 1)[1]  # after "<file>:<line>"
    assert str(from_dict.value) == f"config: {file_text}"
    assert not (tmp_path / "b").exists()


def test_unknown_keys_and_values_without_toml_form_name_the_key(tmp_path: Path) -> None:
    with pytest.raises(w.ConfigError, match=r"channel\.ploss: unknown key.*did you mean"):
        w.run_config({**DICT, "channel": {"ploss": 0.1}}, tmp_path / "a")
    with pytest.raises(w.ConfigError, match=r"params\.threshold: None") as err:
        w.run_config({**DICT, "params": {**DICT["params"], "threshold": None}}, tmp_path / "b")
    assert err.value.key == "params.threshold"


def test_overrides_set_and_remove_dotted_keys(tmp_path: Path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(FILE)
    res = w.run_config(
        path,
        tmp_path / "out",
        overrides={"experiment.seeds": 1, "sweep.channel.delay": None, "channel.p_loss": 0.0},
    )
    assert len(res.runs) == 1
    assert res.runs["channel.p_loss"].tolist() == [0.0]
    assert res.runs["channel.delay"].tolist() == [0]  # the default, no longer swept
    assert (tmp_path / "out" / "experiment.toml").read_text().count("p_loss = 0.0") == 1
    with pytest.raises(w.ConfigError, match=r"\(with overrides\): params\.tp_max") as err:
        w.run_config(path, tmp_path / "bad", overrides={"params.tp_max": 0})
    assert err.value.key == "params.tp_max"


def test_a_rerun_resumes_into_the_same_directory(tmp_path: Path) -> None:
    first = w.run_config(DICT, tmp_path / "out")
    grown = w.run_config(DICT, tmp_path / "out", overrides={"experiment.seeds": 3})
    assert len(grown.runs) == 6
    kept = grown.runs.set_index("run_id").loc[first.runs["run_id"], "wall_s"]
    assert kept.tolist() == first.runs["wall_s"].tolist()  # not redone


def test_toml_text_round_trips_nested_values() -> None:
    import tomllib

    config = {
        "primitive": {"name": "sequential"},
        "params": {"phases": [{"primitive": "aggregation", "duration": 5.5}], "loop": False},
        "sweep": {"channel.p_loss": [0.0, 0.5], "points": [{"params.tp_max": 10}]},
        "topology": {"kind": "graphml", "path": "a b/c.graphml"},
    }
    assert tomllib.loads(toml_text(config)) == config
    assert apply_overrides(config, {"params.loop": True})["params"]["loop"] is True
    assert config["params"]["loop"] is False  # a copy
