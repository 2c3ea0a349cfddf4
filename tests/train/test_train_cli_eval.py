"""``rcdpr-eval``: every baseline and a trained policy side by side, tables, plots, video;
a trained policy is evaluated in its training configuration (and so are the baselines)."""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml

from rcdpr_agents.baselines import baselines_for
from rcdpr_agents.learned import ALGORITHMS, LearnedPolicy, PolicyLoadError
from rcdpr_train.cli import eval_main
from rcdpr_train.report import evaluate as evaluate_module
from rcdpr_train.report.evaluate import config_differences, merge_overrides, overrides_note
from tests.train.train_cli_testlib import (
    REPO,
    TIMEOUT_S,
    Run,
    assert_ok,
    assert_one_line_error,
    cli_command,
    cli_env,
    console_script,
    run_cli,
)

METRIC_KEYS = (
    "episode_reward_mean",
    "episode_reward_std",
    "tension_balance_cost_mean",
    "tension_balance_cost_std",
    "min_tension_margin_mean",
    "payload_pos_err_mean",
    "formation_err_mean",
    "terminations",
)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _eval(*args: object) -> subprocess.CompletedProcess:
    """``rcdpr-eval ARGS`` through the installed console script when there is one."""
    script = console_script("rcdpr-eval")
    command = [str(script), *map(str, args)] if script else cli_command("eval", *args)
    return subprocess.run(
        command,
        cwd=REPO,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )


@pytest.mark.slow
@pytest.mark.cli
def test_every_baseline_and_a_trained_policy_side_by_side(shared_run: Run, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    baselines = baselines_for("balance")  # every baseline but those of other tasks
    policies = [*baselines, str(shared_run.run_dir)]
    args = [arg for p in policies for arg in ("--policy", p)]
    result = _eval(*args, "--task", "balance", "--episodes", 1, "--seed", 7, "--out", out)
    assert_ok(result)
    labels = [*baselines, shared_run.run_dir.name]

    # results.json: the run's settings, then one summary per policy, in the given order
    data = json.loads((out / "results.json").read_text())
    assert data["meta"] == {
        "task": "balance",
        "episodes": 1,
        "seed": 7,
        "env_overrides": {},
        # demo: the task's defaults but the offset interface; the baselines keep the rates
        "policy_env_overrides": {
            **{label: {} for label in baselines},
            shared_run.run_dir.name: {"action_mode": "offset"},
        },
        "env_differences": {shared_run.run_dir.name: {}},
    }
    assert list(data["policies"]) == labels
    for label, summary in data["policies"].items():
        for key in METRIC_KEYS:
            assert key in summary, (label, key)
        assert summary["episodes"] == 1
        for key, value in summary.items():
            if key.endswith("_std"):
                assert value == 0.0, (label, key)  # one episode
            elif key != "terminations":
                assert math.isfinite(value), (label, key)
        assert 1 <= summary["steps_mean"] <= 400
        assert sum(summary["terminations"].values()) == 1
        assert summary["tension_balance_cost_mean"] >= 0.0
        assert summary["payload_pos_err_mean"] >= 0.0 and summary["formation_err_mean"] >= 0.0
    # the baselines really differ (the same seed, different behaviour)
    rewards = {s["episode_reward_mean"] for s in data["policies"].values()}
    assert len(rewards) > 1

    # results.csv: a header and one row per policy, the same numbers as the JSON
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["policy"] for r in rows] == labels
    for row in rows:
        summary = data["policies"][row["policy"]]
        assert int(row["episodes"]) == 1
        for key in METRIC_KEYS[:-1]:
            assert float(row[key]) == pytest.approx(summary[key], rel=1e-12), (row["policy"], key)
        ends = dict(item.split("=") for item in row["terminations"].split(";"))
        assert {k: int(v) for k, v in ends.items()} == summary["terminations"]

    # episodes.csv: one row per policy and episode, the summaries' inputs
    with open(out / "episodes.csv", newline="") as fh:
        episodes = list(csv.DictReader(fh))
    assert [(r["policy"], int(r["seed"])) for r in episodes] == [(label, 7) for label in labels]
    for row in episodes:
        summary = data["policies"][row["policy"]]
        assert float(row["episode_reward"]) == pytest.approx(summary["episode_reward_mean"])
        assert float(row["steps"]) == summary["steps_mean"]
        assert summary["terminations"] == {row["termination"]: 1}

    # results.md: a Markdown table, one row per policy (also printed)
    md = (out / "results.md").read_text().splitlines()
    assert md[0].startswith("| policy | episode_reward |") and md[1].startswith("|---")
    rows_md = [line for line in md[2:] if line.startswith("|")]
    assert [line.split("|")[1].strip() for line in rows_md] == labels
    assert md[0] in result.stdout
    # the note under the table: the learned policy ran in its training configuration
    assert f"{shared_run.run_dir.name}: action_mode=offset (as trained)" in md[-1]

    # one episode plot per policy
    for label in labels:
        png = out / f"episode_{label}.png"
        assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 5_000, label
    assert not list(out.glob("*.mp4"))  # no --video, no video


