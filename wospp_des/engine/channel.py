"""The channel: who hears a broadcast, when, and from which direction.

:class:`ChannelSpec` is the validated description (global loss and delay, delay
distribution, direction sensing; in :mod:`wospp_des.engine.channel_spec`, whose names
are importable from here too). :class:`Channel` is its runtime over one graph. A
broadcast is delivered in bulk: for each out-neighbour the channel decides loss and
delay, skips receivers that are certainly deaf at the arrival time (active or
refractory: a timestamp comparison), and appends the ping to the kernel's bucket for
the arrival instant. No SimPy event is created per neighbour.

Loss and random delays are keyed draws (:mod:`wospp_des.engine.rng`) of
``(sender, receiver, broadcast time)``, so they do not depend on the order in which
simultaneous broadcasts are processed. A per-edge ``delay`` overrides the global
delay; a per-edge ``p_loss`` combines with the global loss (``ChannelSpec.edge_loss``);
both are read from the graph by :mod:`wospp_des.engine.links`, as the vector engine
reads them.

With ``loss_model = "gilbert_elliott"`` every directed link also carries a two-state
(good/bad) Markov chain advanced once per step (:class:`GilbertElliott`): bursty loss,
independent of the Bernoulli losses above. A link's chain is advanced lazily, when a
ping uses it, by the closed-form k-step transition and one keyed draw, so idle links
cost nothing and the cost of a ping does not grow with the time since the last one
(:mod:`wospp_des.engine.bursts`, the rule both engines use).
"""

from __future__ import annotations

from typing import Any

import networkx as nx
import numpy as np

from wospp_des.engine import rng as keyed
from wospp_des.engine.bearings import Bearings
from wospp_des.engine.bursts import BurstChains
from wospp_des.engine.channel_spec import (
    BLANK_PING,
    DELAY_DISTRIBUTIONS,
    EDGE_LOSS_RULES,
    GE_KEYS,
    LOSS_MODELS,
    ChannelSpec,
    DelayDistribution,
    GilbertElliott,
    Ping,
)
from wospp_des.engine.links import LinkTable
from wospp_des.errors import ConfigError, TopologyError

__all__ = [
    "BLANK_PING",
    "DELAY_DISTRIBUTIONS",
    "EDGE_LOSS_RULES",
    "GE_KEYS",
    "LOSS_MODELS",
    "Channel",
    "ChannelSpec",
    "DelayDistribution",
    "GilbertElliott",
    "Ping",
]


