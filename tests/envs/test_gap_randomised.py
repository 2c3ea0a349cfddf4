"""The ``gap`` task draws its window and path per episode (``configs/tasks/gap.yaml``).

Checked here: the draws stay in their ranges and differ across seeds, a seed repeats
its episode bit for bit, the MuJoCo walls (and the rendered frame) follow the episode's
window, the goal vector, formation error and wall test use it, and the episode-planned
shrink/bloom baseline passes every drawn window while eq. (29) / the zero action
(cables held still in the world frame) hits a wall.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rcdpr_agents import FixedFrame, ZeroWorld, make_baseline, run_episode
from rcdpr_agents.base import Policy
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes import GAP_LOOKAHEAD, WALL_NAMES, GapPath
from rcdpr_env.envs.tasks import default_task_dict
from rcdpr_env.validation import ConfigError

M = 8
DRAWN = ("window_x", "window_y", "half_width", "speed", "height", "end_y")
GOAL_KEYS = ("window_x", "window_y", "half_width")


def _configured_range(key: str) -> tuple[float, float]:
    """``[low, high]`` of a drawn parameter as written in ``configs/tasks/gap.yaml``."""
    task = default_task_dict("gap")
    value = task["goal"][key] if key in GOAL_KEYS else task["reference"][key]
    low, high = value
    return float(low), float(high)


def _episode(core: TransportCore, seed: int) -> dict[str, float]:
    core.reset(np.random.default_rng(seed))
    return dict(core.scene.draw)


# ---------------------------------------------------------------------- draws
def test_draws_are_within_the_configured_ranges_and_differ_across_seeds() -> None:
    core = TransportCore("gap")
    draws = [_episode(core, seed) for seed in range(12)]
    for key in DRAWN:
        low, high = _configured_range(key)
        assert low < high, key  # the shipped config randomises every one of them
        values = np.array([d[key] for d in draws])
        assert np.all((values >= low) & (values <= high)), key
        assert len(set(values.tolist())) == len(values), key  # all seeds differ
    for d in draws:  # the fixed entries stay as configured
        assert (d["thickness"], d["x_start"], d["x_end"]) == (0.1, 0.0, 3.2)
    assert (core.scene.window_x, core.scene.window_y, core.scene.half_width) == (
        draws[-1]["window_x"],
        draws[-1]["window_y"],
        draws[-1]["half_width"],
    )


def test_the_window_is_always_narrower_than_the_resting_team() -> None:
    """The task's premise: the widest window is narrower than the resting half extent,
    with room for the largest lateral tracking error."""
    core = TransportCore("gap")
    core.reset(np.random.default_rng(0))
    drones = core.last.drones.position
    rest_half_extent = np.abs(drones[:, 1] - core.last.payload.position[1]).max()
    rest_half_extent += core.system.drone.radius
    assert _configured_range("half_width")[1] < rest_half_extent - 0.1


def test_same_seed_same_episode_bit_for_bit() -> None:
    a, b = TransportCore("gap"), TransportCore("gap")
    _episode(a, 5)  # b's history differs from a's
    traces = []
    for core in (a, b):
        obs, _ = core.reset(np.random.default_rng(7))
        rows = [obs]
        for _ in range(20):
            rows.append(core.step(np.full((M, 2), 0.3)).observations)
        ref = [core.loop.reference.sample(t) for t in np.linspace(0.0, 20.0, 41)]
        traces.append(
            (
                dict(core.scene.draw),
                np.array(rows),
                np.array([r.position for r in ref]),
                np.array([r.velocity for r in ref]),
            )
        )
    assert traces[0][0] == traces[1][0]
    for x, y in zip(traces[0][1:], traces[1][1:], strict=True):
        assert np.array_equal(x, y)
    assert _episode(a, 7) == traces[0][0]  # and again on the same core


def test_scalar_values_fix_the_episode() -> None:
    """Old configs (numbers, not pairs) keep working: every seed, the same straight path."""
    core = TransportCore(
        "gap",
        goal={"window_x": 0.0, "window_y": 0.0, "half_width": 0.85},
        reference={"speed": 0.5, "height": 0.0, "end_y": 0.0},
    )
    draws = [_episode(core, seed) for seed in range(3)]
    assert draws[0] == draws[1] == draws[2]
    assert draws[0]["half_width"] == 0.85 and draws[0]["window_x"] == 0.0
    ref = core.loop.reference
    y = [ref.sample(t).position[1:] for t in np.linspace(0.0, 20.0, 81)]
    np.testing.assert_array_equal(y, np.tile([0.0, 1.0], (81, 1)))
    assert isinstance(ref, GapPath) and ref.end_time == pytest.approx(1.0 + 12.0)


@pytest.mark.parametrize(
    ("overrides", "path"),
    [
        ({"goal": {"half_width": [0.9, 0.8]}}, "task.goal.half_width"),
        ({"goal": {"half_width": [0.1, 0.9]}}, "task.goal.half_width"),
        ({"goal": {"half_width": "wide"}}, "task.goal.half_width"),
        ({"goal": {"window_x": [0.3, -0.3]}}, "task.goal.window_x"),
        ({"reference": {"x_end": -1.0}}, "task.reference.x_end"),
        ({"goal": {"thickness": [0.1, 0.2]}}, "task.goal.thickness"),
        ({"goal": {"height": 1.0}}, "task.goal.height"),
        ({"reference": {"speed": [0.0, 0.5]}}, "task.reference.speed"),
        ({"reference": {"amplitude_pos": [0.1, 0.1, 0.1]}}, "task.reference.amplitude_pos"),
    ],
)
def test_bad_gap_ranges_raise_config_error(overrides: dict, path: str) -> None:
    with pytest.raises(ConfigError) as err:
        TransportCore("gap", **overrides)
    assert err.value.path == path


def test_window_at_the_start_of_the_path_still_gives_episodes() -> None:
    """Overriding the task's start 1.6 m before the window (``system_overrides`` apply
    after the task's own) puts the team inside it; the path is still valid and the episode
    ends at once."""
    core = TransportCore("gap", system_overrides=["initial_position=[0.0, 0.0, 1.0]"])
    stats = run_episode(core, ZeroWorld(), 0)
    assert stats.termination_reason == "wall_collision" and stats.steps == 1
    ref = core.loop.reference
    assert isinstance(ref, GapPath) and ref.t_straight >= ref.t0 + 1.0
    p = np.array([ref.sample(t).position for t in np.linspace(0.0, 20.0, 201)])
    assert np.isfinite(p).all()


# ---------------------------------------------------------------------- path
@pytest.mark.parametrize("seed", [0, 3])
def test_path_shifts_to_the_window_crosses_it_straight_and_drifts_after(seed: int) -> None:
    core = TransportCore("gap")
    d = _episode(core, seed)
    ref, scene, start = core.loop.reference, core.scene, core.loop.reference.sample(0.0)
    assert isinstance(ref, GapPath)
    np.testing.assert_array_equal(start.position, [-1.6, 0.0, 1.0])
    # Straight at the window's centre line and the drawn height within ±straight of it.
    t_cross = ref.time_at_x(scene.window_x)
    for t in np.linspace(ref.t_straight, ref.t_leave, 25):
        r = ref.sample(t)
        np.testing.assert_allclose(r.position[1:], [scene.window_y, 1.0 + d["height"]], atol=1e-12)
        np.testing.assert_allclose(r.velocity[1:], 0.0, atol=1e-12)
    assert ref.sample(t_cross).position[0] == pytest.approx(scene.window_x, abs=1e-9)
    assert ref.sample(ref.t_straight).position[0] == pytest.approx(scene.window_x - 1.0)
    end = ref.sample(ref.end_time + 1.0)
    np.testing.assert_allclose(
        end.position, [1.6, scene.window_y + d["end_y"], 1.0 + d["height"]], atol=1e-12
    )
    # Peak x speed as drawn; velocity and acceleration are the position's derivatives.
    ts = np.arange(0.0, ref.end_time + 0.5, 1e-3)
    samples = [ref.sample(t) for t in ts]
    p = np.array([s.position for s in samples])
    v = np.array([s.velocity[:3] for s in samples])
    a = np.array([s.acceleration[:3] for s in samples])
    assert v[:, 0].max() == pytest.approx(d["speed"], rel=1e-4)
    np.testing.assert_allclose(np.gradient(p, ts, axis=0)[1:-1], v[1:-1], atol=2e-6)
    np.testing.assert_allclose(np.gradient(v, ts, axis=0)[1:-1], a[1:-1], atol=2e-4)
    assert all(np.array_equal(s.rotation, np.eye(3)) for s in samples[::100])


# ---------------------------------------------------------------------- walls, goal
def _wall_geoms(core: TransportCore) -> list[int]:
    return [mujoco.mj_name2id(core.model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in WALL_NAMES]


@pytest.mark.parametrize("randomize", [False, True])
def test_walls_in_the_model_move_to_the_episode_window(randomize: bool) -> None:
    """Reset moves the wall geoms (built once with the simulator, or rebuilt with
    ``randomize``) to the episode's window; what is rendered (geom_xpos) follows."""
    core = TransportCore("gap", randomize={"payload_mass": 0.1} if randomize else {})
    seen = []
    for seed in (0, 1):
        _episode(core, seed)
        s = core.scene
        geoms = _wall_geoms(core)
        assert min(geoms) >= 0
        size = core.model.geom_size[geoms[0]]
        inner = [
            core.data.geom_xpos[g][1] - side * size[1]
            for g, side in zip(geoms, (1, -1), strict=True)
        ]
        np.testing.assert_allclose(inner, [s.window_y + s.half_width, s.window_y - s.half_width])
        for g in geoms:
            assert core.data.geom_xpos[g][0] == pytest.approx(s.window_x)
            np.testing.assert_array_equal(core.model.geom_pos[g], core.data.geom_xpos[g])
            assert core.model.geom_size[g][0] == pytest.approx(s.thickness / 2)
        seen.append(core.data.geom_xpos[geoms].copy())
    assert not np.allclose(seen[0], seen[1])


