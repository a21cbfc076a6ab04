"""Link models: Gilbert-Elliott bursty loss on the channel.

Statistical checks run a hub that broadcasts every 2 steps to many leaves over
one-way links; each link's chain is independent, so the links are the independent
samples. Tolerances are 4 standard errors, stated per test.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pandas as pd
import pytest

from wospp_des.engine import ChannelSpec, Params, Primitive, Simulation
from wospp_des.engine.channel import GilbertElliott
from wospp_des.errors import ConfigError
from wospp_des.primitives import SizeEstimation
from wospp_des.topology.generators import random_disc

PERIOD = 2  # the hub's broadcast period with t_ref = 1, t_activate = 1


class Beacon(Primitive):
    """Agent 0 initiates every 2 steps; the others never initiate (they only relay)."""

    name = "beacon"

    def setup(self, agent):
        if agent.index == 0:
            agent.set_timer(1)
        else:
            agent.deactivate_timer()

    def initiate(self, agent):
        agent.set_timer(PERIOD)

    def relay(self, agent, pings):
        agent.deactivate_timer()


def star(leaves: int) -> nx.DiGraph:
    g = nx.DiGraph()
    g.add_nodes_from(range(leaves + 1))
    g.add_edges_from((0, i) for i in range(1, leaves + 1))
    return g


def outcomes(channel: ChannelSpec, leaves: int, horizon: int, seed: int = 1) -> np.ndarray:
    """Lost (True) / delivered of every hub ping on every link: (leaves, pings)."""
    sim = Simulation(
        star(leaves),
        Beacon,
        params=Params(t_ref=1, tp_max=10),
        channel=channel,
        seed=seed,
        trace=True,
        sample_every=horizon,
    )
    tr = sim.run(horizon).trace
    sends = np.sort(tr.loc[(tr.event == "broadcast") & (tr.agent == 0), "time"].to_numpy())
    assert np.all(np.diff(sends) == PERIOD)
    lost = tr[tr.event == "lost"]
    col = {t: j for j, t in enumerate(sends)}
    out = np.zeros((leaves, len(sends)), dtype=bool)
    out[lost.agent.to_numpy() - 1, [col[t] for t in lost.time]] = True
    return out


def ge(**kw) -> ChannelSpec:
    return ChannelSpec(loss_model="gilbert_elliott", gilbert_elliott=kw)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("kw", "p_loss"),
    [
        ({"p_good_bad": 0.05, "p_bad_good": 0.2}, 0.0),
        ({"p_good_bad": 0.02, "p_bad_good": 0.1, "loss_good": 0.1, "loss_bad": 0.8}, 0.0),
        ({"p_good_bad": 0.05, "p_bad_good": 0.2}, 0.3),
    ],
)
def test_long_run_loss_is_the_stationary_mix(kw, p_loss):
    """Loss share -> 1 - (1 - p_loss)(1 - pi_bad loss_bad - pi_good loss_good).

    Losses on one link are correlated in time, links are independent: the standard
    error is the standard deviation of the 300 per-link loss shares over sqrt(300).
    """
    spec = ChannelSpec(p_loss=p_loss, loss_model="gilbert_elliott", gilbert_elliott=kw)
    want = 1.0 - (1.0 - p_loss) * (1.0 - GilbertElliott(**kw).mean_loss)
    per_link = outcomes(spec, 300, 1000).mean(axis=1)
    se = per_link.std(ddof=1) / math.sqrt(len(per_link))
    assert abs(per_link.mean() - want) < 4 * se, (per_link.mean(), want, se)


def test_loss_after_a_loss_and_after_a_delivery():
    """Loss of the next ping (2 steps later) given the last one was lost or delivered.

    With loss_good = 0 and loss_bad = 1 the outcomes are the chain's states, so
    P(lost | lost) = pi_b + (1 - pi_b) lam^2 and P(lost | delivered) = pi_b (1 - lam^2),
    lam = 1 - p_gb - p_bg (0.65 and 0.0875 here; a Bernoulli channel gives 0.2 for
    both). The counts of transitions of a Markov chain estimate these with binomial
    standard errors sqrt(p (1 - p) / n_condition); tolerance 4 standard errors.
    """
    g = GilbertElliott(p_good_bad=0.05, p_bad_good=0.2)
    out = outcomes(ge(p_good_bad=0.05, p_bad_good=0.2), 200, 1000)
    prev, nxt = out[:, :-1].ravel(), out[:, 1:].ravel()
    lam2 = (1 - g.p_good_bad - g.p_bad_good) ** 2
    for given, want in ((True, g.pi_bad + (1 - g.pi_bad) * lam2), (False, g.pi_bad * (1 - lam2))):
        n = int((prev == given).sum())
        got = nxt[prev == given].mean()
        se = math.sqrt(want * (1 - want) / n)
        assert abs(got - want) < 4 * se, (given, got, want, se, n)


def test_bad_spells_last_one_over_p_bad_good():
    """The k-step formula reproduces a step-by-step chain: with p_bg = 1 a bad state
    lasts exactly one step, so two pings 2 steps apart are lost together with
    probability pi_b * P(bad after 2 | bad) = pi_b * (pi_b + (1 - pi_b) lam^2)."""
    g = GilbertElliott(p_good_bad=0.3, p_bad_good=1.0)
    assert g.p_bad_after(True, 1) == pytest.approx(0.0)
    assert g.p_bad_after(True, 2) == pytest.approx(g.p_good_bad)
    assert g.p_bad_after(False, 1) == pytest.approx(g.p_good_bad)


def test_bernoulli_pings_are_uncorrelated_in_time():
    """Control: the same mean loss under the Bernoulli model shows no memory.

    Binomial standard errors on the counts of each condition; 4 standard errors.
    """
    out = outcomes(ChannelSpec(p_loss=0.2), 200, 1000)
    prev, nxt = out[:, :-1].ravel(), out[:, 1:].ravel()
    for given in (True, False):
        n = int((prev == given).sum())
        se = math.sqrt(0.2 * 0.8 / n)
        assert abs(nxt[prev == given].mean() - 0.2) < 4 * se


def _run(spec: ChannelSpec, shuffle: int | None, seed: int = 8):
    g = random_disc(40, 2.5, rng=np.random.default_rng(3))
    sim = Simulation(
        g,
        SizeEstimation,
        params=Params(t_ref=5, tp_max=60),
        channel=spec,
        seed=seed,
        trace=True,
        sample_every=10,
    )
    if shuffle is not None:
        sim.kernel.tie_shuffle = np.random.default_rng(shuffle)
    return sim.run(900)


@pytest.mark.slow
def test_gilbert_elliott_is_deterministic_and_independent_of_event_order():
    """Same seed, same run; shuffled simultaneous events, same summary, metrics, trace."""
    spec = ChannelSpec(
        p_loss=0.05,
        delay={"dist": "uniform_int", "low": 0, "high": 2},
        loss_model="gilbert_elliott",
        gilbert_elliott={"p_good_bad": 0.05, "p_bad_good": 0.3, "loss_good": 0.05},
    )
    base = _run(spec, None)
    assert base.summary["pings_lost"] > 0
    cols = list(base.trace.columns)
    key = base.trace.sort_values(cols, kind="stable").reset_index(drop=True)
    for shuffle in (None, 1, 2):
        other = _run(spec, shuffle)
        assert other.summary == base.summary
        pd.testing.assert_frame_equal(other.metrics, base.metrics)
        pd.testing.assert_frame_equal(
            other.trace.sort_values(cols, kind="stable").reset_index(drop=True), key
        )
    assert _run(spec, None, seed=9).summary != base.summary


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"p_good_bad": 0.1, "p_bad_good": 0.0}, "p_bad_good"),
        ({"p_good_bad": -0.1, "p_bad_good": 0.2}, "p_good_bad"),
        ({"p_good_bad": 0.1, "p_bad_good": 0.2, "loss_bad": 1.5}, "loss_bad"),
        ({"p_good_bad": 0.1, "p_bad_good": 0.2, "loss_god": 0.1}, "loss_god"),
        ({"p_bad_good": 0.2}, "p_good_bad"),
    ],
)
def test_bad_gilbert_elliott_tables_name_the_key(table, key):
    with pytest.raises(ConfigError, match=rf"channel\.gilbert_elliott\.{key}"):
        ChannelSpec(loss_model="gilbert_elliott", gilbert_elliott=table)


def test_loss_model_and_table_must_agree():
    with pytest.raises(ConfigError, match=r"channel\.loss_model"):
        ChannelSpec(loss_model="burst")
    with pytest.raises(ConfigError, match=r"channel\.gilbert_elliott is missing"):
        ChannelSpec(loss_model="gilbert_elliott")
    with pytest.raises(ConfigError, match=r"channel\.gilbert_elliott is given"):
        ChannelSpec(gilbert_elliott={"p_good_bad": 0.1, "p_bad_good": 0.2})


GE_CONFIG = """
[experiment]
name = "bursty"
seeds = 1
horizon = 200

