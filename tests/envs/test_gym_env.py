"""The Gymnasium face ``rcdpr_env/CableTransport-v0``: API checkers, determinism, reward
bookkeeping, the zero action against the paper's eq. (29) and an independent closed-loop
oracle, random-action robustness, bad actions, overrides, rendering and termination."""

from __future__ import annotations

import os
import re

os.environ.setdefault("MUJOCO_GL", "egl")

import copy
import importlib
import math
import subprocess
import sys
import warnings

import gymnasium
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker

import rcdpr_env
from rcdpr_env.envs import CableTransportEnv
from rcdpr_env.envs.card import fill_card
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.observations import OBS_LIMIT, OBSERVATION_DOCS, OBSERVATION_FIELDS
from rcdpr_env.envs.rewards import TERM_DOCS, TERMS, terms_from_info
from rcdpr_env.envs.terminations import REASON_DOCS, termination_reason
from rcdpr_env.envs.terminations import TERMINATION_REASONS as CORE_REASONS
from rcdpr_env.sim.loop import ClosedLoop
from rcdpr_env.sim.simulator import Simulator
from rcdpr_env.sim.strategies import FixedInPayloadFrame
from rcdpr_env.validation import ConfigError
from tests.envs.env_testlib import (
    TASKS,
    TERMINATION_REASONS,
    action_sequence,
    assert_same,
    check_info,
)

ENV_ID = "rcdpr_env/CableTransport-v0"
M = 8  # default team size
OBS_DIM = 36  # 30 + 3 * 2 neighbours


def rollout(env: gymnasium.Env, seed: int, actions: np.ndarray) -> list:
    """``[reset obs, info, (obs, reward, terminated, truncated, info) per step ...]``."""
    obs, info = env.reset(seed=seed)
    out: list = [obs, info]
    for a in actions:
        step = env.step(a.reshape(-1))
        out.append(step)
        if step[2] or step[3]:
            break
    return out


def user_warnings(record: list[warnings.WarningMessage]) -> list[str]:
    return [str(w.message) for w in record if issubclass(w.category, UserWarning)]


# ---------------------------------------------------------------------- API checkers
@pytest.mark.parametrize("task", TASKS)
def test_gymnasium_check_env(task: str) -> None:
    env = gymnasium.make(ENV_ID, task=task)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        # The render check would open the ``human`` viewer: rendering is tested below.
        check_env(env.unwrapped, skip_render_check=True)
    assert user_warnings(record) == []
    env.close()


def test_stable_baselines3_check_env() -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = CableTransportEnv("balance")
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        sb3_check_env(env, warn=True)
    assert user_warnings(record) == []


def test_spaces_and_registration() -> None:
    env = gymnasium.make(ENV_ID)
    assert env.spec is not None and env.spec.max_episode_steps == 400
    assert env.spec.entry_point == "rcdpr_env.envs.gym_env:CableTransportEnv"
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (2 * M,), np.float32)
    assert env.observation_space == gymnasium.spaces.Box(
        -OBS_LIMIT, OBS_LIMIT, (M * OBS_DIM,), np.float32
    )
    assert isinstance(env.unwrapped, CableTransportEnv)
    assert env.unwrapped.core.task.name == "balance"
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    assert env.metadata["render_fps"] == 20
    assert env.unwrapped.dt == pytest.approx(0.05)


def test_render_fps_per_instance() -> None:
    env = CableTransportEnv("balance", control_ticks_per_step=10)
    assert env.metadata["render_fps"] == 10
    assert CableTransportEnv.metadata["render_fps"] == 20


def test_reload_does_not_register_twice() -> None:
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        importlib.reload(rcdpr_env)
    assert user_warnings(record) == []
    assert ENV_ID in gymnasium.envs.registry
    assert rcdpr_env.__version__ == "0.1.0"


def test_import_is_light() -> None:
    code = (
        "import sys, rcdpr_env; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'torch' "
        "or m in ('rcdpr_env.sim.render', 'mujoco.viewer', 'mujoco.renderer')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=os.getcwd()
    )
    assert out.stdout.strip() == "[]"


