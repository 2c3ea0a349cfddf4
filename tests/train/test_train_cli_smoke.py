"""``rcdpr-train`` end to end, in both training modes: what a finished run folder holds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from stable_baselines3 import PPO

from rcdpr_train.checkpoints import KEEP_CHECKPOINTS
from rcdpr_train.config import load_train_config, train_config_from_dict
from tests.train.train_cli_testlib import (
    OBS_DIM,
    SHARED_STEPS,
    SINGLE_STEPS,
    TINY,
    Run,
    latest,
    progress_steps,
    read_progress,
    tensorboard_scalar_tags,
)


def _saved_config(run_dir: Path) -> dict:
    data = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert set(data) == {"train"}
    return data["train"]


def _obs_norm(run_dir: Path) -> dict[str, np.ndarray]:
    with np.load(run_dir / "obs_norm.npz") as data:
        return {k: data[k] for k in data.files}


def _checkpoint_steps(run_dir: Path) -> list[int]:
    return sorted(int(p.stem.split("_")[1]) for p in (run_dir / "checkpoints").glob("step_*.zip"))


def _assert_no_temporaries(run_dir: Path) -> None:
    leftovers = [p for p in run_dir.rglob(".*") if p.is_file()]
    assert not leftovers, f"temporary files left behind: {leftovers}"


def _assert_latest_checkpoint(run_dir: Path, step: int) -> None:
    entry = latest(run_dir)
    assert entry["step"] == step
    folder = run_dir / "checkpoints"
    assert entry["model"] == f"step_{step}.zip" and (folder / entry["model"]).is_file()
    assert entry["vecnorm"] == f"step_{step}.vecnorm.pkl" and (folder / entry["vecnorm"]).is_file()
    assert PPO.load(folder / entry["model"], device="cpu").num_timesteps == step


def _assert_logged(run_dir: Path, steps: list[int]) -> None:
    header, rows = read_progress(run_dir)
    assert any(k.startswith("reward_terms/") for k in header), header
    assert "reward_terms/tension_balance" in header
    # No episode ends within this tiny run (the demo's policy keeps the team whole), so
    # no termination/ or rollout/ keys: test_episode_info_logger_counts_each_env_once
    # checks those records.
    assert progress_steps(run_dir) == steps
    reward_terms = [float(r["reward_terms/tension_balance"]) for r in rows]
    assert all(np.isfinite(reward_terms))
    tags = tensorboard_scalar_tags(run_dir)
    assert "reward_terms/tension_balance" in tags, sorted(tags)
    reward_keys = {k for k in header if k.startswith("reward_terms/")}
    assert reward_keys <= tags, sorted(reward_keys - tags)  # every term in TensorBoard too


def test_shared_mode_run_folder(shared_run: Run) -> None:
    run_dir = shared_run.run_dir
    assert f"rcdpr-train: finished: {run_dir}" in shared_run.result.stdout

    # config.yaml: demo.yaml with the overrides applied, and nothing else changed
    saved = _saved_config(run_dir)
    overrides = [*TINY[1::2], f"total_timesteps={SHARED_STEPS}", "checkpoint_every=256"]
    assert train_config_from_dict(saved) == load_train_config("demo", overrides)
    assert saved["mode"] == "shared" and saved["task"] == "balance"
    assert saved["total_timesteps"] == SHARED_STEPS and saved["checkpoint_every"] == 256
    assert saved["n_envs"] == 1 and saved["vec_env"] == "dummy" and saved["eval_episodes"] == 0
    assert saved["ppo"] == {
        "learning_rate": 3e-4,  # from demo.yaml
        "n_steps": 32,
        "batch_size": 64,
        "n_epochs": 2,
        "gamma": 0.99,  # from demo.yaml
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.6},
    }
    assert saved["env"] == {"action_mode": "offset"}  # from demo.yaml
    assert saved["eval_every"] == 10_000_000  # from demo.yaml

    # model.zip: one shared policy, per-drone spaces, the whole step count
    model = PPO.load(run_dir / "model.zip", device="cpu")
    assert model.num_timesteps == SHARED_STEPS
    assert model.observation_space.shape == (OBS_DIM,)
    assert model.action_space.shape == (2,)
    assert model.n_steps == 32 and model.batch_size == 64 and model.gamma == pytest.approx(0.99)

    norm = _obs_norm(run_dir)
    assert bool(norm["enabled"])
    assert norm["mean"].shape == norm["var"].shape == (OBS_DIM,)
    assert np.all(norm["var"] > 0) and float(norm["clip"]) == 10.0

    # checkpoints: every 256 slots, the newest KEEP_CHECKPOINTS kept, latest.json on the last
    expected = list(range(256, SHARED_STEPS + 1, 256))[-KEEP_CHECKPOINTS:]
    assert _checkpoint_steps(run_dir) == expected
    _assert_latest_checkpoint(run_dir, SHARED_STEPS)
    _assert_no_temporaries(run_dir)

    # one progress.csv row per rollout of 32 steps x 8 drone slots
    _assert_logged(run_dir, list(range(256, SHARED_STEPS + 1, 256)))


def test_single_mode_run_folder(single_run: Run) -> None:
    run_dir = single_run.run_dir
    assert f"rcdpr-train: finished: {run_dir}" in single_run.result.stdout

    saved = _saved_config(run_dir)
    assert saved["mode"] == "single" and saved["task"] == "balance"
    assert saved["env"] == {"action_mode": "offset", "num_drones": 4}
    assert saved["n_envs"] == 2 and saved["total_timesteps"] == SINGLE_STEPS
    lr = saved["ppo"]["learning_rate"]
    assert isinstance(lr, float) and lr == pytest.approx(1e-4)  # "1e-4" parsed as a float
    assert saved["ppo"]["n_steps"] == 64
    assert saved["ppo"]["policy_kwargs"] == {"net_arch": [128, 128]}  # from balance_single
    assert saved["eval_baselines"] == ["fixed-frame"]

    # one policy for the team of 4: flat spaces
    model = PPO.load(run_dir / "model.zip", device="cpu")
    assert model.num_timesteps == SINGLE_STEPS
    assert model.observation_space.shape == (4 * OBS_DIM,)
    assert model.action_space.shape == (4 * 2,)
    assert model.learning_rate == pytest.approx(1e-4)
    assert _obs_norm(run_dir)["mean"].shape == (4 * OBS_DIM,)

    assert _checkpoint_steps(run_dir) == [128, 256]
    _assert_latest_checkpoint(run_dir, SINGLE_STEPS)
    _assert_no_temporaries(run_dir)

    # 2 envs x 64 steps per rollout
    header, rows = read_progress(run_dir)
    assert any(k.startswith("reward_terms/") for k in header), header
    assert progress_steps(run_dir) == [128, 256]

    # the evaluation during training: eval.json and the logged eval/ scalars
    history = json.loads((run_dir / "eval.json").read_text())
    assert [h["num_timesteps"] for h in history] == [SINGLE_STEPS]
    policies = history[0]["policies"]
    assert set(policies) == {"ppo", "fixed-frame"}
    for summary in policies.values():
        assert summary["episodes"] == 1 and 1 <= summary["steps_mean"] <= 400
        assert sum(summary["terminations"].values()) == 1
        assert np.isfinite(summary["episode_reward_mean"])
    logged = rows[-1]
    for policy in ("ppo", "fixed-frame"):
        key = f"eval/{policy}/episode_reward_mean"
        assert float(logged[key]) == pytest.approx(policies[policy]["episode_reward_mean"])
    assert "eval/" in single_run.result.stdout