[primitive]
name = "synchronization"

[params]
t_ref = 5
tp_max = 20

[topology]
kind = "random_disc"
n = 10
radius = 1.5

[channel]
loss_model = "gilbert_elliott"

[channel.gilbert_elliott]
p_good_bad = 0.05
p_bad_good = 0.3
"""


def test_config_sweeps_a_gilbert_elliott_parameter():
    from wospp_des.experiment.validate import parse_config

    exp = parse_config(GE_CONFIG + '\n[sweep]\n"channel.gilbert_elliott.p_bad_good" = [0.1, 0.5]\n')
    assert [p.config["channel"]["gilbert_elliott"]["p_bad_good"] for p in exp.points] == [0.1, 0.5]
    assert [p.columns["channel.gilbert_elliott.p_bad_good"] for p in exp.points] == [0.1, 0.5]
    assert exp.points[0].columns["channel.loss_model"] == "gilbert_elliott"


def test_configs_without_a_loss_model_keep_their_columns():
    from wospp_des.experiment.validate import parse_config

    text = GE_CONFIG.split("[channel]")[0]
    cols = parse_config(text).points[0].columns
    assert not any(c.startswith(("channel.loss_model", "channel.gilbert")) for c in cols)


def test_bad_gilbert_elliott_key_in_a_config_exits_2(tmp_path, capsys):
    from wospp_des.cli.main import main

    path = tmp_path / "bad.toml"
    path.write_text(GE_CONFIG.replace("p_bad_good = 0.3", "p_bad_god = 0.3"))
    assert main(["run", str(path), "--dry-run"]) == 2
    assert "channel.gilbert_elliott.p_bad_god" in capsys.readouterr().err
    path.write_text(GE_CONFIG + '\n[sweep]\n"channel.gilbert_elliott.p_bad" = [0.1]\n')
    assert main(["run", str(path), "--dry-run"]) == 2
    assert "'channel.gilbert_elliott.p_bad' names nothing" in capsys.readouterr().err


def test_moving_agents_get_bursty_loss_too():
    """The mobile channel keeps the chains (keyed by the pair in range) and stays
    deterministic; pi_bad = 0.5 with loss_bad = 1 loses about half the pings."""
    from wospp_des.primitives import get

    g = random_disc(30, 2.0, rng=np.random.default_rng(1))
    spec = ge(p_good_bad=0.1, p_bad_good=0.1)

    def run():
        sim = Simulation(
            g, get("aggregation"), params=Params(t_ref=10, tp_max=100), channel=spec, seed=1
        )
        assert type(sim.channel).__name__ == "MobileChannel"
        return sim.run(600).summary

    first = run()
    assert run() == first
    assert 0.3 < first["pings_lost"] / first["pings_sent"] < 0.7
