"""``wospp primitives``: the catalogue, one primitive's reference, unknown names."""

from __future__ import annotations

from wospp_des.cli.main import main
from wospp_des.primitives.reference import catalogue, reference_markdown


def test_lists_every_primitive_with_one_line(capsys):
    assert main(["primitives"]) == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line for line in out.splitlines() if line.strip()}
    for name, cls in catalogue().items():
        assert name in lines and cls.about in lines[name]


def test_prints_options_and_metrics_of_one(capsys):
    assert main(["primitives", "size_estimation"]) == 0
    out = capsys.readouterr().out
    assert "quiet_margin: number >= 0; default 4.0, steps" in out
    assert "min_quiet" in out and "n_est_corr_mean" in out
    assert "NaN: no agent has min_quiet quiet gaps yet" in out


def test_unknown_name_is_invalid_input_with_a_hint(capsys):
    assert main(["primitives", "synchronisation"]) == 2
    err = capsys.readouterr().err
    assert "unknown primitive 'synchronisation'" in err
    assert "did you mean 'synchronization'?" in err


def test_markdown_is_the_reference_page(capsys):
    assert main(["primitives", "--markdown"]) == 0
    assert capsys.readouterr().out == reference_markdown()
