"""Property-based fuzzing of configs: any document gives a valid config or exit 2.

Random values for the known keys of every section (and unknown keys beside them) are
written into an otherwise valid config; random text replaces whole documents. Each is
given to ``wospp run --dry-run``: the exit status is 0 (a valid config) or 2 (a
``ConfigError``), never 1, and the message names the file and never shows a traceback.
A rejected structured document is also loaded directly: the ``ConfigError`` names the
key that was set (its ``key`` or its text). A config that validates and is small enough
is run once: validation accepted it, so the run must finish ``ok``.

Example counts are small (the whole module takes some seconds); hypothesis keeps the
failing examples it finds in its database for the next run.
"""

from __future__ import annotations

import os
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wospp_des.cli.main import main
from wospp_des.errors import ConfigError
from wospp_des.experiment.config_dict import toml_text
from wospp_des.experiment.one_run import run_one
from wospp_des.experiment.validate import load_config

BASE = {
    "experiment": {"name": "fuzz", "seeds": 1, "horizon": 60},
    "primitive": {"name": "synchronization"},
    "params": {"t_ref": 4, "tp_max": 20},
    "topology": {"kind": "random_disc", "n": 6, "radius": 1.2},
    "channel": {"p_loss": 0.1},
    "output": {"traces": False},
}

KEYS = {
    "experiment": ["name", "seeds", "seed", "horizon", "sample_every", "engine", "allow_import"],
    "primitive": ["name"],
    "params": ["t_ref", "tp_max", "t_activate", "expiry"],
    "topology": ["kind", "n", "radius", "r", "max_tries", "path", "on_disconnected", "seed"],
    "channel": ["p_loss", "delay", "noise", "sectors", "loss_model", "gilbert_elliott"],
    "faults": ["fail_at", "join_at", "fail_rate"],
    "sweep": ["channel.p_loss", "params.t_ref", "topology", "points", "experiment.horizon"],
    "output": ["traces"],
}

WORDS = st.sampled_from(
    [
        "synchronization",
        "leader_election",
        "random_disc",
        "line",
        "grid",
        "10 tp_max",
        "1e300 tp_max",
        "literal",
        "vector",
        "os:system",
        "",
        "uniform_int",
        "gilbert_elliott",
    ]
)
TEXT = st.text(
    st.characters(
        min_codepoint=32,
        max_codepoint=0x2FFF,
        exclude_categories=("Cs",),
        exclude_characters="\x7f",
    ),
    max_size=12,
)
SCALARS = st.one_of(
    st.integers(-3, 30),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=0, max_value=2),
    st.booleans(),
    WORDS,
    TEXT,
)
KEY_NAMES = st.one_of(st.sampled_from([k for ks in KEYS.values() for k in ks]), TEXT)
VALUES = st.recursive(
    SCALARS,
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(st.one_of(WORDS, KEY_NAMES), inner, max_size=3)
    ),
    max_leaves=6,
)


@st.composite
def documents(draw) -> tuple[dict[str, dict[str, object]], list[tuple[str, str]]]:
    """The base config with 1-3 keys set to random values; (document, keys set)."""
    doc = {s: dict(t) for s, t in BASE.items()}
    changed = []
    for _ in range(draw(st.integers(1, 3))):
        section = draw(st.sampled_from(list(KEYS)))
        key = draw(st.one_of(st.sampled_from(KEYS[section]), KEY_NAMES))
        doc.setdefault(section, {})[key] = draw(VALUES)
        changed.append((section, key))
    return doc, changed


def _dry_run(path: Path, capsys) -> tuple[int, str]:
    status = main(["run", str(path), "--dry-run"])
    return status, capsys.readouterr().err


def _small(exp) -> bool:
    config = exp.points[0].config
    topology = config["topology"]
    n = topology.get("n", 0)
    return (
        exp.n_runs <= 4
        and topology.get("kind") in ("random_disc", "line", "grid", "ring")
        and isinstance(n, int)
        and n <= 30
    )


FUZZ = settings(
    max_examples=int(os.environ.get("WOSPP_FUZZ_N", "60")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@FUZZ
@given(documents())
def test_random_values_for_known_keys_give_a_config_or_exit_2(tmp_path, capsys, case):
    doc, changed = case
    path = tmp_path / "fuzz.toml"
    path.write_text(toml_text(doc), encoding="utf-8")
    status, err = _dry_run(path, capsys)
    assert status in (0, 2), err
    assert "Traceback" not in err and "internal error" not in err, err
    if status == 2:
        assert "fuzz.toml" in err, err
        try:
            load_config(path)
        except ConfigError as exc:
            text = str(exc)
            named = exc.key is not None or any(k in text or s in text for s, k in changed)
            assert named, f"{text!r} names none of {changed}"
        else:
            raise AssertionError(f"--dry-run refused what load_config accepts: {err}")
        return
    exp = load_config(path)
    if _small(exp):
        out = run_one(next(exp.runs()))
        assert out.ok, out.row["error"]


@FUZZ
@given(st.text(max_size=200))
def test_random_text_gives_a_config_or_exit_2(tmp_path, capsys, text):
    path = tmp_path / "fuzz.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    status, err = _dry_run(path, capsys)
    assert status in (0, 2), err
    assert "Traceback" not in err and "internal error" not in err, err
    assert status == 0 or "fuzz.toml" in err, err


@FUZZ
@given(st.binary(max_size=200))
def test_random_bytes_give_exit_2(tmp_path, capsys, data):
    path = tmp_path / "fuzz.toml"
    path.write_bytes(data)
    status, err = _dry_run(path, capsys)
    assert status in (0, 2), err
    assert "Traceback" not in err and "internal error" not in err, err