@pytest.mark.slow
@pytest.mark.cli
def test_video_of_a_policy(tmp_path: Path) -> None:
    import imageio.v2 as imageio

    out = tmp_path / "video"
    result = run_cli(
        "eval", "--policy", "zero", "--episodes", 1, "--seed", 1000, "--out", out, "--video"
    )
    assert_ok(result)
    video = out / "episode_zero.mp4"
    assert video.read_bytes()[4:8] == b"ftyp"  # an MP4 container
    steps = json.loads((out / "results.json").read_text())["policies"]["zero"]["steps_mean"]
    reader = imageio.get_reader(video)
    try:
        frames = reader.count_frames()
        first = reader.get_data(0)
        fps = reader.get_meta_data()["fps"]
    finally:
        reader.close()
    assert frames == int(steps)  # one rendered frame per env step
    assert fps == pytest.approx(20.0)
    assert first.ndim == 3 and first.shape[2] == 3 and first.std() > 1.0  # not a blank frame
    assert (out / "episode_zero.png").is_file()


# ---------------------------------------------------------------- training configuration
def _run_with(run: Run, target: Path, **train: Any) -> Path:
    """A copy of ``run`` whose ``config.yaml`` says it was trained with ``train`` settings
    (``env`` overrides that keep the spaces, such as ``max_rate``, or ``algo``)."""
    shutil.copytree(run.run_dir, target)
    config = yaml.safe_load((target / "config.yaml").read_text())
    config["train"].update(train)
    (target / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    return target


def _in_process(argv: list[Any], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = eval_main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_override_merging_and_differences() -> None:
    """-e goes on top of the training overrides: mappings key by key, system overrides by
    their key; a backend difference counts as a difference (harmless, but listed)."""
    trained = {
        "max_rate": 0.3,
        "reward_weights": {"tension_balance": 2.0},
        "system_overrides": ["backend=numba", "tension.solver=dual_newton"],
    }
    given = {"reward_weights": {"smoothness": 0.5}, "system_overrides": ["backend=python"]}
    merged = merge_overrides(trained, given)
    assert merged == {
        "max_rate": 0.3,
        "reward_weights": {"tension_balance": 2.0, "smoothness": 0.5},
        "system_overrides": ["tension.solver=dual_newton", "backend=python"],
    }
    assert merge_overrides(trained, {}) == trained
    assert merge_overrides(merged, given) == merged  # idempotent
    diff = config_differences("balance", trained, merge_overrides(trained, {"max_rate": 0.5}))
    assert diff == {"max_rate": {"evaluated": 0.5, "trained": 0.3}}
    diff = config_differences("balance", trained, merged)
    assert diff["system_overrides.backend"] == {"evaluated": "python", "trained": "numba"}
    assert diff["reward_weights.smoothness"]["evaluated"] == 0.5
    assert "max_rate" not in diff and "system_overrides.tension.solver" not in diff
    assert config_differences("balance", {"max_rate": 0.5}, {}) == {}  # 0.5 is the default
    note = overrides_note({"zero": {"max_rate": 0.5}, "run": {"max_rate": 0.5}}, {"run": diff})
    assert note.startswith("Env overrides per policy: zero: max_rate=0.5. run: max_rate=0.5 (")
    assert "evaluated at system_overrides.backend=python, trained at numba" in note
    assert overrides_note({"zero": {}, "run": {}}, {"run": {}}) == ""  # nothing to say


@pytest.mark.slow
@pytest.mark.cli
def test_a_policy_is_evaluated_in_its_training_configuration(
    shared_run: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Trained at max_rate 0.3: it and the baseline beside it run at 0.3 (every core built
    for the evaluation), results.json records it, and the note says 'as trained'."""
    run_dir = _run_with(shared_run, tmp_path / "slow-run", env={"max_rate": 0.3})
    built: list[float] = []

    class RecordingCore(evaluate_module.TransportCore):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            built.append(self.task.max_rate)

    monkeypatch.setattr(evaluate_module, "TransportCore", RecordingCore)
    out = tmp_path / "eval"
    table = evaluate_module.run_evaluation(["zero", str(run_dir)], "balance", {}, 1, 3, out)
    assert len(built) >= 3 and set(built) == {0.3}  # a probe, then one core per policy
    meta = json.loads((out / "results.json").read_text())["meta"]
    assert meta["env_overrides"] == {}
    assert meta["policy_env_overrides"] == {
        "zero": {"max_rate": 0.3},
        "slow-run": {"max_rate": 0.3},
    }
    assert meta["env_differences"] == {"slow-run": {}}
    note = "Env overrides per policy: zero: max_rate=0.3. slow-run: max_rate=0.3 (as trained).\n"
    md = (out / "results.md").read_text()
    assert md.endswith("\n\n" + note) and table.endswith(note)


@pytest.mark.slow
@pytest.mark.cli
def test_an_override_that_changes_the_training_configuration_is_reported(
    shared_run: Run, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = _run_with(shared_run, tmp_path / "slow-run", env={"max_rate": 0.3})
    out = tmp_path / "eval"
    argv = ["--policy", "zero", "--policy", run_dir, "-e", "max_rate=0.5", "--episodes", 1]
    code, stdout, stderr = _in_process([*argv, "--seed", 3, "--out", out], capsys)
    assert code == 0, stderr
    reported = (
        "slow-run: max_rate=0.5 (differs from training: evaluated at max_rate=0.5, trained at 0.3)"
    )
    md = (out / "results.md").read_text().splitlines()
    assert md[-1] == f"Env overrides per policy: zero: max_rate=0.5. {reported}."
    assert md[-2] == "" and md[-3].startswith("| slow-run |")  # under the table
    assert md[-1] in stdout  # also printed
    meta = json.loads((out / "results.json").read_text())["meta"]
    assert meta["env_overrides"] == {"max_rate": 0.5}
    assert meta["policy_env_overrides"] == {
        "zero": {"max_rate": 0.5},
        "slow-run": {"max_rate": 0.5},
    }
    assert meta["env_differences"] == {"slow-run": {"max_rate": {"evaluated": 0.5, "trained": 0.3}}}


def test_dotted_env_overrides_reach_nested_settings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``-e goal.changes=2`` sets one entry of the task's ``goal`` (as ``-o env.goal...``
    does for rcdpr-train); the other goal settings keep the task's values."""
    out = tmp_path / "eval"
    argv = ["--policy", "zero", "--task", "formation", "-e", "goal.changes=2", "--episodes", 1]
    code, _, stderr = _in_process([*argv, "--out", out], capsys)
    assert code == 0, stderr
    meta = json.loads((out / "results.json").read_text())["meta"]
    assert meta["env_overrides"] == {"goal": {"changes": 2}}


@pytest.mark.slow
@pytest.mark.cli
def test_policies_trained_in_different_configurations(
    shared_run: Run, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Refused (the baselines would have no single configuration), unless -e sets the
    differing key; then each policy's difference from its training is reported."""
    run_a = _run_with(shared_run, tmp_path / "run-a", env={"max_rate": 0.3})
    run_b = _run_with(shared_run, tmp_path / "run-b", env={"max_rate": 0.4})
    out = tmp_path / "eval"
    argv = ["--policy", "zero", "--policy", run_a, "--policy", run_b, "--episodes", 1]
    code, _, stderr = _in_process([*argv, "--out", out], capsys)
    assert_one_line_error(
        (code, stderr), "rcdpr-eval", "max_rate: run-a=0.3, run-b=0.4", "separate calls", "-e"
    )
    assert not out.exists()  # refused before any episode
    code, _, stderr = _in_process([*argv, "-e", "max_rate=0.4", "--out", out], capsys)
    assert code == 0, stderr
    note = (out / "results.md").read_text().splitlines()[-1]
    assert note == (
        "Env overrides per policy: zero: max_rate=0.4. run-a: max_rate=0.4 (differs from "
        "training: evaluated at max_rate=0.4, trained at 0.3). run-b: max_rate=0.4 (as trained)."
    )


def test_the_algorithm_is_read_from_the_run_config(
    shared_run: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``train.algo`` picks the stable-baselines3 class (PPO when absent); an unknown one
    is a one-line PolicyLoadError."""
    import stable_baselines3

    assert ALGORITHMS == {"mappo": "PPO", "ppo": "PPO", "sac": "SAC"}
    unknown = _run_with(shared_run, tmp_path / "unknown", algo="trpo")
    with pytest.raises(
        PolicyLoadError, match=r"unknown algorithm 'trpo'; known: \['mappo', 'ppo', 'sac'\]"
    ):
        LearnedPolicy.load(unknown)
    loaded: list[Path] = []

    def fake_sac_load(path: Path, device: str = "auto", custom_objects: Any = None) -> Any:
        loaded.append(Path(path))
        return stable_baselines3.PPO.load(path, device=device)  # any model with the API

    monkeypatch.setattr(stable_baselines3.SAC, "load", fake_sac_load)
    sac = LearnedPolicy.load(_run_with(shared_run, tmp_path / "sac", algo="sac"))
    assert loaded == [tmp_path / "sac" / "model.zip"] and sac.shared
    LearnedPolicy.load(shared_run.run_dir)  # no algo key: PPO, not SAC
    assert len(loaded) == 1
