"""Mutation harness: the test suite must catch wrong science, not only crashes.

Each mutant is one deliberate mistake in the model -- the SimPy engine or a primitive --
written as exact search/replace patches on the package's source. For every mutant the
harness copies the package to a scratch directory, applies the patches (a patch whose
search text does not occur exactly once stops the harness: mutants cannot rot silently
when the code they mutate changes), and runs the tests listed for it there: pytest with
``PYTHONPATH`` at the scratch copy, from a working directory where the real package
does not shadow it, stopping at the first failure. It prints one line per mutant::

    KILLED <name> by <test id>
    SURVIVED <name>

and exits 1 if any mutant survived (2 if the harness itself could not run a mutant:
a patch that does not apply, a mutant that does not import, a timeout, or a listed
test that fails on the unmutated package). Before the mutants it runs every listed test
once on an unmutated scratch copy, so that a kill always means the mutant changed a
result.

The tests listed for a mutant are semantic or scientific tests (hand-worked traces,
properties, the paper's measured values); the SimPy-vs-vector differential tests are
never listed, so no kill rests on them alone. See ``tests/README.md`` for the
mutants, what kills each and the equivalent mutants left out.

Usage::

    python tests/mutants.py            # all mutants, two at a time
    python tests/mutants.py --no-baseline   # in CI, right after the whole suite passed
    python tests/mutants.py --list     # names and descriptions
    python tests/mutants.py --only refractory_short -j 1
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "wospp_des"
TIMEOUT_S = 600
#: Address-space limit of one pytest run: a mutant that floods the event queue fails, not the machine.
MEMORY_BYTES = 4 * 2**30

# test files (node ids below are relative to the repository root)
TRACES = "tests/engine/test_engine_traces.py"
PROPS = "tests/engine/test_engine_properties.py"
INPUTS = "tests/engine/test_engine_inputs.py"
SCIENCE = "tests/engine/test_engine_science.py"
STATIC = "tests/primitives/test_static_primitives.py"
LOCO = "tests/primitives/test_locomotion.py"
MOBILE = "tests/engine/test_mobility.py"
SIZE = "tests/primitives/test_size_estimation.py"
SEEDS = "tests/experiment/test_seed_contract.py"
GOLDEN = "tests/golden/test_golden.py"
RADIO = "tests/engine/test_radio.py"
GOLDEN_QUICK = f"{GOLDEN}::test_golden_tables_are_unchanged[quickstart-simpy]"
COVERAGE = "tests/analysis/test_interval_coverage.py"
FLAGS = "tests/primitives/test_outcome_flags.py"
DEFAULTS = "tests/primitives/test_derived_defaults.py"
LINKS = "tests/engine/test_link_processes.py"
GE_TESTS = "tests/engine/test_links.py"
VSEM = "tests/engine/test_vector_semantics.py"
TIMERS = "tests/engine/test_timer_draws.py"


@dataclass(frozen=True)
class Mutant:
    """One deliberate mistake: patches ``(file, search, replace)`` and the tests that catch it."""

    name: str
    what: str
    patches: tuple[tuple[str, str, str], ...]
    tests: tuple[str, ...]


MUTANTS: tuple[Mutant, ...] = (
    Mutant(
        "refractory_short",
        "refractory one step shorter than t_ref",
        (
            (
                "engine/agent.py",
                "self._busy[self.index] = now + self._t_ref",
                "self._busy[self.index] = now + self._t_ref - 1",
            ),
        ),
        (f"{SCIENCE}::test_size_estimation_converges_below_n", f"{TRACES}::test_three_agent_line"),
    ),
    Mutant(
        "refractory_long",
        "refractory one step longer than t_ref",
        (
            (
                "engine/agent.py",
                "self._busy[self.index] = now + self._t_ref",
                "self._busy[self.index] = now + self._t_ref + 1",
            ),
        ),
        (f"{SCIENCE}::test_size_estimation_converges_below_n", f"{TRACES}::test_three_agent_line"),
    ),
    Mutant(
        "hear_while_refractory",
        "refractory agents hear pings (the channel and the agent both let them through)",
        (
            (
                "engine/agent.py",
                "if self._active or self._busy[i] > now or not self.alive:",
                "if self._active or not self.alive:",
            ),
            (
                "engine/channel.py",
                '            if busy[r] > arrival:\n                if rec is not None:\n                    rec.ping_event(arrival, r, "busy", sender, wave)\n                continue\n            inst',
                "            if False:\n                continue\n            inst",
            ),
            (
                "engine/channel.py",
                "                if busy[r] > arrival:\n                    if rec",
                "                if False:\n                    if rec",
            ),
        ),
        (
            f"{TRACES}::test_triangle_simultaneous_relays_do_not_hear_each_other",
            f"{PROPS}::test_no_agent_hears_while_active_or_refractory",
        ),
    ),
    Mutant(
        "timers_before_pings",
        "ties at one instant in the other order: expired timers fire before pings are heard",
        (
            ("engine/kernel.py", "    DELIVER = NORMAL\n", "    DELIVER = NORMAL + 1\n"),
            ("engine/kernel.py", "    TIMER = NORMAL + 1\n", "    TIMER = NORMAL\n"),
        ),
        (
            f"{SCIENCE}::test_size_estimation_converges_below_n",
            f"{TRACES}::test_expiry_at_relay_instant_is_deferred_by_default",
        ),
    ),
    Mutant(
        "expiry_swapped",
        "the default expiry rule swapped: 'defer' fires mid-refractory, 'literal' defers",
        (("engine/agent.py", 'if rule == "defer":', 'if rule == "literal":'),),
        (
            f"{SCIENCE}::test_size_estimation_converges_below_n",
            f"{TRACES}::test_expiry_at_relay_instant_is_deferred_by_default",
        ),
    ),
    Mutant(
        "loss_twice",
        "loss applied twice: a ping survives with probability (1 - p_loss)^2",
        (
            (
                "engine/channel.py",
                "arr) < ploss).tolist()",
                "arr) < 1.0 - (1.0 - ploss) ** 2).tolist()",
            ),
        ),
        (f"{PROPS}::test_loss_rate_matches_p_loss",),
    ),
    Mutant(
        "loss_reverse_direction",
        "per-link loss of a directed link read from the reverse link",
        (
            (
                "engine/links.py",
                "val = d.get(attr, default)",
                "val = (graph.adj[u].get(v, d) if attr == 'p_loss' else d).get(attr, default)",
            ),
        ),
        (f"{INPUTS}::test_directed_link_loss_applies_to_its_own_direction",),
    ),
    Mutant(
        "delay_plus_one",
        "the delay off by one on the channel's general path (lossy links, per-edge or random delays)",
        (
            (
                "engine/channel.py",
                "            arrival = now + d\n",
                "            arrival = now + d + 1\n",
            ),
        ),
        (
            f"{TRACES}::test_pair_with_delay_two",
            f"{PROPS}::test_every_hear_follows_a_neighbours_broadcast_by_the_link_delay",
        ),
    ),
    Mutant(
        "wave_tag_last_ping",
        "the wave tag of a relay taken from the last ping heard instead of the first",
        (("engine/agent.py", "first = raw[0]", "first = raw[-1]"),),
        (f"{TRACES}::test_relay_joins_the_wave_of_the_first_ping_in_sender_order",),
    ),
    Mutant(
        "leader_keeps_timer",
        "leader election: Relay does not deactivate the timer",
        (
            (
                "primitives/leader_election.py",
                "        agent.deactivate_timer()\n        self.leave(agent)",
                "        self.leave(agent)",
            ),
        ),
        (f"{SCIENCE}::test_leader_election_ends_with_one_candidate",),
    ),
    Mutant(
        "leader_initiates_once",
        "leader election: a candidate that initiates draws no new timer",
        (
            (
                "primitives/leader_election.py",
                '        """A candidate broadcasts and draws its next timer."""\n        agent.random_timer()',
                '        """A candidate broadcasts and draws its next timer."""',
            ),
        ),
        (f"{SCIENCE}::test_leader_election_ends_with_one_candidate",),
    ),
    Mutant(
        "size_counts_own_wave",
        "size estimation: an agent counts its own waves too",
        (
            (
                "primitives/size_estimation.py",
                "        m.started = True\n        m.count = 0",
                "        m.started = True\n        m.count = 1",
            ),
        ),
        (
            f"{SIZE}::test_size_estimate_without_collisions_is_n_minus_one",
            f"{SCIENCE}::test_size_estimation_converges_below_n",
        ),
    ),
    Mutant(
        "sync_no_relay_reset",
        "synchronisation: Relay does not reset the timer",
        (
            (
                "primitives/synchronization.py",
                '        """Reset the timer to ``tp_max``: the agent joins the wave\'s phase."""\n        agent.set_timer(agent.params.tp_max)',
                '        """Reset the timer to ``tp_max``: the agent joins the wave\'s phase."""',
            ),
        ),
        (f"{SCIENCE}::test_synchronisation_reaches_and_keeps_sync",),
    ),
    Mutant(
        "sync_initiate_random",
        "synchronisation: Initiate draws a random timer instead of tp_max",
        (
            (
                "primitives/synchronization.py",
                '        """Broadcast and wait a full period ``tp_max``."""\n        agent.set_timer(agent.params.tp_max)',
                '        """Broadcast and wait a full period ``tp_max``."""\n        agent.random_timer()',
            ),
        ),
        (f"{SCIENCE}::test_synchronisation_reaches_and_keeps_sync",),
    ),
    Mutant(
        "aggregation_no_relay_reset",
        "aggregation: Relay does not reset the timer to tp_max (stimulated agents keep their timer)",
        (
            (
                "primitives/aggregation.py",
                "        if self.stimulated(agent):\n            agent.set_timer(agent.params.tp_max)\n        else:\n            agent.deactivate_timer()\n\n    def sample",
                "        if not self.stimulated(agent):\n            agent.deactivate_timer()\n\n    def sample",
            ),
        ),
        (f"{LOCO}::test_fig11_aggregation_r_rms_falls",),
    ),
    Mutant(
        "bearing_not_turned",
        "direction of arrival is the ping's direction of travel (sender to receiver), not turned 180 degrees to point at the sender",
        (
            (
                "engine/bearings.py",
                "b = math.atan2(sy - ry, sx - rx)",
                "b = math.atan2(ry - sy, rx - sx)",
            ),
        ),
        (
            f"{INPUTS}::test_bearing_points_from_receiver_to_sender",
            f"{STATIC}::test_swarm_center_figure7",
        ),
    ),
    Mutant(
        "center_arithmetic_mean",
        "swarm centre: directions averaged as plain numbers, wrong across the 180-degree cut",
        (
            (
                "primitives/swarm_center.py",
                "        self.sx += c\n        self.sy += s\n",
                "        self.sx += bearing\n        self.sy += s\n",
            ),
            (
                "primitives/swarm_center.py",
                "        return math.atan2(self.sy, self.sx)",
                "        return self.sx / max(self.n_pings, 1)",
            ),
        ),
        (
            f"{STATIC}::test_swarm_center_averages_across_the_180_degree_cut",
            f"{STATIC}::test_swarm_center_figure7",
        ),
    ),
    Mutant(
        "localize_all_initiate",
        "localise object: agents that do not sense the object broadcast too",
        (
            (
                "primitives/localize_object.py",
                "        if not self.senses(agent):\n            agent.go_silent()",
                "        pass",
            ),
        ),
        (
            f"{STATIC}::test_localize_object_only_sensing_agents_initiate",
            f"{STATIC}::test_localize_object_figure6",
        ),
    ),
    Mutant(
        "follow_step_in_relay",
        "locomotion: the default moves a relaying agent inside Relay, before its ping goes out",
        (
            (
                "primitives/locomotion.py",
                'self._late = self.opts["move_at"] == "broadcast"',
                'self._late = self.opts["move_at"] == "relay"',
            ),
        ),
        (
            f"{LOCO}::test_fig14_followers_stay_with_the_moving_leader",
            f"{MOBILE}::test_follower_steps_at_its_broadcast_or_in_its_relay_block",
        ),
    ),
    Mutant(
        "gas_steps_towards",
        "gas expansion: Relay steps towards the pings instead of away",
        (
            (
                "primitives/gas_expansion.py",
                "self.towards(agent, pings, sign=-1.0)",
                "self.towards(agent, pings)",
            ),
        ),
        (f"{LOCO}::test_fig15_gas_expansion_grows_and_stays_connected",),
    ),
    # -- seeds and sweeps ------------------------------------------------------------
    Mutant(
        "seed_replicate_shifted",
        "run seeds: the replicate index enters the SeedSequence shifted by one",
        (("experiment/sweep.py", "int(replicate))", "int(replicate) + 1)"),),
        (SEEDS, GOLDEN_QUICK),
    ),
    Mutant(
        "runs_replicate_shifted",
        "runs of an experiment: each run gets the seed of the next replicate",
        (
            (
                "experiment/spec.py",
                "seed=run_seed(self.root_seed, point.values, rep),",
                "seed=run_seed(self.root_seed, point.values, rep + 1),",
            ),
        ),
        (
            f"{SEEDS}::test_experiment_runs_get_the_seed_of_their_own_point_and_replicate",
            GOLDEN_QUICK,
        ),
    ),
    Mutant(
        "seed_point_hash_words",
        "run seeds: the point's hash read from its last 16 bytes instead of its first",
        (
            (
                "experiment/sweep.py",
                "canonical_json(dict(point)))[:16]",
                "canonical_json(dict(point)))[16:]",
            ),
        ),
        (SEEDS,),
    ),
    Mutant(
        "seed_float_not_canonical",
        "sweep points: an integral float hashed unlike the integer (10.0 and 10 get other seeds)",
        (
            (
                "experiment/sweep.py",
                "and value == int(value):",
                "and value == int(value) and False:",
            ),
        ),
        (f"{SEEDS}::test_integral_floats_in_a_point_hash_as_integers",),
    ),
    Mutant(
        "purpose_keys_shifted",
        "per-purpose keys spawned from 1001 + i instead of 1000 + i (every draw moves)",
        (("engine/rng.py", "1000 + i))", "1001 + i))"),),
        (f"{SEEDS}::test_purpose_keys_follow_the_documented_spawn_keys", GOLDEN_QUICK),
    ),
    # -- statistics and intervals -----------------------------------------------------
    Mutant(
        "bootstrap_90_at_95",
        "bootstrap interval: percentiles 5 and 95 (a 90 % interval) at a stated 95 %",
        (("analysis/outcomes.py", "alpha = (1.0 - level) / 2.0", "alpha = 1.0 - level"),),
        (f"{COVERAGE}::test_summarize_interval_covers_the_mean_at_its_level",),
    ),
    Mutant(
        "t_interval_one_sided_quantile",
        "t interval: the one-sided quantile t(level) (a 90 % interval at a stated 95 %)",
        (
            (
                "analysis/summaries.py",
                "sps.t.ppf(0.5 + level / 2.0, n - 1)",
                "sps.t.ppf(level, n - 1)",
            ),
        ),
        (f"{COVERAGE}::test_summarize_interval_covers_the_mean_at_its_level",),
    ),
    Mutant(
        "welch_level_ignored",
        "Welch interval of compare: always at 95 %, whatever level is asked for",
        (
            (
                "analysis/significance.py",
                "test.confidence_interval(confidence_level=level)",
                "test.confidence_interval()",
            ),
        ),
        (f"{COVERAGE}::test_welch_interval_covers_the_difference_at_its_level",),
    ),
    Mutant(
        "wilson_one_sided_z",
        "Wilson interval: z of the one-sided level (a 90 % interval at a stated 95 %)",
        (
            (
                "analysis/outcomes.py",
                "z = float(sps.norm.ppf(0.5 + level / 2.0))",
                "z = float(sps.norm.ppf(level))",
            ),
        ),
        (f"{COVERAGE}::test_wilson_interval_exact_coverage_is_its_level",),
    ),
    # -- outcomes -------------------------------------------------------------------
    Mutant(
        "leader_found_with_several",
        "leader election: leader_found true whenever a candidate is left, several included",
        (
            (
                "primitives/leader_election.py",
                "if a.alive and a.mem]\n        found = len(left) == 1",
                "if a.alive and a.mem]\n        found = len(left) >= 1",
            ),
        ),
        (FLAGS,),
    ),
    Mutant(
        "leader_counts_failed",
        "leader election: failed agents still count as candidates",
        (
            (
                "primitives/leader_election.py",
                "left = [a.label for a in sim.agents if a.alive and a.mem]",
                "left = [a.label for a in sim.agents if a.mem]",
            ),
        ),
        (FLAGS,),
    ),
    Mutant(
        "vector_leader_found_with_several",
        "leader election, vector form: leader_found true with several candidates left",
        (
            (
                "primitives/leader_election.py",
                "self.candidate).tolist()]\n        found = len(left) == 1",
                "self.candidate).tolist()]\n        found = len(left) >= 1",
            ),
        ),
        (FLAGS,),
    ),
    Mutant(
        "synced_strictly_below",
        "synchronisation: a phase spread equal to the threshold does not count as synced",
        (
            (
                "primitives/synchronization.py",
                's["value"] <= self.threshold + 1e-12',
                's["value"] < self.threshold',
            ),
        ),
        (FLAGS,),
    ),
    # -- derived defaults -----------------------------------------------------------
    Mutant(
        "sync_threshold_without_plus_one",
        "synchronisation: default threshold 2 pi D / tp_max instead of 2 pi (D + 1) / tp_max",
        (
            (
                "primitives/synchronization.py",
                "(hop_diameter(sim.graph) + 1)",
                "hop_diameter(sim.graph)",
            ),
        ),
        (DEFAULTS,),
    ),
    Mutant(
        "locomotion_step_third",
        "locomotion: default step r / 3 instead of r / 6",
        (("primitives/locomotion.py", "else self.r / 6.0", "else self.r / 3.0"),),
        (DEFAULTS,),
    ),
    Mutant(
        "sampling_default_fifth",
        "default sampling interval tp_max // 5 instead of tp_max // 10",
        (("engine/result.py", "return max(1, tp_max // 10)", "return max(1, tp_max // 5)"),),
        (DEFAULTS,),
    ),
    Mutant(
        "leader_speed_from_range",
        "follow the leader: default speed r / tp_max instead of step / tp_max",
        (
            (
                "primitives/follow_leader.py",
                "self.step / sim.params.tp_max",
                "self.r / sim.params.tp_max",
            ),
        ),
        (DEFAULTS,),
    ),
    # -- link models and the channel's random processes -------------------------------
    Mutant(
        "ge_chain_per_receiver",
        "Gilbert-Elliott: one chain per receiver instead of one per directed link",
        (("engine/bursts.py", "link = sender * n + r", "link = r"),),
        (f"{LINKS}::test_gilbert_elliott_chains_are_per_link_not_per_receiver_or_sender",),
    ),
    Mutant(
        "ge_transitions_swapped",
        "Gilbert-Elliott: stationary share of bad steps from the swapped transition probabilities",
        (
            (
                "engine/channel_spec.py",
                "return self.p_good_bad / (self.p_good_bad + self.p_bad_good)",
                "return self.p_bad_good / (self.p_good_bad + self.p_bad_good)",
            ),
        ),
        (LINKS, GE_TESTS),
    ),
    Mutant(
        "ge_starts_good",
        "Gilbert-Elliott: a link's chain starts in the good state, not the stationary distribution",
        (("engine/bursts.py", "bad = uniform(key, sender, r) < pi_bad", "bad = False"),),
        (f"{LINKS}::test_gilbert_elliott_loss_is_stationary_from_the_first_ping",),
    ),
    Mutant(
        "ge_k_step_from_other_state",
        "Gilbert-Elliott: the k-step transition read from the other state",
        (
            (
                "engine/channel_spec.py",
                "return pb + (1.0 - pb) * lk if bad else pb * (1.0 - lk)",
                "return pb * (1.0 - lk) if bad else pb + (1.0 - pb) * lk",
            ),
        ),
        (LINKS,),
    ),
    Mutant(
        "loss_per_broadcast",
        "Bernoulli loss drawn once per broadcast: every link of a sender lost together",
        (
            (
                "engine/channel.py",
                "(sender, tkey), arr) < ploss).tolist()",
                "(sender, tkey), arr * 0) < ploss).tolist()",
            ),
        ),
        (f"{LINKS}::test_bernoulli_losses_are_independent_across_links_and_time",),
    ),
    Mutant(
        "delay_per_link",
        "random delays drawn once per link, not per ping",
        (
            (
                "engine/channel.py",
                "keyed.uniform_array(keys.delay, (sender, tkey), arr)",
                "keyed.uniform_array(keys.delay, (sender, 0), arr)",
            ),
        ),
        (f"{LINKS}::test_random_delays_have_their_distribution_per_ping_and_link",),
    ),
    Mutant(
        "noise_per_receiver",
        "angular noise keyed by receiver and time only: every sender heard then gets one error",
        (
            (
                "engine/bearings.py",
                "keyed.normal(self.noise_key, receiver, sender, keyed.time_key(now))",
                "keyed.normal(self.noise_key, receiver, keyed.time_key(now))",
            ),
        ),
        (f"{LINKS}::test_angular_noise_and_sectors_per_receiver_sender_and_time",),
    ),
    Mutant(
        "fault_rates_swapped",
        "faults: an alive agent's lifetime drawn with join_rate, a failed one's wait with fail_rate",
        (
            (
                "engine/faults.py",
                "rate = self.faults.fail_rate if agent.alive else self.faults.join_rate",
                "rate = self.faults.join_rate if agent.alive else self.faults.fail_rate",
            ),
        ),
        (f"{LINKS}::test_fault_lifetimes_are_geometric_with_mean_one_over_the_rate",),
    ),
    Mutant(
        "timer_high_exclusive",
        "timer draws: uniform in 1..tp_max - 1 (the upper end left out)",
        (
            (
                "engine/agent.py",
                "return low + int(self.uniform() * (high - low + 1))",
                "return low + int(self.uniform() * (high - low))",
            ),
        ),
        (f"{TIMERS}::test_timer_draws_are_uniform_on_one_to_tp_max",),
    ),
    Mutant(
        "timer_key_without_agent",
        "timer draws keyed by the draw counter only: every agent draws the same timers",
        (
            (
                "engine/agent.py",
                "keyed.uniform(self.sim.keys.timer, self.index, self._draws)",
                "keyed.uniform(self.sim.keys.timer, self._draws)",
            ),
        ),
        (f"{TIMERS}::test_timer_draws_are_independent_across_agents_and_draws",),
    ),
    # -- the vector engine against the model's rules ----------------------------------
    Mutant(
        "vector_refractory_short",
        "vector engine: refractory one step shorter than t_ref after a broadcast",
        (
            (
                "engine/vector/phases.py",
                "self.busy[b] = t + self.params.t_ref\n        self._count_broadcasts(b)\n        nbrs",
                "self.busy[b] = t + self.params.t_ref - 1\n        self._count_broadcasts(b)\n        nbrs",
            ),
            (
                "engine/vector/phases.py",
                "self.busy[b] = t + self.params.t_ref\n        self._count_broadcasts(b)\n\n",
                "self.busy[b] = t + self.params.t_ref - 1\n        self._count_broadcasts(b)\n\n",
            ),
        ),
        (VSEM,),
    ),
    Mutant(
        "vector_refractory_long",
        "vector engine: refractory one step longer than t_ref after a broadcast",
        (
            (
                "engine/vector/phases.py",
                "self.busy[b] = t + self.params.t_ref\n        self._count_broadcasts(b)\n        nbrs",
                "self.busy[b] = t + self.params.t_ref + 1\n        self._count_broadcasts(b)\n        nbrs",
            ),
            (
                "engine/vector/phases.py",
                "self.busy[b] = t + self.params.t_ref\n        self._count_broadcasts(b)\n\n",
                "self.busy[b] = t + self.params.t_ref + 1\n        self._count_broadcasts(b)\n\n",
            ),
        ),
        (VSEM,),
    ),
    Mutant(
        "vector_loss_per_broadcast",
        "vector engine: one loss draw per broadcast, every receiver of it loses the ping together",
        (
            (
                "engine/vector/phases.py",
                "keyed.uniform_arrays(self.keys.loss, snd, keyed.time_key(t), recv)",
                "keyed.uniform_arrays(self.keys.loss, snd, keyed.time_key(t), recv * 0)",
            ),
        ),
        (f"{VSEM}::test_vector_losses_are_independent_pings_at_p_loss",),
    ),
    Mutant(
        "vector_timer_high_exclusive",
        "vector engine: timer draws uniform in 1..tp_max - 1",
        (
            (
                "engine/vector/core.py",
                "np.floor(self.uniform(agents) * (high - low + 1))",
                "np.floor(self.uniform(agents) * (high - low))",
            ),
        ),
        (f"{TIMERS}::test_timer_draws_are_uniform_on_one_to_tp_max",),
    ),
    # -- the radio ------------------------------------------------------------------
    Mutant(
        "capture_strictly_above",
        "radio: a sender captures only when it exceeds the others by more than capture_db",
        (
            (
                "engine/radio.py",
                "if best - second >= self.spec.capture_db:",
                "if best - second > self.spec.capture_db:",
            ),
        ),
        (f"{RADIO}::test_capture_needs_the_3_db_margin",),
    ),
    Mutant(
        "superpose_keeps_first_bearing",
        "radio: an uncaptured superposed ping keeps its first sender's bearing",
        (
            (
                "engine/radio.py",
                "captor = (first[0], first[1], None, None, first[4], first[5])",
                "captor = first",
            ),
        ),
        (RADIO,),
    ),
    Mutant(
        "overlap_closed_interval",
        "radio: back-to-back pings (arrival at the other's end) counted as overlapping",
        (("engine/radio.py", "joined = now < self._end[r]", "joined = now <= self._end[r]"),),
        (f"{RADIO}::test_back_to_back_pings_are_not_concurrent",),
    ),
    Mutant(
        "half_duplex_ignored",
        "radio: an agent hears while it transmits",
        (("engine/radio.py", "        if self.spec.half_duplex:\n", "        if False:\n"),),
        (RADIO,),
    ),
)


