"""The paper's Sec. VI claims about its internal motions, as closed-loop assertions.

Drift is measured on the *measured* cables (drone minus attachment) and, for the
payload frame, the *measured* payload attitude, so it includes the tracking error of
the drones (about 0.1–0.3°) on top of what the strategy itself does.
"""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_agents import (
    FixedFrame,
    ZeroWorld,
    baselines_for,
    make_baseline,
    run_episode,
)
from rcdpr_agents.base import EpisodeStats, Policy
from rcdpr_env.envs.core import TransportCore

pytestmark = pytest.mark.slow


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Largest angle between matching rows of two (m, 3) unit-vector arrays."""
    return float(np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0))).max())


def _drift(task: str, policy: Policy, seed: int) -> tuple[EpisodeStats, float, float]:
    """An episode and the largest drift (°) of the cables from their first-step directions,
    in the world frame and in the measured payload frame."""
    first: list[np.ndarray] = []
    worst = np.zeros(2)

    def track(core: TransportCore, actions: np.ndarray, out) -> None:
        last = core.last
        n, R = last.cable_dirs, last.payload.rotation
        if not first:
            first.extend([n.copy(), n @ R])
        worst[:] = np.maximum(worst, [_angle_deg(n, first[0]), _angle_deg(n @ R, first[1])])

    stats = run_episode(TransportCore(task), policy, seed, on_step=track)
    return stats, float(worst[0]), float(worst[1])


@pytest.mark.parametrize("seed", [0, 1])
def test_fixed_frame_keeps_cables_fixed_in_the_payload_frame(seed: int) -> None:
    """Eq. (29) on ``balance``: < 1° in the payload frame (observed 0.15°), while the
    payload's rotation turns them by > 5° in the world frame (observed 15–18°)."""
    stats, world, payload = _drift("balance", FixedFrame(), seed)
    assert stats.steps == 400 and stats.termination_reason is None
    assert payload < 1.0
    assert world > 5.0


def test_zero_world_keeps_cables_fixed_in_the_world_frame() -> None:
    """ω_n = 0 on ``formation`` (payload rotation up to 4/4/6°): < 1° in the world frame.

    The env's payload-frame actions pass through a 2nd-order filter (τ = 0.15 s) and a
    zero-order hold, so cancelling the payload's ω_d lags by about 2τ + Δt/2 = 0.325 s:
    without compensation (``lead=0``) the cables drift 1.2–1.4° (observed). Reading the
    reference that much ahead leaves 0.3–0.7° (observed), of which about 0.3° is the
    drones' own tracking error, hence the 1° bound; the lead must at least reduce the
    drift by a third. The payload frame drift (observed 5–6°) shows the payload turned.
    """
    stats, world, payload = _drift("formation", ZeroWorld(), 0)
    assert stats.steps == 400 and stats.termination_reason is None
    assert world < 1.0
    assert payload > 3.0
    _, world_no_lead, _ = _drift("formation", ZeroWorld(lead=0.0), 0)
    assert world < 0.67 * world_no_lead


def test_shrink_bloom_passes_the_gap() -> None:
    """Eq. (30) on ``gap``: the schedule planned for the episode's window shrinks before
    the window, blooms after it, no wall contact. Seed 0 (half width 0.81 m): observed
    radius 1.04 m → 0.57 m at the window → 1.00 m at the end."""
    xs: list[float] = []
    core = TransportCore("gap")

    def track(c: TransportCore, actions: np.ndarray, out) -> None:
        xs.append(float(c.last.payload.position[0]))

    policy = make_baseline("shrink-bloom", "gap")
    stats = run_episode(core, policy, 0, record=True, on_step=track)
    assert stats.termination_reason is None and stats.steps == 400
    assert max(xs) > core.scene.window_x + 1.0
    t, r = stats.time, stats.formation_radius
    assert t is not None and r is not None
    (a0, a1, alpha), (b0, b1, beta) = policy.schedule
    assert alpha > 0 > beta
    r0 = r[0]
    crossing = t[np.argmax(np.array(xs) > core.scene.window_x)]
    assert a1 < crossing < b0
    before = r[(t > crossing - 1.0) & (t < crossing)]
    assert before.max() < r0 - 0.25  # shrunk before reaching the window
    assert np.all(np.diff(r[(t > a0) & (t < a1)]) < 1e-4)  # shrinking while α > 0
    assert r[-1] > r.min() + 0.3  # bloomed after it
    after = r[(t > b0 + 0.5) & (t < b1)]
    assert np.all(np.diff(after) > -1e-4)  # growing while α < 0


def test_shrink_bloom_on_balance_reshapes_while_the_payload_tracks() -> None:
    """Eq. (30) relative to the payload on ``balance``: the radius shrinks by > 0.1 m
    (observed 0.15 m) and comes back within 3 cm, the payload staying within 5 cm of
    its reference (observed mean 0.5 mm)."""
    worst = [0.0]

    def track(c: TransportCore, actions: np.ndarray, out) -> None:
        worst[0] = max(worst[0], out.info["payload_pos_err"])

    stats = run_episode(
        TransportCore("balance"),
        make_baseline("shrink-bloom", "balance"),
        0,
        record=True,
        on_step=track,
    )
    assert stats.steps == 400 and stats.termination_reason is None
    r = stats.formation_radius
    assert r is not None
    assert r.min() < r[0] - 0.1
    assert abs(r[-1] - r[0]) < 0.03
    assert worst[0] < 0.05


@pytest.mark.parametrize(
    ("name", "task"),
    [(name, task) for task in ("balance", "formation", "gap") for name in baselines_for(task)],
)
def test_every_baseline_runs_whole_episodes(name: str, task: str) -> None:
    """400 steps or a reported termination, finite statistics, actions in [−1, 1]."""
    acts: list[np.ndarray] = []
    stats = run_episode(
        TransportCore(task),
        make_baseline(name, task),
        0,
        on_step=lambda c, a, out: acts.append(a),
    )
    assert stats.steps == 400 or stats.termination_reason is not None
    assert np.isfinite(
        [stats.total_reward, stats.tension_balance_cost, stats.mean_position_error]
    ).all()
    a = np.array(acts)
    assert a.shape == (stats.steps, 8, 2) and np.abs(a).max() <= 1.0
