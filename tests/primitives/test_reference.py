"""Every primitive declares every option it accepts and every metric it reports.

The reference (``wospp primitives``, ``docs/reference/primitives.md``) is made from the
declarations, so these tests are what keeps it true: each catalogue primitive runs on a
small swarm in every variant that changes what it reports (``correct``, an object, a
source, ...), and the names it emits are compared with the names it declares, both
ways (nothing undeclared is emitted; every declared metric is emitted by some variant).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wospp_des.api import simulate, topology_rng
from wospp_des.engine.channel import ChannelSpec
from wospp_des.engine.params import Params
from wospp_des.engine.primitive import RUN_FACT_METRICS, Metric, Option
from wospp_des.engine.simulation import Simulation
from wospp_des.errors import ConfigError
from wospp_des.experiment.columns import RUN_FACTS
from wospp_des.primitives import get
from wospp_des.primitives.reference import REGENERATE, catalogue, reference_markdown
from wospp_des.topology import random_disc

ROOT = Path(__file__).resolve().parents[2]
CATALOGUE = catalogue()

_SEQ = [
    {"primitive": "aggregation", "duration": 60},
    {"primitive": "leader_election", "duration": 40},
    {"primitive": "follow_leader", "duration": 60, "leader": "elect"},
    {"primitive": "gas_expansion", "duration": 40},
]
_LAYERS = [
    {"primitive": "synchronization"},
    {"primitive": "leader_election", "label": "election"},
]

#: Per primitive, the option sets whose runs together emit every declared metric.
VARIANTS: dict[str, list[dict]] = {
    "synchronization": [{}],
    "size_estimation": [{}, {"correct": True, "min_quiet": 2, "window": 3}],
    "leader_election": [{}],
    "localize_object": [{}],
    "swarm_center": [{}, {"per_cycle": True}],
    "periphery": [{}],
    "hop_count": [{}, {"source": 0, "limit": 2}],
    "aggregation": [{}, {"object": "edge"}],
    "aggregation_object": [{}],
    "gradient_taxis": [{}],
    "follow_leader": [{}],
    "gas_expansion": [{}],
    "sequential": [{"phases": _SEQ}],
    "interleaved": [{"layers": _LAYERS}, {"layers": [*_LAYERS, {"primitive": "aggregation"}]}],
}


def _run(name: str, options: dict):
    graph = random_disc(10, 1.3, rng=topology_rng(3))
    prim = get(name, **options)
    res = simulate(prim, graph=graph, t_ref=3, tp_max=20, seed=5, horizon=200, sample_every=10)
    return prim, res


def test_every_catalogue_primitive_has_variants():
    assert set(VARIANTS) == set(CATALOGUE)


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_every_option_accepted_is_declared(name):
    cls = CATALOGUE[name]
    declared = [o.name for o in cls.option_specs]
    assert len(declared) == len(set(declared)), f"{name}: an option is declared twice"
    missing = set(cls.options) - set(declared)
    assert not missing, f"{name}: options {sorted(missing)} have no Option in option_specs"
    extra = set(declared) - set(cls.options)
    assert not extra, f"{name}: option_specs declares {sorted(extra)}, not keys of options"
    for opt in cls.option_specs:
        assert isinstance(opt, Option) and opt.type and opt.meaning, (name, opt)
    assert cls.about, f"{name}: no one-line 'about'"


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_declared_metrics_are_well_formed(name):
    metrics = CATALOGUE[name].metric_specs
    names = [m.name for m in metrics]
    assert len(names) == len(set(names)), f"{name}: a metric is declared twice"
    clash = set(names) & set(RUN_FACTS)
    assert not clash, f"{name}: declares run facts {sorted(clash)} as its own"
    for m in metrics:
        assert isinstance(m, Metric) and m.meaning, (name, m)
        assert m.type in ("float", "int", "bool", "str", "node id"), (name, m)


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_every_metric_emitted_is_declared_and_every_declared_one_emitted(name):
    emitted_all: set[str] = set()
    for options in VARIANTS[name]:
        prim, res = _run(name, options)
        declared = prim.declared_metrics()
        series = {m.name for m in declared if m.series}
        summary = {m.name for m in declared if m.summary}
        emitted_series = set(res.metrics["metric"].unique())
        emitted_summary = set(res.summary) - set(RUN_FACTS)
        assert emitted_series <= series, (
            f"{name} {options}: undeclared series {sorted(emitted_series - series)}"
        )
        assert emitted_summary <= summary, (
            f"{name} {options}: undeclared summary keys {sorted(emitted_summary - summary)}"
        )
        assert set(RUN_FACTS) <= set(res.summary)
        emitted_all |= emitted_series | emitted_summary
    # the class's own declarations (a composition's parts are checked on their own)
    declared_all = {m.name for m in CATALOGUE[name].metric_specs}
    never = {n for n in declared_all - emitted_all if not n.startswith("<")}
    assert not never, f"{name}: declared but never emitted by its variants: {sorted(never)}"


def test_run_facts_are_declared_once():
    assert tuple(m.name for m in RUN_FACT_METRICS) == RUN_FACTS


def test_checked_in_reference_page_is_current():
    page = ROOT / "docs" / "reference" / "primitives.md"
    current = page.read_text(encoding="utf-8") if page.is_file() else ""
    assert current == reference_markdown(), (
        f"docs/reference/primitives.md is stale; regenerate it with `{REGENERATE}`"
    )


def _kind(value) -> str:
    """The declared type a summary value has (``nan`` for a missing one)."""
    if isinstance(value, bool | np.bool_):
        return "bool"
    if isinstance(value, int | np.integer):
        return "int"
    if isinstance(value, float | np.floating):
        return "nan" if math.isnan(value) else "float"
    return "nan" if value is None else type(value).__name__


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_summary_values_have_their_declared_type_whatever_the_clock(name):
    # an integer delay and horizon keep every event time an int, a fractional delay makes
    # them floats: a column's type must not follow (time_to_one_leader and horizon did)
    graph = random_disc(10, 1.3, rng=topology_rng(3))
    seen: dict[str, set[str]] = {}
    for options in VARIANTS[name]:
        for delay, horizon in ((0, 200), (1, "10 tp_max"), (0.5, 200.0)):
            for engine in ("simpy", "vector"):
                prim = get(name, **options)
                try:
                    sim = Simulation(
                        graph,
                        prim,
                        params=Params(t_ref=3, tp_max=20),
                        channel=ChannelSpec(delay=delay),
                        seed=5,
                        engine=engine,
                    )
                except ConfigError:  # the vector engine refuses the moving primitives
                    assert engine == "vector"
                    continue
                declared = {m.name: m.type for m in prim.declared_metrics() if m.summary}
                declared.update((m.name, m.type) for m in RUN_FACT_METRICS)
                for key, value in sim.run(horizon).summary.items():
                    seen.setdefault(key, set()).add(_kind(value))
                    want = declared[key]
                    kind = _kind(value)
                    if want == "node id":
                        assert kind in ("int", "str", "nan"), (key, value)
                    else:
                        assert kind in (want, "nan"), (name, engine, delay, key, value, want)
    assert {"horizon", *RUN_FACTS} <= set(seen), name
