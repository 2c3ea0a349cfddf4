"""Ctrl-C during ``rcdpr-train`` saves a usable checkpoint; ``--resume`` continues the run."""

from __future__ import annotations

import pickle
import shutil
import signal
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from stable_baselines3 import PPO

from rcdpr_agents.learned import LearnedPolicy
from rcdpr_env.envs.core import TransportCore
from tests.train.train_cli_testlib import (
    INTERRUPT_TARGET,
    OBS_DIM,
    Run,
    assert_ok,
    describe,
    interrupt_run,
    latest,
    progress_steps,
    read_progress,
    run_cli,
    snapshot,
)


def _state_dicts_equal(a: PPO, b: PPO) -> bool:
    sa, sb = a.policy.state_dict(), b.policy.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def test_sigint_saves_a_checkpoint_and_exits_130(interrupted_run: Run) -> None:
    run_dir, result = interrupted_run.run_dir, interrupted_run.result
    assert result.returncode == 130, describe(result)
    assert "interrupted (checkpoint saved; continue with --resume)" in result.stdout
    assert "Traceback" not in result.stderr, describe(result)

    entry = latest(run_dir)
    step = entry["step"]
    assert 256 <= step < INTERRUPT_TARGET, entry  # after the first checkpoint, before the end
    assert (run_dir / "checkpoints" / entry["model"]).is_file()
    assert (run_dir / "checkpoints" / entry["vecnorm"]).is_file()
    # the deployable policy is refreshed on interruption too, at the same step
    assert (run_dir / "model.zip").is_file() and (run_dir / "obs_norm.npz").is_file()
    assert PPO.load(run_dir / "model.zip", device="cpu").num_timesteps == step
    assert yaml.safe_load((run_dir / "config.yaml").read_text())["train"]["total_timesteps"] == (
        INTERRUPT_TARGET
    )
    assert progress_steps(run_dir), "no progress.csv row before the interruption"
    assert not [p for p in run_dir.rglob(".*") if p.is_file()], "temporary files left behind"


def test_sigterm_stops_a_run_as_ctrl_c_does(tmp_path: Path) -> None:
    """A scheduler's SIGTERM: exit 130, a checkpoint before the end, no traceback."""
    run = interrupt_run(tmp_path / "terminated", signal.SIGTERM)
    run_dir, result = run.run_dir, run.result
    assert result.returncode == 130, describe(result)
    assert "interrupted (checkpoint saved; continue with --resume)" in result.stdout
    assert "Traceback" not in result.stderr, describe(result)
    assert 256 <= latest(run_dir)["step"] < INTERRUPT_TARGET


def test_sigterm_to_the_process_group_stops_a_run_with_worker_processes(tmp_path: Path) -> None:
    """``vec_env: subproc``: the workers get the signal too and leave it to the run (had
    one died, the run's next step would break its pipe before the last checkpoint)."""
    extra = ("-o", "vec_env=subproc", "-o", "n_envs=2")
    run = interrupt_run(tmp_path / "group", signal.SIGTERM, extra, group=True)
    run_dir, result = run.run_dir, run.result
    assert result.returncode == 130, describe(result)
    assert "Traceback" not in result.stderr, describe(result)
    step = latest(run_dir)["step"]
    assert 256 <= step < INTERRUPT_TARGET
    assert PPO.load(run_dir / "model.zip", device="cpu").num_timesteps == step


