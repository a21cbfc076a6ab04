"""Link models: which positioned node pairs are linked, and how well.

``link_model = "unit_disc"`` (the default) is the generators' and position files' own
rule: a link, lossless, between nodes within range ``r``.

``link_model = "log_normal"`` is log-normal shadowing (Bettstetter & Hartmann,
connectivity under shadow fading) with the transitional region of Zuniga &
Krishnamachari (the basis of TOSSIM's link layer). The received power falls with
``10 eta log10(d)`` dB and every ordered pair ``(u, v)`` gets a static shadowing
``X ~ N(0, sigma_db^2)`` dB; on top of it, fading of ``sigma_f = fading_db`` dB varies
from ping to ping. A ping gets through when the margin is positive, so the pair's
packet reception ratio is::

    PRR = Q((10 eta log10(d / d50) - X) / sigma_f)        (sigma_f = 0: 1 if X >= ..., else 0)

and over pairs at distance ``d`` its mean is ``Q(10 eta log10(d / d50) / sqrt(sigma^2 +
sigma_f^2))``: ``d50`` is the distance at which half the pings get through on average.
The result is a :class:`networkx.DiGraph` with edge ``prr``, ``p_loss = 1 - prr`` and
``margin_db = X - 10 eta log10(d / d50)`` (the link's received power relative to the
mean power at ``d50``, which ``[radio]`` compares for capture); links with
``PRR < prr_min`` are dropped.

Per-ping fading is represented by that static PRR: the channel loses each ping on the
link independently with the edge's ``p_loss`` (the Bernoulli model), which has the same
expectation as drawing the fading per ping. Time-correlated loss is the channel's
business (``channel.loss_model = "gilbert_elliott"``).

Shadowing is a keyed draw of the pair (node indices in graph order) and of one 64-bit
key taken from the topology's generator, so it does not depend on the order in which
candidate pairs are found; with ``symmetric = true`` both directions share one draw
(and one PRR). Candidate pairs come from a k-d tree within the distance beyond which
the PRR stays below ``prr_min`` even for a shadowing of 6 sigma (a pair with a larger
draw, probability ~1e-9, is missed).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree
from scipy.special import ndtr, ndtri

from wospp_des.engine import rng as keyed
from wospp_des.errors import TopologyError

__all__ = [
    "LINK_MODELS",
    "LOG_NORMAL_KEYS",
    "LogNormal",
    "apply_link_model",
    "check_link_model",
    "log_normal_links",
]

#: Values of ``topology.link_model``.
LINK_MODELS = ("unit_disc", "log_normal")

#: Shadowing bound (in sigmas) used to find candidate pairs.
_SIGMAS = 6.0


@dataclass(frozen=True)
class LogNormal:
    """Parameters of the log-normal shadowing link model (see the module notes).

    Parameters
    ----------
    d50
        Distance (the positions' unit) at which the expected PRR is 0.5; > 0.
    path_loss_exponent
        eta, > 0 (default 3).
    sigma_db
        Standard deviation of the static shadowing, dB, >= 0 (default 4).
    fading_db
        Standard deviation of the per-ping fading, dB, >= 0 (default 2; 0 gives links
        of PRR 1 only, a hard threshold on the shadowed distance).
    symmetric
        Both directions of a pair share one shadowing draw (default false).
    prr_min
        Links of lower PRR are dropped; in [0, 1] (default 0.05).
    """

    d50: float
    path_loss_exponent: float = 3.0
    sigma_db: float = 4.0
    fading_db: float = 2.0
    symmetric: bool = False
    prr_min: float = 0.05

    def __post_init__(self) -> None:
        def number(name: str) -> float:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise TopologyError(
                    f"topology.{name} must be a finite number, got {v!r}", key=f"topology.{name}"
                )
            return float(v)

        if not number("d50") > 0:
            raise TopologyError(f"topology.d50 must be > 0, got {self.d50!r}", key="topology.d50")
        if not number("path_loss_exponent") > 0:
            raise TopologyError(
                f"topology.path_loss_exponent must be > 0, got {self.path_loss_exponent!r}",
                key="topology.path_loss_exponent",
            )
        for name in ("sigma_db", "fading_db"):
            if number(name) < 0:
                raise TopologyError(
                    f"topology.{name} must be >= 0, got {getattr(self, name)!r}",
                    key=f"topology.{name}",
                )
        if not 0.0 <= number("prr_min") <= 1.0:
            raise TopologyError(
                f"topology.prr_min must be in [0, 1], got {self.prr_min!r}", key="topology.prr_min"
            )
        if not isinstance(self.symmetric, bool):
            raise TopologyError(
                f"topology.symmetric must be true or false, got {self.symmetric!r}",
                key="topology.symmetric",
            )

    def expected_prr(self, d: np.ndarray | float) -> np.ndarray:
        """Mean PRR over pairs at distance ``d``: ``Q(10 eta log10(d/d50) / sqrt(s^2 + sf^2))``."""
        spread = math.hypot(self.sigma_db, self.fading_db)
        margin = 10.0 * self.path_loss_exponent * np.log10(np.asarray(d, dtype=float) / self.d50)
        if spread == 0:
            return (margin <= 0).astype(float)
        return ndtr(-margin / spread)

    def prr(self, d: np.ndarray, shadow: np.ndarray) -> np.ndarray:
        """PRR of pairs at distances ``d`` with shadowing ``shadow`` (dB)."""
        margin = 10.0 * self.path_loss_exponent * np.log10(d / self.d50) - shadow
        if self.fading_db == 0:
            return (margin <= 0).astype(float)
        return ndtr(-margin / self.fading_db)

    def max_distance(self) -> float:
        """Distance beyond which a PRR >= prr_min needs a shadowing above 6 sigma."""
        if self.prr_min <= 0:
            return math.inf
        slack = _SIGMAS * self.sigma_db
        if self.fading_db > 0:
            slack += self.fading_db * float(ndtri(1.0 - self.prr_min))
        return self.d50 * 10.0 ** (slack / (10.0 * self.path_loss_exponent))


#: Keys of the log-normal model in a ``[topology]`` table, with their defaults.
LOG_NORMAL_KEYS: Mapping[str, Any] = {
    f.name: (None if f.name == "d50" else f.default) for f in fields(LogNormal)
}


def _shadowing(key: int, i: np.ndarray, j: np.ndarray, n: int) -> np.ndarray:
    """Standard normal per ordered pair, keyed by ``i * n + j`` (Box-Muller)."""
    pair = i.astype(np.uint64) * np.uint64(n) + j.astype(np.uint64)
    u1 = keyed.uniform_array(key, (0,), pair)
    u2 = keyed.uniform_array(key, (1,), pair)
    return np.sqrt(-2.0 * np.log1p(-u1)) * np.cos(2.0 * np.pi * u2)


def log_normal_links(g: nx.Graph, model: LogNormal, rng: np.random.Generator) -> nx.DiGraph:
    """The graph's nodes (and their attributes) linked by log-normal shadowing.

    Parameters
    ----------
    g
        A graph with ``pos`` on every node; its edges are ignored.
    model
        The link model's parameters.
    rng
        The topology's generator: one 64-bit key is drawn from it for the shadowing.

    Returns
    -------
    networkx.DiGraph
        Same nodes and graph attributes; edge ``u -> v`` with ``prr``, ``p_loss =
        1 - prr`` and ``margin_db`` (its received power above the mean power at ``d50``,
        dB: the shadowing less the path loss beyond ``d50``; the radio's power) for every
        ordered pair with ``prr >= prr_min``;
        ``G.graph["link_model"] = "log_normal"``.

    Raises
    ------
    TopologyError
        If some node has no position.
    """
    nodes = list(g.nodes)
    missing = [v for v in nodes if "pos" not in g.nodes[v]]
    if missing:
        raise TopologyError(
            f"topology.link_model = 'log_normal' needs node positions; {len(missing)} nodes "
            f"have none (e.g. {missing[0]!r})"
        )
    key = int(rng.integers(0, 2**63, dtype=np.int64))
    n = len(nodes)
    pts = np.array([g.nodes[v]["pos"][:2] for v in nodes], dtype=float).reshape(n, 2)
    reach = model.max_distance()
    if math.isinf(reach):
        a, b = np.triu_indices(n, 1)
    else:
        pairs = cKDTree(pts).query_pairs(reach, output_type="ndarray")
        a, b = (pairs[:, 0], pairs[:, 1]) if len(pairs) else (np.array([], int),) * 2
    d = np.hypot(*(pts[a] - pts[b]).T) if len(a) else np.array([])
    d = np.maximum(d, 1e-12 * model.d50)  # coincident nodes: the strongest link
    # i -> j for a < b uses draw (a, b); j -> i uses (b, a), or (a, b) when symmetric.
    x_ab = model.sigma_db * _shadowing(key, a, b, n)
    x_ba = x_ab if model.symmetric else model.sigma_db * _shadowing(key, b, a, n)
    src = np.concatenate([a, b])
    dst = np.concatenate([b, a])
    prr = np.concatenate([model.prr(d, x_ab), model.prr(d, x_ba)])
    loss_db = 10.0 * model.path_loss_exponent * np.log10(d / model.d50)
    margin = np.concatenate([x_ab - loss_db, x_ba - loss_db])
    keep = prr >= model.prr_min if model.prr_min > 0 else prr > 0
    order = np.lexsort((dst[keep], src[keep]))
    src, dst, prr = src[keep][order], dst[keep][order], prr[keep][order]
    margin = margin[keep][order]
    out = nx.DiGraph()
    out.graph.update(g.graph)
    out.add_nodes_from(g.nodes(data=True))
    out.add_edges_from(
        (nodes[s], nodes[t], {"prr": p, "p_loss": 1.0 - p, "margin_db": m})
        for s, t, p, m in zip(
            src.tolist(), dst.tolist(), prr.tolist(), margin.tolist(), strict=True
        )
    )
    out.graph["link_model"] = "log_normal"
    name = g.graph.get("name")
    label = f"log-normal links (d50={model.d50:g})"
    out.graph["name"] = f"{name}, {label}" if name else label
    return out


def check_link_model(link_model: str, params: Mapping[str, Any]) -> LogNormal | None:
    """Check a spec's link model and its keys; the :class:`LogNormal` it describes, if any.

    Called by :func:`~wospp_des.topology.kinds.check_spec` when a config is validated
    (no graph is built) and by :func:`apply_link_model`.

    Raises
    ------
    TopologyError
        Unknown model, keys of another model, missing ``d50`` or bad parameter values.
    """
    if link_model not in LINK_MODELS:
        raise TopologyError(
            f"topology.link_model must be one of {', '.join(LINK_MODELS)}, got {link_model!r}",
            key="topology.link_model",
        )
    if link_model == "unit_disc":
        if params:
            key = next(iter(params))
            raise TopologyError(
                f"topology.{key} belongs to link_model = 'log_normal' "
                "(this topology uses unit_disc links)",
                key=f"topology.{key}",
            )
        return None
    if params.get("d50") is None:
        raise TopologyError(
            "topology.d50 is required with link_model = 'log_normal' (the distance at which "
            "half the pings get through, in the positions' unit)",
            key="topology.d50",
        )
    return LogNormal(**dict(params))


def apply_link_model(
    g: nx.Graph, link_model: str, params: Mapping[str, Any], rng: np.random.Generator
) -> nx.Graph:
    """Relink ``g`` with ``link_model`` (``"unit_disc"`` leaves it as it is).

    Parameters
    ----------
    g
        The graph a kind built (positions on every node for ``"log_normal"``).
    link_model
        A value of :data:`LINK_MODELS`.
    params
        The model's keys from the spec (:data:`LOG_NORMAL_KEYS`).
    rng
        The topology's generator.

    Raises
    ------
    TopologyError
        As :func:`check_link_model`.
    """
    model = check_link_model(link_model, params)
    return g if model is None else log_normal_links(g, model, rng)
