"""Baseline action conversions and the policy helpers, without running episodes.

The conversions are checked against the env itself: the action a baseline returns,
fed through :meth:`TransportCore.target_rates` (and, in the payload frame, the
composition ``ω_n = ω_d + R_d ω_rel`` of the env's rate filter), must realise the
part of the intended world ω_n that moves each cable (⊥ n).
"""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents import (
    BASELINES,
    FixedFrame,
    GreedyTension,
    Policy,
    ShrinkBloom,
    ZeroWorld,
    baselines_for,
    gym_action,
    make_baseline,
    observations_from_gym,
    observations_from_parallel,
    parallel_actions,
    rates_to_actions,
)
from rcdpr_agents.baselines import default_lead
from rcdpr_env.core.geometry import E3, exp_so3, normalize
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import FormationScene, formation_radius
from rcdpr_env.envs.spaces import agent_name
from rcdpr_env.sim.references import PayloadReference

M = 8


class _FixedReference:
    """A payload reference frozen at one rotated, spinning pose (a test stub)."""

    def __init__(self, rotation: np.ndarray, omega: np.ndarray) -> None:
        self.ref = PayloadReference(
            np.array([0.0, 0.0, 1.0]), rotation, np.r_[0.0, 0.0, 0.0, omega], np.zeros(6)
        )

    def reset(self) -> None:
        """Stateless."""

    def sample(self, t: float) -> PayloadReference:
        """The same reference at every time."""
        return self.ref


@pytest.fixture(scope="module", params=["payload", "world"])
def core(request: pytest.FixtureRequest) -> TransportCore:
    """A balance core in either action frame, reset once."""
    c = TransportCore("balance", action_frame=request.param)
    c.reset(np.random.default_rng(0))
    return c