class Channel:
    """Runtime channel over one graph (static positions).

    Parameters
    ----------
    graph
        :class:`networkx.Graph` or :class:`networkx.DiGraph`; node order defines the
        agent indices.
    spec
        The channel description.
    keys
        The run's keyed random streams.
    kernel
        The kernel whose instants receive deliveries.
    busy_until
        Shared list: the time until which each agent is certainly deaf.
    recorder
        Trace recorder or ``None``.

    Attributes
    ----------
    static_targets
        Class attribute: ``True`` when a broadcast of ``sender`` always reaches its
        out-neighbours :attr:`out` ``[sender]``, so :meth:`transmit` reads the adjacency
        list without calling :meth:`targets`. A subclass that overrides
        :meth:`targets` sets it ``False``.
    carries_payloads
        ``True`` once a broadcast has carried a payload (:attr:`Agent.payload
        <wospp_des.engine.agent.Agent.payload>`): from then on code blocks get a
        :class:`Ping` per heard ping with its payload instead of the shared
        :data:`BLANK_PING`.
    """

    static_targets: bool = True

    def __init__(
        self,
        graph: nx.Graph,
        spec: ChannelSpec,
        keys: keyed.Keys,
        kernel: Any,
        busy_until: list[float],
        recorder: Any = None,
    ) -> None:
        self.spec = spec
        self.keys = keys
        self.kernel = kernel
        self.busy = busy_until
        self.recorder = recorder
        nodes = list(graph.nodes)
        index = {v: i for i, v in enumerate(nodes)}
        self.n = len(nodes)
        self.directed = graph.is_directed()
        adj = graph.succ if self.directed else graph.adj
        self.out: list[list[int]] = [[index[u] for u in adj[v]] for v in nodes]
        # The class's value, copied to the instance: transmit reads it once per
        # broadcast, and an instance attribute is the faster look-up.
        self.static_targets = self.static_targets
        # (empty when targets are dynamic: _transmit_general then builds the array per broadcast)
        self._out_arr: list[np.ndarray] = (
            [np.array(o, dtype=np.uint64) for o in self.out] if self.static_targets else []
        )
        # Per-link loss and delay: None means "all links use the global value".
        links = LinkTable.of(graph, spec, nodes)
        self._ploss = links.p_loss
        self._delay = links.delay
        model = spec.delay_model
        self._dist: DelayDistribution | None
        self._d0: float
        if isinstance(model, DelayDistribution):
            self._dist, self._d0 = model, 0.0
        else:
            self._dist, self._d0 = None, model
        self._fast = (
            self._ploss is None
            and spec.p_loss == 0.0
            and self._delay is None
            and self._dist is None
        )
        pos = nx.get_node_attributes(graph, "pos")
        # Agent positions (None on graphs without positions; x is None exactly when y is).
        self.x: list[float] | None
        self.y: list[float] | None
        self.has_positions = len(pos) == self.n and self.n > 0
        if self.has_positions:
            self.x = [float(pos[v][0]) for v in nodes]
            self.y = [float(pos[v][1]) for v in nodes]
        else:
            self.x = self.y = None
        self.n_sent = 0
        self.n_lost = 0
        self._dl_time = -1.0
        self._dl: dict[int, list[tuple]] = {}
        self.carries_payloads = False
        #: The run's radio (:mod:`wospp_des.engine.radio`), told of every broadcast.
        self.radio: Any = None
        self.bearings = Bearings(spec, keys.noise)
        self._init_bursts(spec)

    def _init_bursts(self, spec: ChannelSpec) -> None:
        """Gilbert-Elliott chains of the links (:mod:`wospp_des.engine.bursts`), if any."""
        self._ge: GilbertElliott | None = spec.burst_model
        self._bursts = BurstChains(self._ge, self.keys.burst, self.n) if self._ge else None
        if self._ge is not None:
            self._fast = False

    # -- transmission -----------------------------------------------------------
    def transmit(
        self, sender: int, now: float, wave: tuple, payload: Any = None, members: Any = None
    ) -> None:
        """Deliver one broadcast of ``sender`` at time ``now`` to its neighbours.

        ``members`` is the wave's member set (the agents that took part in it, see
        :class:`~wospp_des.engine.kernel.WaveLedger`); the pings carry it to the agents
        that relay them.
        """
        x = self.x[sender] if self.x is not None else None
        y = self.y[sender] if self.y is not None else None
        ping = (sender, wave, x, y, payload, members)
        if payload is not None:
            self.carries_payloads = True
        if self.radio is not None:
            self.radio.transmitted(sender, now)
        # a static channel's targets are its adjacency lists (no method call)
        targets = self.out[sender] if self.static_targets else self.targets(sender)
        self.n_sent += len(targets)
        if not targets:
            return
        busy = self.busy
        rec = self.recorder
        if self._fast:
            arrival = now + self._d0
            if arrival != self._dl_time:  # every broadcast of an instant shares one bucket
                self._dl_time = arrival
                self._dl = self.kernel.instant(arrival).deliveries
            dl = self._dl
            for r in targets:
                if busy[r] > arrival:
                    if rec is not None:
                        rec.ping_event(arrival, r, "busy", sender, wave)
                    continue
                lst = dl.get(r)
                if lst is None:
                    dl[r] = [ping]
                else:
                    lst.append(ping)
            return
        self._transmit_general(sender, now, ping, targets)

    def targets(self, sender: int) -> list[int]:
        """Indices of the agents a broadcast of ``sender`` reaches now (its out-neighbours).

        Subclasses override this (the mobile channel answers from current positions)
        and set the class attribute :attr:`static_targets` to ``False``, so that
        :meth:`transmit` calls it and keyed draws use the list it returns.
        """
        return self.out[sender]

    def _transmit_general(self, sender: int, now: float, ping: tuple, targets: list[int]) -> None:
        keys = self.keys
        tkey = keyed.time_key(now)
        if self.static_targets:
            arr = self._out_arr[sender]
        else:
            arr = np.array(targets, dtype=np.uint64)
        ploss = self._ploss[sender] if self._ploss is not None else self.spec.p_loss
        if self._ploss is not None or ploss > 0.0:
            lost = (keyed.uniform_array(keys.loss, (sender, tkey), arr) < ploss).tolist()
        else:
            lost = None
        if self._bursts is not None:
            hit = self._bursts.lost(sender, now, targets)
            lost = hit if lost is None else [h or x for h, x in zip(hit, lost, strict=True)]
        if self._dist is not None:
            delays = self._dist.sample(
                keyed.uniform_array(keys.delay, (sender, tkey), arr)
            ).tolist()
        else:
            delays = None
        edge_delay = self._delay[sender] if self._delay is not None else None
        busy = self.busy
        rec = self.recorder
        wave = ping[1]
        kernel = self.kernel
        for j, r in enumerate(targets):
            if lost is not None and lost[j]:
                self.n_lost += 1
                if rec is not None:
                    rec.ping_event(now, r, "lost", sender, wave)
                continue
            if edge_delay is not None and edge_delay[j] is not None:
                d = edge_delay[j]
            elif delays is not None:
                d = delays[j]
            else:
                d = self._d0
            arrival = now + d
            if busy[r] > arrival:
                if rec is not None:
                    rec.ping_event(arrival, r, "busy", sender, wave)
                continue
            inst = kernel.instant(arrival)
            inst.mixed = True
            dl = inst.deliveries
            lst = dl.get(r)
            if lst is None:
                dl[r] = [ping]
            else:
                lst.append(ping)

    def positions(self) -> tuple[list[float], list[float]]:
        """The agents' coordinates ``(x, y)``, for code that needs a graph with positions.

        Raises
        ------
        TopologyError
            If the graph has no ``pos`` for its nodes.
        """
        x, y = self.x, self.y
        if x is None or y is None:
            raise TopologyError("this needs a topology with node positions ('pos')")
        return x, y

    # -- direction of arrival -----------------------------------------------------
    def bearing(self, receiver: int, ping: tuple, now: float) -> float | None:
        """Perceived bearing from ``receiver`` to the sender of ``ping`` (radians;
        :class:`~wospp_des.engine.bearings.Bearings`)."""
        x, y = self.x, self.y
        if ping[2] is None or x is None or y is None:
            return None
        return self.bearings.perceived(
            receiver, x[receiver], y[receiver], ping[0], ping[2], ping[3], now
        )

    def pings(self, receiver: int, raw: list[tuple], now: float, direction: bool) -> list[Ping]:
        """The :class:`Ping` objects a code block sees for the raw pings it heard."""
        if direction:
            return [Ping(self.bearing(receiver, p, now), p[4]) for p in raw]
        if not self.carries_payloads:
            return [BLANK_PING] * len(raw)
        return [Ping(None, p[4]) for p in raw]

    def move(self, agent: int, x: float, y: float) -> None:
        """Static channels do not support movement; see the mobile channel."""
        raise ConfigError("this topology is static; locomotion primitives need a mobile channel")
