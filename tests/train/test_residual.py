"""Residual policies (``train.residual``): the law plus a learned correction, the same in
training and when acting, and refused where it cannot be built."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gymnasium import spaces

from rcdpr_agents import RadiusFeedback, run_episode
from rcdpr_agents.learned import LearnedPolicy, PolicyLoadError
from rcdpr_agents.residual import RESIDUAL_LAWS, residual_actions, residual_law
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.validation import ConfigError
from rcdpr_train.config import load_train_config, resolve_path
from rcdpr_train.engines.vec import LawResidual, make_vec_env


class _ConstantModel:
    """A stand-in for a shared SB3 model whose deterministic action is ``value``."""

    def __init__(self, value: tuple[float, float], obs_dim: int = 36) -> None:
        self.value = np.asarray(value, dtype=np.float32)
        self.observation_space = spaces.Box(-1, 1, (obs_dim,), np.float32)
        self.action_space = spaces.Box(-1, 1, (2,), np.float32)

    def predict(self, x: np.ndarray, deterministic: bool = False) -> tuple[np.ndarray, None]:
        return np.tile(self.value, (x.shape[0], 1)), None


def test_residual_actions_add_then_clip() -> None:
    law = np.array([[0.0, -0.2], [0.5, 0.9], [-0.7, -1.0]])
    learned = np.array([[0.1, 0.1], [0.6, 0.3], [-0.5, 0.4]])
    np.testing.assert_allclose(
        residual_actions(learned, law), [[0.1, -0.1], [1.0, 1.0], [-1.0, -0.6]], atol=1e-15
    )


def test_only_the_decentralised_laws_and_only_where_the_task_runs_them() -> None:
    assert isinstance(residual_law("radius-feedback", "formation"), RadiusFeedback)
    for name in ("fixed-frame", "shrink-bloom", "greedy", "nonsense"):
        with pytest.raises(ValueError, match="decentralised laws"):
            residual_law(name, "formation")
    with pytest.raises(ValueError, match="gap"):
        residual_law("radius-feedback", "gap")
    assert set(RESIDUAL_LAWS) == {"tension-feedback", "radius-feedback", "fault-bloom"}


def test_a_learned_policy_acts_as_law_plus_correction() -> None:
    """Against the law alone, on a formation episode's observations: a zero correction
    is the law exactly; a constant one shifts every drone's action by it (then clips)."""
    core = TransportCore("formation")
    obs, _ = core.reset(np.random.default_rng(3))
    for _ in range(5):
        obs = core.step(np.zeros((core.num_agents, 2))).observations
    obs[0, 23] = 0.4  # drone 0 believes the team far too wide: its law saturates at -1
    law = RadiusFeedback().act(obs, core)
    zero = LearnedPolicy(_ConstantModel((0.0, 0.0)), task="formation", residual="radius-feedback")
    zero.reset(core, 0)
    np.testing.assert_array_equal(zero.act(obs, core), law)
    shifted = LearnedPolicy(
        _ConstantModel((0.25, -0.1)), task="formation", residual="radius-feedback"
    )
    expected = np.clip(law + np.array([0.25, -0.1]), -1.0, 1.0)
    np.testing.assert_allclose(shifted.act(obs, core), expected, atol=1e-7)
    assert shifted.act(obs, core)[0, 1] == -1.0


def test_a_residual_policy_needs_its_task_and_a_law(tmp_path: Path) -> None:
    with pytest.raises(PolicyLoadError, match="needs its task"):
        LearnedPolicy(_ConstantModel((0, 0)), residual="radius-feedback")
    with pytest.raises(PolicyLoadError, match=r"train\.residual.*decentralised"):
        LearnedPolicy(_ConstantModel((0, 0)), task="formation", residual="shrink-bloom")


def _law_episode(seed: int, steps: int) -> list[np.ndarray]:
    """The observations of the law alone on a TransportCore (the oracle)."""
    core = TransportCore("formation")
    seen: list[np.ndarray] = []

    def record(c: TransportCore, actions: Any, outcome: Any) -> None:
        seen.append(outcome.observations.copy())

    run_episode(core, RadiusFeedback(), seed, max_steps=steps, on_step=record)
    return seen


