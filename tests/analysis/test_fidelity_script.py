"""The fidelity table's script (``analysis/fidelity.py``): config overrides and MCC.

The script's table is read from real results folders; here its two pieces of logic
that could silently go wrong are checked on hand-made inputs: the seeds override keeps
everything else of a config, and the Matthews correlation it rebuilds from the
periphery summary (precision, recall, predicted share, true count) matches the one
computed from the confusion matrix directly.
"""

from __future__ import annotations

import math
import runpy
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

REPO_ROOT = Path(__file__).resolve().parents[2]
FID = runpy.run_path(str(REPO_ROOT / "analysis" / "fidelity.py"), run_name="fidelity")


def test_override_raises_the_seeds_and_replaces_only_the_sweep():
    text = (REPO_ROOT / "experiments" / "fig09_size_estimation.toml").read_text()
    new = tomllib.loads(FID["override"](text, FID["CONFIGS"]["fig09_size_estimation"]))
    old = tomllib.loads(text)
    assert new["experiment"]["seeds"] == 20
    assert new["sweep"] == {"topology.n": [10, 30, 100], "params.tp_max": [100, 500, 1500]}
    for section in ("primitive", "params", "topology", "output"):
        assert new[section] == old[section]
    many = tomllib.loads(FID["override"](text.replace("seeds = 10", "seeds = 30"), None))
    assert many["experiment"]["seeds"] == 30 and many["sweep"] == old["sweep"]


def test_mcc_from_the_periphery_summary_matches_the_confusion_matrix():
    rng = np.random.default_rng(5)
    rows, direct = [], []
    for _ in range(20):
        truth = rng.random(100) < 0.6
        pred = np.where(rng.random(100) < 0.7, truth, rng.random(100) < 0.5)
        tp, fp = float((pred & truth).sum()), float((pred & ~truth).sum())
        fn, tn = float((~pred & truth).sum()), float((~pred & ~truth).sum())
        den = math.sqrt((tp + fp) * (tp + fn) * (tn + fp) * (tn + fn))
        direct.append((tp * tn - fp * fn) / den)
        rows.append(
            {
                "n_agents": 100,
                "n_periphery_true": int(truth.sum()),
                "periphery_recall": tp / truth.sum(),
                "periphery_frac": pred.mean(),
            }
        )
    got = FID["mcc_from_summary"](pd.DataFrame(rows), "n_agents")
    np.testing.assert_allclose(got, direct, atol=1e-12)
    every = pd.DataFrame([{**rows[0], "periphery_recall": 1.0, "periphery_frac": 1.0}])
    assert np.isnan(FID["mcc_from_summary"](every, "n_agents")[0])
