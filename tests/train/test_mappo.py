"""``algo: mappo``: PPO whose shared actor reads the drone's own observation and whose
centralised critic reads the global state too (``agents/mappo.py``)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

import rcdpr_env
from rcdpr_agents.learned import LearnedPolicy, PolicyLoadError
from rcdpr_agents.mappo import CentralisedCriticPolicy, own_and_state
from rcdpr_env.validation import ConfigError
from rcdpr_train.config import load_train_config
from rcdpr_train.engines.ppo import resume, train
from rcdpr_train.engines.vec import make_vec_env
from tests.train.train_cli_testlib import stored_policy_class

M, OBS_DIM = 8, 36  # the balance task's drones and per-drone observation size
WIDE = OBS_DIM + M * OBS_DIM  # [own | state]

MAPPO_TINY = {
    "task": "balance",
    "mode": "shared",
    "algo": "mappo",
    "n_envs": 1,
    "vec_env": "dummy",
    "total_timesteps": 256,  # drone slots: one rollout of 32 env steps x 8 drones
    "checkpoint_every": 256,
    "eval_episodes": 0,
    "normalize_obs": True,  # obs_norm.npz then covers the [own | state] vector
    "env": {"max_episode_steps": 20},  # episode ends (terminal observations) in the run
    "ppo": {"n_steps": 32, "batch_size": 64, "n_epochs": 1},
}


def _observations(seed: int = 3) -> np.ndarray:
    env = rcdpr_env.parallel_env(task="balance")
    try:
        obs, _ = env.reset(seed=seed)
        return np.stack([obs[a] for a in env.possible_agents]).astype(np.float32)
    finally:
        env.close()


@pytest.fixture(scope="module")
def mappo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny mappo run, trained to 256 drone steps, then resumed to 512."""
    run_dir = tmp_path_factory.mktemp("mappo") / "run"
    assert train(load_train_config(MAPPO_TINY), run_dir, progress_bar=False)
    assert PPO.load(run_dir / "model.zip", device="cpu").num_timesteps == 256
    saved = (run_dir / "config.yaml").read_text()
    assert "algo: mappo" in saved
    (run_dir / "config.yaml").write_text(
        saved.replace("total_timesteps: 256", "total_timesteps: 512")
    )
    assert resume(run_dir, progress_bar=False)
    return run_dir


def test_the_run_trains_saves_resumes_and_acts(mappo_run: Path) -> None:
    model = PPO.load(mappo_run / "model.zip", device="cpu")
    assert model.num_timesteps == 512
    assert isinstance(model.policy, CentralisedCriticPolicy)
    assert model.policy.own_obs_dim == OBS_DIM
    assert model.observation_space.shape == (WIDE,)
    policy = LearnedPolicy.load(mappo_run)
    assert policy.shared and policy.centralised
    assert policy.norm is not None and policy.norm[0].shape == (WIDE,)
    policy.check_spaces(M, OBS_DIM)
    with pytest.raises(PolicyLoadError, match=r"\(324,\)"):
        policy.check_spaces(4, OBS_DIM)
    actions = policy.act(_observations(), core=None)
    assert actions.shape == (M, 2)
    assert np.all(np.abs(actions) <= 1.0)


def test_a_new_run_stores_the_policy_class_by_its_installed_path(mappo_run: Path) -> None:
    """``model.zip`` names ``rcdpr_agents.mappo.CentralisedCriticPolicy``, the module the
    installed package has, so stable-baselines3's own ``PPO.load`` finds it anywhere."""
    for path in (mappo_run / "model.zip", *sorted((mappo_run / "checkpoints").glob("*.zip"))):
        assert stored_policy_class(path) == ("rcdpr_agents.mappo", "CentralisedCriticPolicy")


