"""``rcdpr-bench --checkpoint``: which policy of a run the bench evaluates and ships."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from rcdpr_train.config import load_train_config
from rcdpr_train.report import bench


def _run_folder(root: Path) -> Path:
    """A run folder whose final and best/ policies differ (files of distinct contents)."""
    run = root / "run"
    for name, text in {
        "config.yaml": "final config",
        "model.zip": "final model",
        "obs_norm.npz": "final norm",
        "eval.json": "the run's evaluations",
        "tb/progress.csv": "the run's log",
        "checkpoints/model_400_steps.zip": "a checkpoint",
        "best/config.yaml": "best config",
        "best/model.zip": "best model",
        "best/obs_norm.npz": "best norm",
        "best/best.json": "when best/ was chosen",
    }.items():
        (run / name).parent.mkdir(parents=True, exist_ok=True)
        (run / name).write_text(text)
    return run


def _files(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in folder.iterdir()}


@pytest.mark.parametrize("checkpoint", bench.CHECKPOINTS)
def test_ship_copies_the_evaluated_policy_and_the_run_record(
    tmp_path: Path, checkpoint: str
) -> None:
    run = _run_folder(tmp_path)
    bench.ship(run, tmp_path / "shipped", checkpoint)
    kind = "best" if checkpoint == "best" else "final"
    expected = {
        "config.yaml": f"{kind} config",
        "model.zip": f"{kind} model",
        "obs_norm.npz": f"{kind} norm",
        "eval.json": "the run's evaluations",
        "progress.csv": "the run's log",
    }
    if checkpoint == "best":
        expected["best.json"] = "when best/ was chosen"
    assert _files(tmp_path / "shipped") == expected


def test_shipping_the_final_policy_over_a_best_leaves_no_best_record(tmp_path: Path) -> None:
    run = _run_folder(tmp_path)
    bench.ship(run, tmp_path / "shipped", "best")
    bench.ship(run, tmp_path / "shipped", "final")
    assert "best.json" not in _files(tmp_path / "shipped")
    assert _files(tmp_path / "shipped")["model.zip"] == "final model"


def test_the_identity_is_the_evaluated_model(tmp_path: Path) -> None:
    run = _run_folder(tmp_path)
    cfg = load_train_config("balance_mappo", [])
    for checkpoint, text in (("final", "final model"), ("best", "best model")):
        identity = bench.trained_identity(bench.policy_dir(run, checkpoint), cfg)
        assert identity["model_sha256"] == hashlib.sha256(text.encode()).hexdigest()
    (run / "best" / "model.zip").unlink()
    with pytest.raises(bench.BenchError, match="evaluated no checkpoint"):
        bench.trained_identity(bench.policy_dir(run, "best"), cfg)


def test_which_recipes_keep_best() -> None:
    """best/ exists only where the recipe evaluates checkpoints within its budget."""
    assert bench.writes_best(load_train_config("unknown_load_mappo", []))
    assert not bench.writes_best(load_train_config("demo", []))  # eval_episodes 0
    short = load_train_config("unknown_load_mappo", ["total_timesteps=200000"])
    assert not bench.writes_best(short)  # eval_every 400k beyond the budget