def _randomise(core: TransportCore, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random upward cable directions and a random rotated, spinning payload reference."""
    n = normalize(rng.normal(size=(M, 3)) + np.array([0.0, 0.0, 1.5]))
    core.loop.n_ref = n
    R = exp_so3(rng.normal(scale=0.4, size=3))
    omega = rng.normal(scale=0.15, size=3)
    core.loop.reference = _FixedReference(R, omega)
    return R, omega


def _realised(core: TransportCore, actions: np.ndarray, R: np.ndarray, omega: np.ndarray):
    """World ω_n the env makes of ``actions`` (its part ⊥ n is what moves the cables)."""
    assert np.abs(actions).max() < 1.0, "the check needs unclipped actions"
    target = core.actions.target_rates(core.frame_directions(), core.validate(actions))
    if core.task.action_frame == "payload":
        return omega + target @ R.T
    return target


def _perp(omega: np.ndarray, n: np.ndarray) -> np.ndarray:
    return omega - np.sum(omega * n, axis=1, keepdims=True) * n


@pytest.mark.parametrize("trial", range(5))
def test_conversions_realise_the_intended_rates(core: TransportCore, trial: int) -> None:
    """ZeroWorld, FixedFrame and ShrinkBloom (both of its frames) to 1e-9 rad/s."""
    rng = np.random.default_rng(100 + trial)
    R, omega = _randomise(core, rng)
    n = core.loop.n_ref
    obs = np.zeros((M, core.obs_dim), dtype=np.float32)
    alpha = float(rng.uniform(-0.3, 0.3))
    window = [(-10.0, 10.0, alpha)]
    cases = [
        (ZeroWorld(lead=0.0), np.zeros((M, 3))),
        (FixedFrame(lead=0.0), np.tile(omega, (M, 1))),
        (ShrinkBloom(window, frame="world", lead=0.0), alpha * np.cross(n, E3)),
        (ShrinkBloom(window, frame="payload", lead=0.0), omega + alpha * np.cross(n, R[:, 2])),
    ]
    for policy, intended in cases:
        policy.reset(core, None)
        actions = policy.act(obs, core)
        assert actions.shape == (M, 2)
        got = _realised(core, actions, R, omega)
        np.testing.assert_allclose(_perp(got, n), _perp(intended, n), atol=1e-9, rtol=0)


def test_rates_to_actions_clips_and_scales(core: TransportCore) -> None:
    """A rate of k · max_rate along u gives action (k, 0); beyond max_rate it clips."""
    rng = np.random.default_rng(7)
    R, omega = _randomise(core, rng)
    n_a = core.loop.n_ref @ R if core.task.action_frame == "payload" else core.loop.n_ref
    from rcdpr_env.core.geometry import tangent_basis

    u, _ = tangent_basis(n_a)
    rate = core.task.max_rate
    for k in (0.5, 3.0):
        omega_rel = k * rate * np.cross(n_a, u)  # ṅ = ω × n = k·max_rate·u
        omega_n = omega_rel @ R.T + omega if core.task.action_frame == "payload" else omega_rel
        a = rates_to_actions(core, omega_n)
        np.testing.assert_allclose(a[:, 0], min(k, 1.0), atol=1e-12)
        np.testing.assert_allclose(a[:, 1], 0.0, atol=1e-12)
        raw = rates_to_actions(core, omega_n, clip=False)
        np.testing.assert_allclose(raw[:, 0], k, atol=1e-12)


def test_zero_world_and_fixed_frame_are_zero_in_their_own_frame() -> None:
    """The zero action is eq. (29) in the payload frame and ω_n = 0 in the world frame."""
    payload = TransportCore("balance")
    payload.reset(np.random.default_rng(1))
    world = TransportCore("gap")
    world.reset(np.random.default_rng(1))
    obs = np.zeros((M, payload.obs_dim), dtype=np.float32)
    for _ in range(30):  # into the moving part of the reference
        payload.step(np.zeros((M, 2)))
    for policy, c in ((FixedFrame(), payload), (ZeroWorld(), world)):
        policy.reset(c, 0)
        assert np.array_equal(policy.act(obs, c), np.zeros((M, 2)))
    zero = ZeroWorld()
    zero.reset(payload, 0)
    assert np.abs(zero.act(obs, payload)).max() > 1e-3  # must cancel the payload's rotation


def test_shrink_bloom_schedule_and_radius_feedback() -> None:
    """α follows its windows (with ramps), and the closed loop shrinks a too-wide team."""
    sb = ShrinkBloom([(1.0, 4.0, 0.2), (6.0, 9.0, -0.1)], ramp=1.0)
    assert sb.alpha(0.5) == 0.0 and sb.alpha(5.0) == 0.0
    assert sb.alpha(2.5) == pytest.approx(0.2) and sb.alpha(7.5) == pytest.approx(-0.1)
    assert 0.0 < sb.alpha(1.5) < 0.2
    steps = ShrinkBloom([(0.0, 4.0, 0.2)])
    assert steps.alpha(0.0) == 0.2 and steps.alpha(4.0) == 0.0
    with pytest.raises(ValueError):
        ShrinkBloom([(0.0, 1.0, 0.1)], ramp=1.0)
    with pytest.raises(ValueError):
        make_baseline("shrink-bloom", "nope")
    core = TransportCore("formation")
    core.reset(np.random.default_rng(2))  # radius 1.04 m, targets within [0.65, 1.0] m
    fb = make_baseline("shrink-bloom", "formation")
    fb.reset(core, 2)
    target = core.scene.target_radius(0.0)
    gain = FormationScene.baseline_options["shrink-bloom"]["radius_gain"]
    assert fb.alpha(0.0, core) == pytest.approx(min(0.4, gain * (core.scene.rest_radius - target)))
    assert fb.alpha(0.0, core) > 0.0


def test_radius_feedback_reads_the_present_target_not_the_lead_ahead_one() -> None:
    """Just before a target jump, α (asked ``lead`` ahead, as :meth:`ShrinkBloom.act`
    does) is the feedback on the target the agents observe now: no preview of the jump."""
    core = TransportCore("formation")
    obs, _ = core.reset(np.random.default_rng(4))
    fb = make_baseline("shrink-bloom", "formation")
    fb.reset(core, 4)
    lead, jump = default_lead(core), core.scene.goal.change_every
    while core.loop.sim.time < jump - lead / 2:
        obs = core.step(fb.act(obs, core)).observations
    now = core.loop.sim.time
    assert now < jump and core.scene.target_radius(now) != core.scene.target_radius(now + lead)
    out = core.last
    r = formation_radius(out.payload.position, out.drones.position)
    limit = fb.max_alpha
    expected = np.clip(fb.radius_gain * (r - core.scene.target_radius(now)), -limit, limit)
    preview = np.clip(fb.radius_gain * (r - core.scene.target_radius(now + lead)), -limit, limit)
    assert abs(expected - preview) > 0.01  # so reading ahead would be caught
    assert fb.alpha(now + lead, core) == pytest.approx(expected, abs=1e-12)


def test_make_baseline_names() -> None:
    """Every listed name builds a Policy on the tasks it runs on (radius-feedback: not on
    gap, whose goal has no radius; fault-bloom only on drone_fault, the one task with a
    health broadcast) and is refused by name elsewhere; unknown names fail with the list."""
    for task in ("balance", "formation", "gap", "drone_fault"):
        for name in baselines_for(task):
            assert isinstance(make_baseline(name, task), Policy)
    assert baselines_for("gap") == tuple(
        b for b in BASELINES if b not in ("radius-feedback", "fault-bloom")
    )
    assert "fault-bloom" in baselines_for("drone_fault")
    with pytest.raises(ValueError, match=r"fault-bloom.*'balance'"):
        make_baseline("fault-bloom", "balance")
    with pytest.raises(ValueError, match=r"radius-feedback.*'gap'"):
        make_baseline("radius-feedback", "gap")
    assert isinstance(make_baseline("greedy", "balance"), GreedyTension)
    with pytest.raises(ValueError, match="fixed-frame"):
        make_baseline("random", "balance")


def test_api_helpers_round_trip() -> None:
    """Flat Gymnasium and dict PettingZoo forms map row i to drone i and back."""
    actions = np.arange(2 * M, dtype=float).reshape(M, 2) / (2 * M)
    flat = gym_action(actions)
    assert flat.shape == (2 * M,) and flat.dtype == np.float32
    np.testing.assert_array_equal(flat[2 * 3 : 2 * 3 + 2], actions[3].astype(np.float32))
    agents = [agent_name(i) for i in range(M)]
    d = parallel_actions(actions, agents)
    assert list(d) == agents
    np.testing.assert_array_equal(d["drone_5"], actions[5].astype(np.float32))
    with pytest.raises(ValueError):
        parallel_actions(actions[:3], agents)
    obs = np.arange(M * 36, dtype=np.float32).reshape(M, 36)
    np.testing.assert_array_equal(observations_from_gym(obs.reshape(-1), M), obs)
    with pytest.raises(ValueError):
        observations_from_gym(np.zeros(7), M)
    obs_dict = {name: obs[i] for i, name in enumerate(agents)}
    np.testing.assert_array_equal(observations_from_parallel(obs_dict, agents), obs)
