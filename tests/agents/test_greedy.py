"""GreedyTension: it lowers the tension-balance cost, deterministically, at bounded cost."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents import FixedFrame, GreedyTension, ZeroWorld, run_episode
from rcdpr_agents.base import Policy
from rcdpr_env.core.kinematics import wrench_matrix
from rcdpr_env.core.tension import DualNewtonTensionSolver
from rcdpr_env.envs.core import TransportCore

SEEDS = (0, 1)
STEPS = 200


def _pooled_cost(policy: Policy) -> tuple[float, list[str | None]]:
    """Mean unweighted tension-balance cost over every step of the seeded episodes."""
    core = TransportCore("balance")
    total, steps, reasons = 0.0, 0, []
    for seed in SEEDS:
        stats = run_episode(core, policy, seed, max_steps=STEPS)
        total += stats.tension_balance_cost * stats.steps
        steps += stats.steps
        reasons.append(stats.termination_reason)
    return total / steps, reasons


@pytest.mark.slow
def test_greedy_lowers_the_tension_balance_cost() -> None:
    """Balance task, 2 seeds × 200 steps, mean cost: observed greedy 0.09–0.10 (0.076 on
    seeds 2–9), FixedFrame 0.285 (margin 0.18), ZeroWorld 0.367 (its cables fixed in the
    world lose the distribution within 1.5 s; margin 0.27). Asserted: lower by at least
    0.1 against each, and the greedy survives both episodes."""
    greedy, reasons = _pooled_cost(GreedyTension())
    fixed, _ = _pooled_cost(FixedFrame())
    zero, _ = _pooled_cost(ZeroWorld())
    assert reasons == [None, None]
    assert greedy < fixed - 0.1
    assert greedy < zero - 0.1


class _Replay:
    """Plays back recorded actions (to rerun an episode without the greedy)."""

    def __init__(self, actions: np.ndarray) -> None:
        self.actions, self.k = actions, 0

    def reset(self, core: TransportCore, seed: int | None) -> None:
        self.k = 0

    def act(self, observations: np.ndarray, core: TransportCore) -> np.ndarray:
        self.k += 1
        return self.actions[self.k - 1]


def test_greedy_is_deterministic_and_leaves_the_core_alone() -> None:
    """Same seed, same actions bit for bit (a fresh solve per candidate, no warm start);
    replaying its actions without it gives the same tensions bit for bit, so its
    predictions never touch the core's solver or state."""
    core = TransportCore("balance")
    runs = [run_episode(core, GreedyTension(), 5, max_steps=25, record=True) for _ in range(2)]
    a0, a1 = runs[0].actions, runs[1].actions
    assert a0 is not None and a1 is not None
    assert np.array_equal(a0, a1)
    assert np.abs(a0).max() > 0.1  # it did act
    replay = run_episode(core, _Replay(a0), 5, max_steps=25, record=True)
    assert runs[0].tension_cmd is not None and replay.tension_cmd is not None
    assert np.array_equal(replay.tension_cmd, runs[0].tension_cmd)


def test_greedy_solves_per_step_are_bounded() -> None:
    """At most ``iterations`` × (2m + 1 + line_search) = 63 solves per env step (m = 8)."""
    core = TransportCore("balance")
    policy = GreedyTension()
    count = [0]
    solve = policy._tensions

    def counted(A: np.ndarray, m: int) -> np.ndarray:
        count[0] += 1
        return solve(A, m)

    policy._tensions = counted  # type: ignore[method-assign]
    per_step: list[int] = []

    def tally(c: TransportCore, a: np.ndarray, out) -> None:
        per_step.append(count[0])
        count[0] = 0

    run_episode(core, policy, 0, max_steps=20, on_step=tally)
    assert max(per_step) <= 3 * (2 * 8 + 1 + 4)
    assert min(per_step) >= 2 * 8 + 1


def test_predicted_tensions_match_the_exact_distribution() -> None:
    """The stiff relaxed solve agrees with the exact dual Newton solver when feasible,
    and with zero rates over a short horizon it predicts the core's own tensions."""
    core = TransportCore("balance")
    core.reset(np.random.default_rng(4))
    for _ in range(20):
        out = core.step(np.zeros((8, 2)))
    policy = GreedyTension(horizon=1e-6)
    policy.reset(core, 4)
    policy._setup(core)
    n = policy._directions(np.zeros((1, 8, 2)))[0]
    np.testing.assert_allclose(n, core.loop.n_ref, atol=1e-6)
    A = policy._S @ wrench_matrix(n, policy._b).T
    exact = DualNewtonTensionSolver(8, 6, 0.1, 10.0).solve(A, policy._f)
    assert exact.feasible
    np.testing.assert_allclose(policy._tensions(A, 8), exact.tensions, atol=1e-3)
    # Reference geometry vs the measured one the core uses: the ill-conditioned ring
    # (σ_min ≈ 0.02) turns the 0.1–0.3° difference into tenths of a newton.
    np.testing.assert_allclose(exact.tensions, out.info["tension_cmd"], atol=0.5)


def test_batched_geometry_matches_the_core_functions() -> None:
    """The greedy's batched wrench maps and cable distances equal the core's, per candidate."""
    from rcdpr_agents.greedy import pair_segment_distances, wrench_matrix_batch
    from rcdpr_env.core.geometry import normalize, segment_distances

    rng = np.random.default_rng(0)
    start = rng.normal(size=(8, 3))
    end = start + rng.normal(size=(5, 8, 3))
    end[0, 1] = end[0, 0] + start[1] - start[0]  # a parallel pair
    pairs = np.triu_indices(8, 1)
    expected = np.array([segment_distances(start, e)[pairs] for e in end])
    np.testing.assert_allclose(pair_segment_distances(start, end, pairs), expected, atol=1e-12)
    n = normalize(rng.normal(size=(5, 8, 3)))
    b = rng.normal(size=(8, 3))
    expected_J = np.array([wrench_matrix(x, b) for x in n])
    np.testing.assert_array_equal(wrench_matrix_batch(n, b), expected_J)
