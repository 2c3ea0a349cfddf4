"""Run folders lose nothing: a new run never writes into a folder of someone else's files,
a run that failed before its first checkpoint can be resumed (it starts over), killed
writes leave no temporaries behind a resume, and a resumed run keeps its evaluations."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
import yaml

import rcdpr_train.report.evaluate as evaluate_module
from rcdpr_train.checkpoints import remove_stale_temporaries
from rcdpr_train.config import load_train_config
from tests.train.train_cli_testlib import (
    TINY,
    Run,
    assert_ok,
    assert_one_line_error,
    run_cli,
    snapshot,
)


def _eval_config() -> SimpleNamespace:
    """The fields of a training config that evaluation during training reads."""
    return SimpleNamespace(
        task="balance",
        algo="ppo",
        env={},
        eval_episodes=1,
        eval_seed=0,
        eval_baselines=(),
        residual=None,
        best_payload_err_ratio=None,
    )


def test_a_new_run_refuses_a_folder_of_other_files(tmp_path: Path) -> None:
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "model.zip").write_bytes(b"my own model")
    before = snapshot(folder)
    result = run_cli(
        "train", "--config", "demo", *TINY, "-o", "total_timesteps=64", "--run-dir", folder
    )
    assert_one_line_error(result, "rcdpr-train", "is not empty and holds no run")
    assert snapshot(folder) == before


def test_a_new_run_takes_a_folder_left_by_a_kill_while_writing_its_config(
    tmp_path: Path,
) -> None:
    """A kill during the very first write leaves only the config's temporary: no run to
    resume, so the same command must be able to start it again (found by the kill test)."""
    folder = tmp_path / "killed"
    folder.mkdir()
    (folder / ".config.yaml.k1ll3d.yaml").write_text("train: {tas")
    result = run_cli(
        "train", "--config", "demo", *TINY, "-o", "total_timesteps=64", "--run-dir", folder
    )
    assert_ok(result)
    assert (folder / "config.yaml").is_file() and (folder / "model.zip").is_file()
    assert not list(folder.glob(".config.yaml.*"))


def test_resume_of_a_run_that_failed_before_its_first_checkpoint_starts_over(
    tmp_path: Path,
) -> None:
    """What a failure before the first checkpoint leaves: the config and nothing else."""
    run_dir = tmp_path / "failed"
    run_dir.mkdir()
    cfg = load_train_config("demo", [*TINY[1::2], "total_timesteps=256", "checkpoint_every=128"])
    (run_dir / "config.yaml").write_text(yaml.safe_dump({"train": cfg.to_dict()}))
    result = run_cli("train", "--resume", run_dir)
    assert_ok(result)
    assert "starting over" in result.stdout
    assert (run_dir / "model.zip").is_file() and (run_dir / "checkpoints" / "latest.json").is_file()


def test_resume_removes_temporaries_of_killed_writes(shared_run: Run, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    shutil.copytree(shared_run.run_dir, run_dir)
    stale = [
        run_dir / ".model.zip.k3j2h1.zip",
        run_dir / ".obs_norm.npz.aa11bb.npz",
        run_dir / "checkpoints" / ".step_1024.zip.q9w8e7.zip",
        run_dir / "checkpoints" / ".latest.json.zz99yy.json",
    ]
    kept = run_dir / ".notes"  # not a temporary of ours
    for path in [*stale, kept]:
        path.write_bytes(b"partial")
    assert sorted(remove_stale_temporaries(run_dir)) == sorted(stale)
    assert kept.exists() and not any(p.exists() for p in stale)
    for path in stale:
        path.write_bytes(b"partial")
    assert_ok(run_cli("train", "--resume", run_dir))
    assert kept.exists() and not any(p.exists() for p in stale)


def test_evaluations_before_the_resumed_checkpoint_are_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The first evaluation after a resume at step 250 keeps the entries of steps 100 and
    199 and drops the one of step 300 (after the checkpoint: lost with the killed part)."""
    entries = [{"num_timesteps": s, "policies": {"ppo": {"s": s}}} for s in (100, 199, 300)]
    (tmp_path / "eval.json").write_text(json.dumps(entries))
    monkeypatch.setattr(evaluate_module, "evaluate", lambda *args, **kwargs: [])
    monkeypatch.setattr(evaluate_module, "summarize", lambda stats: {"new": True})
    cfg = _eval_config()
    run = evaluate_module.evaluation_during_training(cfg, tmp_path, venv=None)
    run(SimpleNamespace(num_timesteps=250))
    steps = [e["num_timesteps"] for e in json.loads((tmp_path / "eval.json").read_text())]
    assert steps == [100, 199, 250]


class _SavedModel:
    """A model that notes the step at which it was saved (as best/) in ``saved``."""

    def __init__(self, step: int, saved: list[int]) -> None:
        self.num_timesteps, self.saved = step, saved

    def save(self, path: Path) -> None:
        self.saved.append(self.num_timesteps)
        Path(path).write_bytes(b"model")