def test_render_shows_the_episode_window() -> None:
    core = TransportCore("gap", render_mode="rgb_array")
    frames = []
    for seed in (0, 1, 0):
        _episode(core, seed)
        frame = core.render()
        assert frame is not None
        frames.append(frame.astype(int))
    core.close()
    assert np.array_equal(frames[0], frames[2])
    assert np.abs(frames[0] - frames[1]).mean() > 1.0  # the walls moved


def test_wall_test_goal_vector_and_formation_error_use_the_episode_window() -> None:
    core = TransportCore("gap")
    _episode(core, 2)
    s = core.scene
    wx, wy, hw, r = s.window_x, s.window_y, s.half_width, s.drone_radius
    inside = hw - r - 0.01
    ok = np.array([[wx, wy + inside, 1.5], [wx, wy - inside, 1.5]])
    assert not s.wall_collision(ok)
    for side in (1, -1):
        assert s.wall_collision(np.array([[wx, wy + side * (hw - r + 0.01), 1.5]]))
    # Outside the window in y but away from it in x: no contact.
    assert not s.wall_collision(np.array([[wx + s.thickness / 2 + r + 0.01, wy + 2.0, 1.5]]))
    payload = np.array([wx - 0.3, wy + 0.05, 1.0])
    drones = np.array([[wx, wy + 0.5, 1.6], [wx - 0.5, wy - 0.7, 1.6]])
    goal = s.goal_vector(0.0, payload, drones)
    np.testing.assert_allclose(goal, [0.3, hw, 0.7 + r])
    own_excess = np.maximum(0.0, np.array([0.5, 0.7]) + r - hw)  # each drone's excess
    assert s.formation_error(0.0, payload, drones) == pytest.approx(own_excess.mean())
    far = payload - np.array([s.rest_radius + GAP_LOOKAHEAD + 0.31, 0.0, 0.0])
    assert s.formation_error(0.0, far, drones) == 0.0
    # The observed goal (entries 22:25 of every row) is that vector.
    obs, _ = core.reset(np.random.default_rng(2))
    out = core.last
    expected = s.goal_vector(out.time, out.payload.position, out.drones.position)
    np.testing.assert_allclose(obs[:, 22:25], np.tile(expected, (M, 1)), rtol=1e-6)