def test_the_actor_ignores_the_state_and_the_critic_reads_it(mappo_run: Path) -> None:
    policy = PPO.load(mappo_run / "model.zip", device="cpu").policy
    x = own_and_state(_observations())
    rng = np.random.default_rng(0)
    other_state = x.copy()
    other_state[:, OBS_DIM:] += rng.normal(0.0, 1.0, (M, M * OBS_DIM)).astype(np.float32)
    other_own = x.copy()
    other_own[:, :OBS_DIM] += rng.normal(0.0, 1.0, (M, OBS_DIM)).astype(np.float32)

    def act(obs: np.ndarray) -> np.ndarray:
        return policy.predict(obs, deterministic=True)[0]

    def value(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return policy.predict_values(torch.as_tensor(obs)).numpy().ravel()

    np.testing.assert_array_equal(act(other_state), act(x))
    assert not np.allclose(act(other_own), act(x))
    assert not np.allclose(value(other_state), value(x))
    # Deployment: each drone needs only its own observation (the state part is ignored).
    zeros = x.copy()
    zeros[:, OBS_DIM:] = 0.0
    np.testing.assert_array_equal(act(zeros), act(x))


@pytest.mark.parametrize("vec_env", ["dummy", "batched"])
def test_slots_observe_their_own_row_then_the_state(vec_env: str) -> None:
    cfg = load_train_config(
        {**MAPPO_TINY, "vec_env": vec_env, "n_envs": 2, "env": {"max_episode_steps": 3}}
    )
    venv = make_vec_env(cfg)
    try:
        space = venv.observation_space
        assert isinstance(space, gym.spaces.Box) and space.shape == (WIDE,)
        per_drone = make_vec_env(load_train_config({**cfg.to_dict(), "algo": "ppo"}))
        one = per_drone.observation_space
        per_drone.close()
        assert isinstance(one, gym.spaces.Box) and one.shape == (OBS_DIM,)
        np.testing.assert_array_equal(space.low, np.concatenate([one.low] * (M + 1)))
        np.testing.assert_array_equal(space.high, np.concatenate([one.high] * (M + 1)))

        def check(rows: np.ndarray, k: int, state: np.ndarray | None = None) -> None:
            """Env k's slots: row j is [own_j | state], the state all own rows in order."""
            team = rows[M * k : M * (k + 1)]
            expected = team[:, :OBS_DIM].reshape(-1)
            for row in team:
                np.testing.assert_array_equal(row[OBS_DIM:], expected)
            if state is not None:
                np.testing.assert_array_equal(team[0, OBS_DIM:], state)

        def pz_state(k: int) -> np.ndarray | None:
            if vec_env != "dummy":
                return None
            return venv.get_attr("penv")[k].state()  # PettingZoo's state()

        obs = np.asarray(venv.reset())
        assert obs.shape == (2 * M, WIDE)
        for k in range(2):
            check(obs, k, pz_state(k))
        rng = np.random.default_rng(1)
        ended = 0
        for _ in range(4):
            venv.step_async(rng.uniform(-0.2, 0.2, (venv.num_envs, 2)).astype(np.float32))
            stepped, _, dones, infos = venv.step_wait()
            obs = np.asarray(stepped)
            for k in range(2):
                check(obs, k, pz_state(k))
                if dones[M * k]:
                    ended += 1
                    last = np.stack([infos[M * k + j]["terminal_observation"] for j in range(M)])
                    check(last, 0)
        assert ended == 2  # both envs ended once, at their time limit
    finally:
        venv.close()


def test_own_and_state_layout() -> None:
    obs = np.arange(2 * 3 * 4, dtype=np.float32).reshape(2, 3, 4)  # 2 envs, 3 drones
    wide = own_and_state(obs)
    assert wide.shape == (2, 3, 4 + 12) and wide.dtype == np.float32
    np.testing.assert_array_equal(wide[1, 2], np.concatenate([obs[1, 2], obs[1].ravel()]))


def test_mappo_needs_shared_mode_and_reads_the_ppo_section() -> None:
    with pytest.raises(ConfigError, match=r"train\.algo"):
        load_train_config({**MAPPO_TINY, "mode": "single"})
    with pytest.raises(ConfigError, match=r"train\.ppo\.buffer_size"):
        load_train_config({**MAPPO_TINY, "ppo": {"buffer_size": 8}})
    assert load_train_config("balance_mappo").algo == "mappo"


def test_a_user_features_extractor_is_refused(tmp_path: Path) -> None:
    from stable_baselines3.common.torch_layers import NatureCNN

    cfg = load_train_config(
        {**MAPPO_TINY, "ppo": {"policy_kwargs": {"features_extractor_class": NatureCNN}}}
    )
    with pytest.raises(ConfigError, match=r"train\.ppo"):
        train(cfg, tmp_path / "run", progress_bar=False)
    assert not (tmp_path / "run").exists()


def test_the_standalone_example_refuses_mappo(mappo_run: Path) -> None:
    """``examples/load_and_act.py`` uses no repository code, so no mappo policy class."""
    import importlib.util
    import sys

    path = Path(__file__).resolve().parents[2] / "examples" / "load_and_act.py"
    spec = importlib.util.spec_from_file_location("load_and_act_mappo", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    with pytest.raises(ValueError, match=r"'mappo'.*agents\.learned\.LearnedPolicy"):
        module.load_run(mappo_run)