def apply(mutant: Mutant, package: Path) -> None:
    """Apply ``mutant``'s patches to the package copy at ``package``.

    Raises ``SystemExit`` if a search text does not occur exactly once (after the
    earlier patches of the same mutant).
    """
    for rel, search, replace in mutant.patches:
        path = package / rel
        text = path.read_text(encoding="utf-8")
        count = text.count(search)
        if count != 1:
            raise SystemExit(
                f"mutant {mutant.name}: search text occurs {count} times in wospp_des/{rel} "
                f"(must be exactly once):\n{search}"
            )
        path.write_text(text.replace(search, replace), encoding="utf-8")


def _env(scratch: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(scratch)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))


def run_tests(scratch: Path, tests: tuple[str, ...]) -> tuple[int, str]:
    """Run ``tests`` against the package copy in ``scratch``; (pytest status, output)."""
    env = _env(scratch)
    probe = subprocess.run(
        [sys.executable, "-c", "import wospp_des; print(wospp_des.__file__)"],
        cwd=scratch,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if not probe.stdout.strip().startswith(str(scratch)):
        return -1, f"the scratch copy is not the one imported:\n{probe.stdout}{probe.stderr}"
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider"]
    cmd += ["--rootdir", str(ROOT), "-c", str(ROOT / "pyproject.toml")]
    cmd += [str(ROOT / t) for t in tests]
    try:
        done = subprocess.run(
            cmd,
            cwd=scratch,
            env=env,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            check=False,
            preexec_fn=_limit_memory,
        )
    except subprocess.TimeoutExpired:
        return -2, f"timed out after {TIMEOUT_S} s"
    return done.returncode, done.stdout + done.stderr


def first_failure(output: str, cwd: Path) -> str:
    """The node id (relative to the repository) of the first failed test in pytest's summary."""
    m = re.search(r"^(?:FAILED|ERROR) (\S+)", output, flags=re.MULTILINE)
    if m is None:
        return "?"
    path, sep, rest = m.group(1).partition("::")
    full = Path(os.path.normpath(cwd / path))
    if full.is_relative_to(ROOT):
        path = full.relative_to(ROOT).as_posix()
    return path + sep + rest


def scratch_copy(base: Path, name: str) -> Path:
    """A fresh copy of the package under ``base/name`` (caches left out)."""
    dest = base / name
    shutil.copytree(PACKAGE, dest / "wospp_des", ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def check_mutant(mutant: Mutant, base: Path) -> tuple[str, bool, str]:
    """Run one mutant; (line to print, harness error?, pytest output)."""
    t0 = time.monotonic()
    scratch = scratch_copy(base, mutant.name)
    apply(mutant, scratch / "wospp_des")
    status, out = run_tests(scratch, mutant.tests)
    took = f"({time.monotonic() - t0:.0f} s)"
    if status == 1:
        return f"KILLED {mutant.name} by {first_failure(out, scratch)} {took}", False, out
    if status == 0:
        return f"SURVIVED {mutant.name} {took}", False, out
    return f"ERROR {mutant.name} (pytest status {status}) {took}", True, out


def baseline(base: Path, mutants: list[Mutant]) -> tuple[bool, str]:
    """Every listed test passes on the unmutated package; (ok, pytest output)."""
    tests = tuple(dict.fromkeys(t for m in mutants for t in m.tests))
    status, out = run_tests(scratch_copy(base, "_baseline"), tests)
    return status == 0, out


def main(argv: list[str] | None = None) -> int:
    """Run the mutants; 0 if all were killed, 1 if one survived, 2 on a harness error."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--list", action="store_true", help="list the mutants and exit")
    p.add_argument("--only", action="append", metavar="NAME", help="run only this mutant")
    p.add_argument("-j", "--jobs", type=int, default=2, help="mutants run in parallel (2)")
    p.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    p.add_argument("-v", "--verbose", action="store_true", help="show pytest's output")
    args = p.parse_args(argv)
    if args.list:
        for m in MUTANTS:
            print(f"{m.name}: {m.what}")
        return 0
    chosen = list(MUTANTS)
    if args.only:
        known = {m.name for m in MUTANTS}
        unknown = [n for n in args.only if n not in known]
        if unknown:
            p.error(f"unknown mutant(s): {', '.join(unknown)}")
        chosen = [m for m in MUTANTS if m.name in args.only]
    # a patch that no longer applies fails before any test runs
    with tempfile.TemporaryDirectory(prefix="wospp-mutants-") as tmp:
        base = Path(tmp)
        for m in chosen:
            apply(m, scratch_copy(base, "_check_" + m.name) / "wospp_des")
        t0 = time.monotonic()
        if not args.no_baseline:
            ok, out = baseline(base, chosen)
            if not ok:
                print(out)
                print("ERROR: a listed test fails on the unmutated package", file=sys.stderr)
                return 2
            print(f"baseline: every listed test passes unmutated ({time.monotonic() - t0:.0f} s)")
        survived = errors = 0
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            for line, error, out in pool.map(lambda m: check_mutant(m, base), chosen):
                print(line, flush=True)
                if args.verbose or error:
                    print(out)
                survived += line.startswith("SURVIVED")
                errors += error
        print(
            f"{len(chosen)} mutants: {len(chosen) - survived - errors} killed, {survived} "
            f"survived, {errors} errors in {time.monotonic() - t0:.0f} s"
        )
    if errors:
        return 2
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