# ---------------------------------------------------------------------- baselines
def _track(core: TransportCore, policy: Policy, seed: int) -> tuple[object, np.ndarray]:
    """An episode and, per step, (time, payload x, half extent about the window's line)."""
    rows: list[tuple[float, float, float]] = []

    def keep(c: TransportCore, actions: np.ndarray, out) -> None:
        last = c.last
        rows.append(
            (last.time, last.payload.position[0], c.scene.half_extent(last.drones.position))
        )

    stats = run_episode(core, policy, seed, record=True, on_step=keep)
    return stats, np.array(rows)


def _check_shrink_bloom_passes(seed: int) -> None:
    """Shrink-bloom runs to the time limit, shrunk within the window when crossing it and
    bloomed after; eq. (29) and the zero action hit a wall on the same episode."""
    core = TransportCore("gap")
    policy = make_baseline("shrink-bloom", "gap")
    stats, rows = _track(core, policy, seed)
    assert stats.steps == 400 and stats.termination_reason is None, stats.termination_reason
    s = core.scene
    t, x, half_extent = rows.T
    assert x[-1] > s.window_x + 1.0  # the payload went through the window
    crossing = np.abs(x - s.window_x) < 0.3
    assert half_extent[crossing].max() < s.half_width - 0.02
    (_, shrink_end, alpha), (bloom_start, _, beta) = policy.schedule
    t_cross = t[np.argmax(x > s.window_x)]
    assert alpha > 0 > beta and shrink_end < t_cross < bloom_start
    r = stats.formation_radius
    assert r is not None and r.min() < r[0] - 0.2
    assert r[-1] > r.min() + 0.5 * (r[0] - r.min())  # bloomed back after the window
    for policy in (ZeroWorld(), FixedFrame()):
        other = run_episode(core, policy, seed)
        assert other.termination_reason == "wall_collision" and other.steps < 400