def test_truncation_from_time_limit() -> None:
    env = gymnasium.make(ENV_ID, max_episode_steps=3)
    env.reset(seed=0)
    zero = np.zeros(2 * M, dtype=np.float32)
    for _ in range(2):
        assert env.step(zero)[2:4] == (False, False)
    _, _, terminated, truncated, _ = env.step(zero)
    assert (terminated, truncated) == (False, True)


# ---------------------------------------------------------------------- determinism
@pytest.mark.parametrize("task", TASKS)
def test_same_seed_same_trajectory(task: str) -> None:
    actions = action_sequence(M, 50)
    a, b = CableTransportEnv(task), CableTransportEnv(task)
    first = rollout(a, 11, actions)
    assert len(first) == 52, "the moderate random actions should not end the episode"
    assert_same(first, rollout(b, 11, actions))
    rollout(a, 5, actions[::-1])  # something else in between
    assert_same(first, rollout(a, 11, actions))


@pytest.mark.parametrize("task", ["balance", "formation"])
def test_different_seed_different_trajectory(task: str) -> None:
    actions = action_sequence(M, 20)
    env = CableTransportEnv(task)
    obs_a = np.array([s[0] for s in rollout(env, 1, actions)[2:]])
    obs_b = np.array([s[0] for s in rollout(env, 2, actions)[2:]])
    assert not np.array_equal(obs_a, obs_b)


# Small physics perturbations: the controller keeps the nominal payload (a COM offset of
# 1 cm already ends some episodes within a second) and plans with the true cable lengths.
NOISY = {
    "randomize": {
        "payload_mass": 0.2,
        "payload_com": 0.002,
        "payload_inertia": 0.2,
        "cable_length": 0.01,
    },
    "wind_force_std": 0.3,
    "observation_noise_std": 0.01,
    "action_delay_steps": 1,
}


@pytest.mark.parametrize("task", ["balance", "gap"])
def test_determinism_with_every_random_source(task: str) -> None:
    actions = action_sequence(M, 30)
    a, b = CableTransportEnv(task, **NOISY), CableTransportEnv(task, **NOISY)
    first = rollout(a, 3, actions)
    assert len(first) == 32
    assert_same(first, rollout(b, 3, actions))
    assert_same(first, rollout(a, 3, actions))
    other = rollout(a, 4, actions)
    assert not np.array_equal(first[2][0], other[2][0])


# ---------------------------------------------------------------------- env card
def test_every_card_table_row_has_its_description_beside_the_code() -> None:
    """The card's tables are generated (rcdpr_env.envs.card): each description dict names
    exactly what the code defines, so a new term, reason or part cannot go undocumented."""
    assert set(TERM_DOCS) == set(TERMS)
    assert set(REASON_DOCS) == set(CORE_REASONS)
    assert set(OBSERVATION_DOCS) == {name for name, _ in OBSERVATION_FIELDS} | {"neighbours"}
    with pytest.raises(ValueError, match=re.escape("no {reward_table} marker")):
        fill_card("    {task_list}\n    {observation_table}\n")


def test_env_card_tables_list_every_reason_and_term_in_code_order() -> None:
    """The card's termination table rows are the code's reasons, in the order of their
    ``termination_code`` (row k has code k); its reward table rows are the code's terms."""
    card = CableTransportEnv.__doc__ or ""
    end = card.split("## Episode End", 1)[1].split("## Info", 1)[0]
    rows = [line.split("|")[1].strip() for line in end.splitlines() if line.strip().startswith("|")]
    reasons = [r for r in rows[2:] if r]  # past the header and separator; not wrapped lines
    assert tuple(reasons) == CORE_REASONS
    rewards = card.split("## Rewards", 1)[1].split("## Starting State", 1)[0]
    rows = [line.split("|")[1].strip() for line in rewards.splitlines() if line.startswith("    |")]
    assert rows[2:] == list(TERMS)


