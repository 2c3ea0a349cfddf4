"""The algorithms a run can use (``algo: ppo | sac``) and the per-drone rewards of shared mode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import SAC

from rcdpr_env.validation import ConfigError
from rcdpr_train.checkpoints import load_run_config
from rcdpr_train.config import load_train_config
from rcdpr_train.engines.ppo import resume, train
from rcdpr_train.engines.vec import make_vec_env

SAC_TINY = {
    "task": "balance",
    "mode": "shared",
    "algo": "sac",
    "n_envs": 1,
    "vec_env": "dummy",
    "total_timesteps": 480,  # drone slots: 60 env steps of 8 drones
    "checkpoint_every": 240,
    "eval_episodes": 0,
    "normalize_reward": False,
    "sac": {"learning_starts": 160, "buffer_size": 2000, "batch_size": 64},
}


def test_sac_shared_run_trains_saves_and_resumes(tmp_path: Path) -> None:
    run_dir = tmp_path / "sac"
    cfg = load_train_config({**SAC_TINY, "total_timesteps": 240})
    assert train(cfg, run_dir, progress_bar=False)
    model = SAC.load(run_dir / "model.zip", device="cpu")
    assert model.num_timesteps == 240
    assert tuple(model.action_space.shape) == (2,)  # one policy shared by the drones
    # Resume to a larger budget: the saved config says sac, the checkpoint loads as SAC.
    saved = (run_dir / "config.yaml").read_text()
    assert "algo: sac" in saved
    (run_dir / "config.yaml").write_text(
        saved.replace("total_timesteps: 240", "total_timesteps: 480")
    )
    assert resume(run_dir, progress_bar=False)
    assert SAC.load(run_dir / "model.zip", device="cpu").num_timesteps == 480


def test_a_sac_run_saves_the_config_it_was_given(tmp_path: Path) -> None:
    """SB3 writes ``use_sde`` into the ``policy_kwargs`` it is handed; the run's config.yaml
    must still be the recipe's, or rcdpr-bench takes the run for another recipe's."""
    settings = {**SAC_TINY, "total_timesteps": 240}
    settings["sac"] = {**SAC_TINY["sac"], "policy_kwargs": {"net_arch": [16, 16]}}
    assert train(load_train_config(settings), tmp_path / "sac", progress_bar=False)
    assert load_run_config(tmp_path / "sac").sac == load_train_config(settings).sac


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        (["algo=dqn"], "train.algo"),
        (["algo=sac", "sac.n_steps=8"], "train.sac.n_steps"),
        (["algo=ppo", "ppo.buffer_size=8"], "train.ppo.buffer_size"),
    ],
)
def test_bad_algorithm_settings_name_the_field(overrides: list[str], field: str) -> None:
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_train_config("balance_shared", overrides)


def test_pretrain_is_refused_for_sac() -> None:
    with pytest.raises(ConfigError, match=r"train\.pretrain"):
        load_train_config({**SAC_TINY, "pretrain": {"baseline": "tension-feedback", "episodes": 1}})


@pytest.mark.parametrize("vec_env", ["dummy", "batched"])
def test_shared_slots_get_their_drones_local_rewards(vec_env: str) -> None:
    cfg = load_train_config(
        {
            **SAC_TINY,
            "algo": "ppo",
            "sac": {},
            "vec_env": vec_env,
            "n_envs": 2,
            "env": {"agent_reward": "local"},
        }
    )
    venv = make_vec_env(cfg)
    try:
        venv.reset()
        rng = np.random.default_rng(0)
        for _ in range(5):
            venv.step_async(rng.uniform(-0.2, 0.2, (venv.num_envs, 2)).astype(np.float32))
            _, rewards, _, infos = venv.step_wait()
            expected = np.concatenate([infos[8 * k]["agent_rewards"] for k in range(2)])
            np.testing.assert_array_equal(rewards, expected.astype(np.float32))
            assert np.ptp(rewards[:8]) > 0
    finally:
        venv.close()