def test_the_best_evaluated_policy_is_kept_in_best(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``best/`` follows the highest mean episode reward on the tuning seeds, across a
    resume (the earlier entries of eval.json count), and is a loadable run folder."""
    (tmp_path / "config.yaml").write_text("train: {task: balance}\n")
    previous = [{"num_timesteps": 100, "policies": {"ppo": {"episode_reward_mean": 100.0}}}]
    (tmp_path / "eval.json").write_text(json.dumps(previous))
    rewards = iter([50.0, 150.0, 120.0])
    monkeypatch.setattr(evaluate_module, "evaluate", lambda *args, **kwargs: [])
    monkeypatch.setattr(
        evaluate_module, "summarize", lambda stats: {"episode_reward_mean": next(rewards)}
    )
    saved: list[int] = []

    cfg = _eval_config()
    run = evaluate_module.evaluation_during_training(cfg, tmp_path, venv=None)
    for step in (200, 300, 400):
        run(_SavedModel(step, saved))
    assert saved == [300]  # 50 < 100 (before the resume), 150 is best, 120 is not
    best = json.loads((tmp_path / "best" / "best.json").read_text())
    assert best == {"num_timesteps": 300, "episode_reward_mean": 150.0}
    assert (tmp_path / "best" / "config.yaml").read_text() == "train: {task: balance}\n"
    assert (tmp_path / "best" / "obs_norm.npz").is_file()


def _entry(reward: float, ours: float, reference: float) -> dict[str, Any]:
    return {
        "num_timesteps": 0,
        "policies": {
            "ppo": {"episode_reward_mean": reward, "payload_pos_err_mean": ours},
            "fixed-frame": {"payload_pos_err_mean": reference},
        },
    }


def test_a_payload_error_bar_keeps_off_best_what_tracks_worse_than_it_allows() -> None:
    may_be_best = evaluate_module.may_be_best
    assert may_be_best(_entry(1.0, 0.0150, 0.010), 1.5, 0.010)  # 1.5x: on the bar
    assert not may_be_best(_entry(1.0, 0.0151, 0.010), 1.5, 0.010)
    # judged against the run's reference, not the one an entry recorded
    assert not may_be_best(_entry(1.0, 0.0151, 0.020), 1.5, 0.010)
    assert not may_be_best({"policies": {"ppo": {}}}, 1.5, 0.010)  # nothing to compare
    assert may_be_best(_entry(1.0, 1.0, 0.001), None, None)  # no bar


def test_best_is_the_highest_reward_within_the_payload_error_bar(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A later, higher-reward evaluation beyond the bar leaves ``best/`` where it was, and
    one beyond the bar before a resume sets no reward to beat."""
    # before the resume: 500 at 3x the run's reference error (it recorded a laxer one)
    before = {**_entry(500.0, 0.03, 0.05), "num_timesteps": 100}
    (tmp_path / "eval.json").write_text(json.dumps([before]))
    summaries = iter(  # in call order: the policy at 200, the reference once, then 300, 400
        [
            {"episode_reward_mean": 100.0, "payload_pos_err_mean": 0.012},
            {"payload_pos_err_mean": 0.010},
            {"episode_reward_mean": 200.0, "payload_pos_err_mean": 0.016},
            {"episode_reward_mean": 150.0, "payload_pos_err_mean": 0.014},
        ]
    )
    monkeypatch.setattr(evaluate_module, "evaluate", lambda *args, **kwargs: [])
    monkeypatch.setattr(evaluate_module, "summarize", lambda stats: next(summaries))
    cfg = SimpleNamespace(
        **{
            **vars(_eval_config()),
            "eval_baselines": ("fixed-frame",),
            "best_payload_err_ratio": 1.5,
        }
    )
    run = evaluate_module.evaluation_during_training(cfg, tmp_path, venv=None)
    saved: list[int] = []

    for step in (200, 300, 400):
        run(_SavedModel(step, saved))
    # 500 (3x the reference's error) and 200 (1.6x) are beyond the bar: 100, then 150
    assert saved == [200, 400]
    assert json.loads((tmp_path / "best" / "best.json").read_text())["num_timesteps"] == 400


@pytest.mark.slow
@pytest.mark.cli
def test_a_run_with_evaluations_writes_a_best_folder_rcdpr_eval_loads(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    evaluated = ("-o", "eval_every=512", "-o", "eval_episodes=1", "-o", "eval_baselines=[]")
    assert_ok(
        run_cli(
            "train",
            "--config",
            "demo",
            *TINY,
            *evaluated,
            "-o",
            "total_timesteps=1536",
            "--run-dir",
            run_dir,
        )
    )
    best = json.loads((run_dir / "best" / "best.json").read_text())
    history = json.loads((run_dir / "eval.json").read_text())
    rewards = {e["num_timesteps"]: e["policies"]["ppo"]["episode_reward_mean"] for e in history}
    assert best["episode_reward_mean"] == max(rewards.values()) == rewards[best["num_timesteps"]]
    out = tmp_path / "eval"
    assert_ok(run_cli("eval", "--policy", run_dir / "best", "--episodes", 1, "--out", out))
    assert (out / "results.json").is_file()