def test_interrupted_checkpoint_loads_and_acts(interrupted_run: Run) -> None:
    run_dir = interrupted_run.run_dir
    entry = latest(run_dir)
    checkpoint = PPO.load(run_dir / "checkpoints" / entry["model"], device="cpu")
    assert checkpoint.num_timesteps == entry["step"]
    assert checkpoint.observation_space.shape == (OBS_DIM,)
    final = PPO.load(run_dir / "model.zip", device="cpu")
    assert _state_dicts_equal(checkpoint, final)  # model.zip is that checkpoint's policy

    # obs_norm.npz holds the checkpoint's VecNormalize statistics
    with open(run_dir / "checkpoints" / entry["vecnorm"], "rb") as fh:
        vecnorm = pickle.load(fh)
    policy = LearnedPolicy.load(run_dir)
    assert policy.task == "balance" and policy.shared
    assert policy.norm is not None
    mean, std, clip = policy.norm
    np.testing.assert_allclose(mean, vecnorm.obs_rms.mean)
    np.testing.assert_allclose(std, np.sqrt(vecnorm.obs_rms.var + vecnorm.epsilon))
    assert clip == vecnorm.clip_obs

    core = TransportCore("balance")
    try:
        obs, _ = core.reset(np.random.default_rng(0))
        policy.reset(core, 0)
        actions = policy.act(obs, core)
        assert actions.shape == (core.num_agents, 2) == (8, 2)
        assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)
        # deterministic, and the same as the raw model on the normalised observations
        np.testing.assert_array_equal(policy.act(obs, core), actions)
        x = np.clip((obs - mean) / std, -clip, clip).astype(np.float32)
        raw, _ = final.predict(x, deterministic=True)
        np.testing.assert_allclose(actions, np.clip(raw, -1, 1), rtol=1e-6, atol=1e-6)
        # a bare checkpoint .zip loads too (without normalisation, without a task)
        bare = LearnedPolicy.load(run_dir / "checkpoints" / entry["model"])
        assert bare.norm is None and bare.task is None
        assert bare.act(obs, core).shape == (8, 2)
    finally:
        core.close()


@pytest.mark.slow
@pytest.mark.cli
def test_resume_continues_to_the_target(interrupted_run: Run, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    shutil.copytree(interrupted_run.run_dir, run_dir)
    stopped_at = latest(run_dir)["step"]
    header_before, rows_before = read_progress(run_dir)
    steps_before = progress_steps(run_dir)
    config_before = (run_dir / "config.yaml").read_bytes()

    result = run_cli("train", "--resume", run_dir, "--no-progress")
    assert_ok(result)
    assert f"rcdpr-train: finished: {run_dir}" in result.stdout

    model = PPO.load(run_dir / "model.zip", device="cpu")
    assert model.num_timesteps >= INTERRUPT_TARGET
    entry = latest(run_dir)
    assert entry["step"] > stopped_at and entry["step"] == model.num_timesteps
    assert (run_dir / "checkpoints" / entry["model"]).is_file()
    assert (run_dir / "config.yaml").read_bytes() == config_before  # written once, at the start

    # progress.csv continues: the rows written before the interruption are kept, in front
    header, rows = read_progress(run_dir)
    assert set(header_before) <= set(header)
    steps = progress_steps(run_dir)
    assert steps[: len(steps_before)] == steps_before
    for old, new in zip(rows_before, rows, strict=False):
        assert {k: new[k] for k in header_before} == old
    resumed = steps[len(steps_before) :]
    assert resumed and min(resumed) > max(steps_before)
    assert max(resumed) > stopped_at and max(resumed) >= INTERRUPT_TARGET
    assert resumed == sorted(resumed)
    # a second TensorBoard event file for the resumed part
    assert len(list((run_dir / "tb").glob("events.out.tfevents.*"))) == 2

    # resuming a finished run does nothing (and rewrites nothing)
    before = snapshot(run_dir)
    again = run_cli("train", "--resume", run_dir, "--no-progress")
    assert_ok(again)
    assert '"status": "already complete"' in again.stdout
    assert snapshot(run_dir) == before


@pytest.mark.parametrize("lost", [("model.zip",), ("obs_norm.npz",), ("model.zip", "obs_norm.npz")])
def test_resume_completes_a_final_save_that_was_killed(
    shared_run: Run, tmp_path: Path, lost: tuple[str, ...]
) -> None:
    """A kill during the final save leaves the last checkpoint complete and the policy
    files missing (or stale): ``--resume`` writes them again from that checkpoint."""
    run_dir = tmp_path / "run"
    shutil.copytree(shared_run.run_dir, run_dir)
    for name in lost:
        (run_dir / name).unlink()
    assert_ok(run_cli("train", "--resume", run_dir))
    assert (run_dir / "model.zip").is_file() and (run_dir / "obs_norm.npz").is_file()
    restored = PPO.load(run_dir / "model.zip")
    checkpoint = PPO.load(run_dir / "checkpoints" / latest(run_dir)["model"])
    assert _state_dicts_equal(restored, checkpoint)
    assert restored.num_timesteps == latest(run_dir)["step"]
    LearnedPolicy.load(run_dir)  # and rcdpr-eval can load it