@pytest.mark.parametrize("seed", range(5))
def test_shrink_bloom_passes_every_window_and_zero_hits(seed: int) -> None:
    _check_shrink_bloom_passes(seed)


@pytest.mark.parametrize("seed", range(1000, 1005))  # about 13 s together: not marked slow
def test_shrink_bloom_passes_every_window_and_zero_hits_far_seeds(seed: int) -> None:
    _check_shrink_bloom_passes(seed)


def test_shrink_bloom_schedule_follows_the_episode() -> None:
    """The schedule is planned at reset from the window and the reference: it differs
    between episodes, ends the shrink before the resting team would reach a wall and
    starts the bloom after the payload passed the window."""
    core = TransportCore("gap")
    policy = make_baseline("shrink-bloom", "gap")
    schedules = []
    for seed in (0, 1):
        _episode(core, seed)
        policy.reset(core, seed)
        (_, shrink_end, alpha), (bloom_start, bloom_end, beta) = policy.schedule
        ref, s = core.loop.reference, core.scene
        assert 0 < alpha <= policy.max_alpha and beta == -0.2
        assert ref.sample(shrink_end).position[0] < s.window_x - 0.5
        assert ref.sample(bloom_start).position[0] > s.window_x + 0.5
        # Bloom back by as much as the shrink: the same ∫α.
        (a0, a1, _), _ = policy.schedule
        assert (bloom_end - bloom_start) * -beta == pytest.approx((a1 - a0) * alpha)
        schedules.append(policy.schedule)
    assert schedules[0] != schedules[1]
    wide = TransportCore("gap", goal={"half_width": 2.0})  # nothing in the way
    wide.reset(np.random.default_rng(0))
    policy.reset(wide, 0)
    assert policy.schedule == [] and policy.alpha(5.0) == 0.0


def test_system_overrides_apply_after_the_tasks_own() -> None:
    """A user's ``system_overrides`` (here the backend) keep the task's start before the
    window; a later entry for the same key wins; a bare string is refused."""
    core = TransportCore("gap", system_overrides=["backend=numpy"])
    assert core.task.system_overrides == ("initial_position=[-1.6, 0.0, 1.0]", "backend=numpy")
    assert core.system.backend == "numpy"
    np.testing.assert_array_equal(core.system.initial_position, [-1.6, 0.0, 1.0])
    moved = TransportCore("gap", system_overrides=["initial_position=[-2.0, 0.0, 1.0]"])
    np.testing.assert_array_equal(moved.system.initial_position, [-2.0, 0.0, 1.0])
    with pytest.raises(ConfigError, match=r"task\.system_overrides: must be a list"):
        TransportCore("gap", system_overrides="backend=numpy")