# ---------------------------------------------------------------------- rewards
@pytest.mark.parametrize("task", TASKS)
def test_reward_terms_sum_to_reward(task: str) -> None:
    env = CableTransportEnv(task)
    _, info = env.reset(seed=0)
    check_info(info, M)
    for a in action_sequence(M, 40, seed=1):
        _, reward, terminated, truncated, info = env.step(a.reshape(-1))
        assert isinstance(reward, float)
        assert set(terms_from_info(info)) == {
            "alive",
            "tension_balance",
            "tension_margin",
            "formation",
            "separation",
            "cable_clearance",
            "tracking",
            "smoothness",
            "termination",
        }
        check_info(info, M, reward)
        assert not terminated and truncated is False


# ---------------------------------------------------------------------- eq. (29)
def payload_frame_dirs(env: CableTransportEnv, info: dict) -> np.ndarray:
    """Measured cable directions of ``info`` in the payload frame of the same tick."""
    last = env.core.last
    assert last is not None
    return info["cable_dirs"] @ last.payload.rotation


def test_zero_action_keeps_cables_fixed_in_payload_frame() -> None:
    env = CableTransportEnv("balance")
    _, info = env.reset(seed=2)
    start = payload_frame_dirs(env, info)
    np.testing.assert_allclose(start, env.core.system.cable_dirs, atol=1e-12)
    worst = 0.0
    zero = np.zeros(2 * M, dtype=np.float32)
    for _ in range(100):
        obs, _, terminated, _, info = env.step(zero)
        assert not terminated
        now = payload_frame_dirs(env, info)
        cos = np.clip(np.sum(now * start, axis=1), -1.0, 1.0)
        worst = max(worst, float(np.degrees(np.arccos(cos)).max()))
        # The observation's own cable direction (slice 12:15) is the same quantity.
        np.testing.assert_allclose(obs.reshape(M, OBS_DIM)[:, 12:15], now, atol=1e-6)
    assert worst < 1.0
    # The reference really moved the payload (the check is not vacuous).
    assert info["time"] > 4.9
    ref = env.core.loop.reference.sample(info["time"])
    assert np.linalg.norm(ref.rotation - np.eye(3)) > 0.05


@pytest.mark.parametrize("seed", [0, 9])
def test_zero_action_matches_fixed_in_payload_frame_oracle(seed: int) -> None:
    env = CableTransportEnv("balance")
    env.reset(seed=seed)
    core = env.core
    ticks = core.task.control_ticks_per_step
    oracle = ClosedLoop(
        core.system,
        copy.deepcopy(core.loop.reference),
        FixedInPayloadFrame(),
        Simulator(core.system),
    )
    np.testing.assert_array_equal(oracle.sim.data.qpos, env.data.qpos)
    zero = np.zeros(2 * M, dtype=np.float32)
    moved = 0.0
    for _ in range(100):
        env.step(zero)
        for _ in range(ticks):
            oracle.tick()
        assert oracle.sim.time == pytest.approx(env.data.time, abs=1e-12)
        mine, theirs = core.loop.sim, oracle.sim
        p, q = mine.payload_state(), theirs.payload_state()
        np.testing.assert_allclose(p.position, q.position, rtol=0, atol=1e-9)
        np.testing.assert_allclose(p.rotation, q.rotation, rtol=0, atol=1e-9)
        np.testing.assert_allclose(p.twist, q.twist, rtol=0, atol=1e-9)
        d, e = mine.drone_states(), theirs.drone_states()
        np.testing.assert_allclose(d.position, e.position, rtol=0, atol=1e-9)
        np.testing.assert_allclose(d.velocity, e.velocity, rtol=0, atol=1e-9)
        np.testing.assert_allclose(core.loop.n_ref, oracle.n_ref, rtol=0, atol=1e-9)
        moved = max(moved, float(np.linalg.norm(p.position - core.system.initial_position)))
    assert np.array_equal(core.rates.rate, np.zeros_like(core.rates.rate))
    assert moved > 0.05