def test_training_envs_step_the_law_under_a_zero_correction() -> None:
    """The training VecEnv of a residual config, fed zero policy actions, flies the law's
    trajectory (a TransportCore run by the law alone, same seed), to 1e-6."""
    cfg = load_train_config(
        resolve_path("formation_residual"), ["n_envs=1", "mode=shared", "algo=ppo"]
    )
    venv = make_vec_env(cfg)
    assert isinstance(venv.venv, LawResidual)
    venv.seed(123)
    obs = venv.reset()
    m = venv.venv.m
    expected = _law_episode(123, 30)
    for k in range(30):
        obs, _, dones, _ = venv.step(np.zeros((m, 2), dtype=np.float32))
        assert not dones.any()
        np.testing.assert_allclose(obs, expected[k], atol=1e-6)
    venv.close()


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["residual=shrink-bloom"], "decentralised laws"),
        (["task=gap", "eval_baselines=[]"], "radius-feedback"),
        (["env.action_mode=offset"], "acts in env.action_mode"),
        (["vec_env=subproc"], "vec_env: batched"),
        (["pretrain={baseline: radius-feedback}", "algo=ppo"], "one warm start"),
        (
            ["engine=rllib", "normalize_reward=false", "eval_episodes=0", "lr_schedule=constant"],
            "must be unset with engine: rllib",
        ),
    ],
)
def test_bad_residual_settings_name_the_field(overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_train_config(resolve_path("formation_residual"), overrides)
    assert info.value.path == "train.residual"
    assert message in str(info.value)


_TINY = [
    *["n_envs=1", "algo=ppo", "total_timesteps=256", "checkpoint_every=256", "eval_episodes=0"],
    "lr_schedule=constant",  # linear would train its one update at a learning rate of 0
    *["ppo.n_steps=32", "ppo.batch_size=64", "ppo.n_epochs=1"],
    "ppo.policy_kwargs={net_arch: [16]}",
]


def test_a_fresh_residual_model_starts_at_the_law() -> None:
    """The action layer starts at zero, so the first deterministic action is the law's."""
    from stable_baselines3 import PPO

    from rcdpr_train.engines.ppo import _zero_correction

    cfg = load_train_config(resolve_path("formation_residual"), _TINY)
    venv = make_vec_env(cfg)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", n_steps=32, batch_size=64)
    obs = np.random.default_rng(0).uniform(-1, 1, (5, venv.observation_space.shape[0]))
    assert np.abs(model.predict(obs.astype(np.float32), deterministic=True)[0]).max() > 0
    _zero_correction(model)
    np.testing.assert_array_equal(model.predict(obs.astype(np.float32), deterministic=True)[0], 0)
    venv.close()


def test_a_trained_residual_run_folder_acts_as_law_plus_its_model(tmp_path: Path) -> None:
    """A tiny residual run: its folder loads as a residual policy, whose actions are the
    law's (RadiusFeedback itself) plus the saved model's own, clipped."""
    from rcdpr_train.engines.ppo import train

    cfg = load_train_config(resolve_path("formation_residual"), _TINY)
    assert train(cfg, tmp_path / "run", progress_bar=False)
    policy = LearnedPolicy.load(tmp_path / "run")
    assert policy.residual == "radius-feedback" and policy.task == "formation"
    core = TransportCore("formation")
    obs, _ = core.reset(np.random.default_rng(7))
    policy.reset(core, 7)
    own = np.clip(policy.model.predict(obs, deterministic=True)[0], -1, 1)
    assert np.abs(own).max() > 0  # one update moved the correction off zero
    expected = np.clip(RadiusFeedback().act(obs, core) + own, -1, 1)
    np.testing.assert_allclose(policy.act(obs, core), expected, atol=1e-7)
    from tests.train.test_load_and_act import _example

    with pytest.raises(ValueError, match=r"residual policy.*LearnedPolicy"):
        _example().load_run(tmp_path / "run")


def test_a_trained_base_must_act_per_drone(monkeypatch: pytest.MonkeyPatch) -> None:
    """A run folder as the base: a team policy (one action for all drones, mode: single)
    would make the residual policy centralised, so it is refused; a shared one is kept."""
    from rcdpr_agents import residual

    team = LearnedPolicy(_ConstantModel((0.0, 0.0)), task="formation")
    team.model.action_space = spaces.Box(-1, 1, (16,), np.float32)
    monkeypatch.setattr(residual, "_trained_base", lambda name: team)
    with pytest.raises(ValueError, match="whole team"):
        residual_law("runs/team", "formation")
    shared = LearnedPolicy(_ConstantModel((0.0, 0.0)), task="formation")
    monkeypatch.setattr(residual, "_trained_base", lambda name: shared)
    assert residual_law("runs/shared", "formation") is shared
