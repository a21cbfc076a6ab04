"""The vector engine's two forms of timers expire the same agents in the same order.

:class:`~wospp_des.engine.vector.timers.HeapTimers` (compiled heap) and
:class:`~wospp_des.engine.vector.timers.ListTimers` (dict of lists) are driven through
one random history of timers set (agents re-set, so stale entries pile up, several for
one time), taken instant by instant, and must answer alike at every step; and the
agents due come in the order their timers were set, which a sorted-by-agent heap or a
last-in-first-out list would break.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wospp_des.engine.vector import compiled
from wospp_des.engine.vector.timers import HeapTimers, ListTimers

pytestmark = pytest.mark.skipif(not compiled.ENABLED, reason="numba is not installed")


@settings(max_examples=150, deadline=None)
@given(
    n=st.integers(1, 40),
    span=st.integers(1, 12),
    steps=st.integers(1, 60),
    seed=st.integers(0, 2**32 - 1),
)
def test_heap_and_list_timers_agree(n, span, steps, seed):
    rng = np.random.default_rng(seed)
    forms = []
    for cls in (HeapTimers, ListTimers):
        tkey, at = np.full(n, -1, dtype=np.int64), np.full(n, -1, dtype=np.int64)
        kw = {"capacity": 2} if cls is HeapTimers else {}  # grows as it fills
        forms.append((cls(tkey, at, **kw), tkey, at))
    for now in range(steps):
        m = int(rng.integers(0, 2 * n))  # up to 2n: big sets take the sorted path
        agents = rng.permutation(n)[: min(m, n)].astype(np.int64)
        times = now + 1 + rng.integers(0, span, agents.size)
        for timers, _, _ in forms:
            timers.set(agents, times)
        heap, lists = forms[0][0], forms[1][0]
        assert heap.next_time() == lists.next_time()
        assert heap.count == lists.count
        assert (forms[0][1] == forms[1][1]).all() and (forms[0][2] == forms[1][2]).all()
        t = heap.next_time()
        if t is None:
            continue
        got_heap, got_list = heap.take(t), lists.take(t)
        assert got_heap is not None and got_list is not None
        assert got_heap.tolist() == got_list.tolist()
        # live timers due at t, in the order they were last set
        tkey, at = forms[0][1], forms[0][2]
        due = sorted((int(tkey[a]), a) for a in range(n) if at[a] == t and tkey[a] >= 0)
        assert got_heap.tolist() == [a for _, a in due]
        assert heap.take(t) is None and lists.take(t) is None
        for _, tk, ta in forms:  # the engine clears an expired timer
            tk[got_heap] = -1
            ta[got_heap] = -1