# ---------------------------------------------------------------------- random actions
@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_random_actions_1000_steps(task: str) -> None:
    env = gymnasium.make(ENV_ID, task=task)
    env.action_space.seed(123)
    obs, info = env.reset(seed=123)
    episodes, reasons = 1, set()
    for _ in range(1000):
        assert obs.dtype == np.float32 and obs.shape == (M * OBS_DIM,)
        assert np.isfinite(obs).all() and env.observation_space.contains(obs)
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert math.isfinite(reward)
        check_info(info, M, reward)
        assert (termination_reason(info) != "") == terminated
        if terminated or truncated:
            reasons.add(termination_reason(info))
            obs, info = env.reset()
            check_info(info, M)
            episodes += 1
    assert episodes > 1  # random flailing ends episodes; they restart cleanly
    assert reasons <= TERMINATION_REASONS | {""}


# ---------------------------------------------------------------------- bad actions
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("entry", [6, 7])
def test_non_finite_action_names_the_drone(bad: float, entry: int) -> None:
    env = CableTransportEnv("balance")
    env.reset(seed=0)
    action = np.zeros(2 * M, dtype=np.float32)
    action[entry] = bad  # entries 6, 7 belong to drone_3
    with pytest.raises(ValueError, match="drone_3"):
        env.step(action)


@pytest.mark.parametrize("shape", [(2 * M + 1,), (M, 2), (2 * M - 1,), ()])
def test_wrong_action_shape_says_expected_shape(shape: tuple[int, ...]) -> None:
    env = CableTransportEnv("balance")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(16,\)"):
        env.step(np.zeros(shape, dtype=np.float32))


def test_out_of_range_actions_are_clipped() -> None:
    signs = np.sign(action_sequence(M, 10, seed=4))
    a, b = CableTransportEnv("balance"), CableTransportEnv("balance")
    assert_same(rollout(a, 6, 5.0 * signs), rollout(b, 6, signs))


# ---------------------------------------------------------------------- memory
def test_observations_do_not_share_memory() -> None:
    env = CableTransportEnv("balance")
    obs0, _ = env.reset(seed=0)
    kept = obs0.copy()
    obs0[:] = 99.0
    np.testing.assert_array_equal(env.core.last_obs.reshape(-1), kept)
    zero = np.zeros(2 * M, dtype=np.float32)
    obs1 = env.step(zero)[0]
    obs1_kept = obs1.copy()
    obs2 = env.step(zero)[0]
    assert not np.shares_memory(obs1, obs2) and not np.shares_memory(obs0, obs1)
    obs2[:] = -99.0
    np.testing.assert_array_equal(obs1, obs1_kept)
    assert np.abs(env.step(zero)[0]).max() < 99.0


# ---------------------------------------------------------------------- handles, render
def test_mujoco_handles() -> None:
    env = gymnasium.make(ENV_ID)
    env.reset(seed=0)
    assert isinstance(env.unwrapped.model, mujoco.MjModel)
    assert isinstance(env.unwrapped.data, mujoco.MjData)
    env.step(np.zeros(2 * M, dtype=np.float32))
    assert env.unwrapped.data.time == pytest.approx(0.05)


