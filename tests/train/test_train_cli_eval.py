"""``rcdpr-eval``: every baseline and a trained policy side by side, tables, plots, video."""

from __future__ import annotations

import csv
import json
import math
import subprocess
from pathlib import Path

import pytest
from train_cli_testlib import (
    REPO,
    TIMEOUT_S,
    Run,
    assert_ok,
    cli_command,
    cli_env,
    console_script,
    run_cli,
)

BASELINES = ("zero", "fixed-frame", "shrink-bloom", "greedy")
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
def test_every_baseline_and_a_trained_policy_side_by_side(shared_run: Run, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    policies = [*BASELINES, str(shared_run.run_dir)]
    args = [arg for p in policies for arg in ("--policy", p)]
    result = _eval(*args, "--task", "balance", "--episodes", 1, "--seed", 7, "--out", out)
    assert_ok(result)
    labels = [*BASELINES, shared_run.run_dir.name]

    # results.json: the run's settings, then one summary per policy, in the given order
    data = json.loads((out / "results.json").read_text())
    assert data["meta"] == {"task": "balance", "episodes": 1, "seed": 7, "env_overrides": {}}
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

    # results.md: a Markdown table, one row per policy (also printed)
    md = (out / "results.md").read_text().splitlines()
    assert md[0].startswith("| policy | episode_reward |") and md[1].startswith("|---")
    assert [line.split("|")[1].strip() for line in md[2:]] == labels
    assert md[0] in result.stdout

    # one episode plot per policy
    for label in labels:
        png = out / f"episode_{label}.png"
        assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 5_000, label
    assert not list(out.glob("*.mp4"))  # no --video, no video


@pytest.mark.slow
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