def test_render_rgb_array() -> None:
    env = gymnasium.make(ENV_ID, task="gap", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.shape[0] > 0
    assert frame.std() > 0  # not a blank image
    env_render_passive_checker(env.unwrapped)
    env.close()
    env.close()  # closing twice is allowed


def test_render_none_and_bad_render_mode() -> None:
    env = CableTransportEnv("balance")
    env.reset(seed=0)
    assert env.render() is None
    with pytest.raises(ValueError, match="render_mode"):
        CableTransportEnv("balance", render_mode="ascii")


# ---------------------------------------------------------------------- overrides
@pytest.mark.parametrize("m", [4, 6, 12, 16])
def test_num_drones_override(m: int) -> None:
    env = gymnasium.make(ENV_ID, task="balance", num_drones=m)
    assert env.action_space.shape == (2 * m,)
    assert env.observation_space.shape == (m * OBS_DIM,)
    obs, info = env.reset(seed=0)
    assert obs.shape == (m * OBS_DIM,)
    check_info(info, m)
    for _ in range(5):
        obs, reward, terminated, _, info = env.step(np.zeros(2 * m, dtype=np.float32))
        assert not terminated and env.observation_space.contains(obs)
        check_info(info, m, reward)


@pytest.mark.parametrize(
    ("overrides", "path"),
    [
        ({"foo": 1}, "task.foo"),
        ({"reward_weights": {"speed": 1.0}}, "task.reward_weights.speed"),
        ({"termination": {"max_speed": 1.0}}, "task.termination.max_speed"),
        ({"max_rate": -1.0}, "task.max_rate"),
        ({"num_drones": 17}, "task.num_drones"),
    ],
)
def test_bad_override_raises_config_error(overrides: dict, path: str) -> None:
    with pytest.raises(ConfigError, match=path.rsplit(".", 1)[-1]) as err:
        gymnasium.make(ENV_ID, **overrides)
    assert err.value.path == path


def test_bad_task_raises_config_error() -> None:
    with pytest.raises(ConfigError, match="juggle"):
        gymnasium.make(ENV_ID, task="juggle")


# ---------------------------------------------------------------------- termination
def test_tiny_position_bound_terminates() -> None:
    env = gymnasium.make(ENV_ID, task="balance", termination={"max_position_error": 1e-4})
    env.reset(seed=0)
    for _ in range(200):
        obs, _, terminated, truncated, info = env.step(np.zeros(2 * M, dtype=np.float32))
        if terminated:
            break
    assert terminated and not truncated
    assert termination_reason(info) == "payload_error"
    assert np.isfinite(obs).all() and env.observation_space.contains(obs)
    check_info(info, M)


def test_blooming_through_the_gap_terminates() -> None:
    env = gymnasium.make(ENV_ID, task="gap")
    env.reset(seed=0)
    bloom = np.tile([0.0, 1.0], M).astype(np.float32)  # tilt every cable away from vertical
    for _ in range(400):
        obs, _, terminated, truncated, info = env.step(bloom)
        if terminated or truncated:
            break
    assert terminated
    reason = termination_reason(info)
    assert isinstance(reason, str) and reason in TERMINATION_REASONS
    assert np.isfinite(obs).all() and env.observation_space.contains(obs)
    check_info(info, M)


def test_the_controller_plans_with_the_true_cable_lengths_of_a_randomised_episode() -> None:
    """``randomize.cable_length`` draws physical cables the controller then plans its
    anchors with (they are measured), so eq. (29) keeps whole episodes at ±10 %; the
    payload parameters stay nominal in the controller."""
    from rcdpr_agents.base import run_episode
    from rcdpr_agents.baselines import make_baseline

    core = TransportCore("balance", randomize={"cable_length": 0.1, "payload_mass": 0.2})
    nominal = np.asarray(core.system.cable_lengths)
    for seed in (30000, 30001):
        stats = run_episode(core, make_baseline("fixed-frame", "balance"), seed)
        true = np.asarray(core.loop.sim.cfg.cable_lengths)
        assert not np.allclose(true, nominal)
        np.testing.assert_array_equal(core.loop.lengths, true)
        assert core.loop.body.mass == core.system.payload.mass != core.loop.sim.cfg.payload.mass
        assert stats.steps == 400, stats.termination_reason


class _StubViewer:
    """Stands in for MuJoCo's passive viewer (no display needed)."""

    def __init__(self) -> None:
        self.closed = False

    def close(self) -> None:
        self.closed = True


@pytest.mark.parametrize("randomized", [False, True])
def test_human_viewer_reopens_on_the_new_model_after_a_randomised_reset(randomized: bool) -> None:
    """A randomised reset builds a new model: the viewer showing the old one is closed (the
    next render opens one on the new model); a plain reset keeps the same model and viewer."""
    core = TransportCore("balance", randomize={"payload_mass": 0.1} if randomized else {})
    core.reset(np.random.default_rng(0))
    viewer = _StubViewer()
    core._viewer = viewer  # what the first human render opened
    model = core.model
    core.reset(np.random.default_rng(1))
    assert viewer.closed == randomized and (core.model is not model) == randomized
    assert (core._viewer is None) == randomized
