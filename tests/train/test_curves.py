"""Tests for rcdpr_train.report.curves (``rcdpr-curves``) on synthetic run folders; nothing
is trained.

The runs are written with known numbers: three seeds of a tension-balance cost linear in
env steps, ``c_s(x) = C0[s] + K x``, so that linear interpolation is exact and the mean
across seeds at any grid point is ``mean(C0) + K x``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from rcdpr_env.envs.tasks import make_task_config
from rcdpr_train.report.curves import (
    aggregate,
    final_results,
    find_runs,
    group_runs,
    load_run,
    main,
    make_curves,
    markdown_table,
    run_label,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
C0 = (0.5, 0.6, 0.7)  # cost offset per seed
K = -1e-5  # cost slope per env step
ROWS = 20
ENV_STEPS_PER_ROW = 512  # 4 envs x 128 steps
BALANCE_WEIGHT = make_task_config("balance").weight("tension_balance")  # task defaults
FORMATION_WEIGHT = make_task_config("formation").weight("formation")


def env_steps() -> np.ndarray:
    return ENV_STEPS_PER_ROW * np.arange(1, ROWS + 1, dtype=float)


def write_run(
    folder: Path,
    *,
    task: str = "balance",
    mode: str = "shared",
    seed: int = 0,
    env: dict[str, Any] | None = None,
    rows: Sequence[dict[str, float]] = (),
    evals: list[dict[str, Any]] | None = None,
    algo: str | None = "ppo",
) -> Path:
    """A run folder: ``config.yaml``, ``tb/progress.csv`` (``rows``), optional ``eval.json``."""
    (folder / "tb").mkdir(parents=True)
    train: dict[str, Any] = {"task": task, "mode": mode, "seed": seed, "env": env or {}}
    if algo is not None:
        train["algo"] = algo
    (folder / "config.yaml").write_text(yaml.safe_dump({"train": train}))
    keys = sorted({k for row in rows for k in row})
    lines = [",".join(keys)]
    lines += [",".join("" if k not in r else repr(float(r[k])) for k in keys) for r in rows]
    (folder / "tb" / "progress.csv").write_text("\n".join(lines) + "\n")
    if evals is not None:
        (folder / "eval.json").write_text(json.dumps(evals))
    return folder


def balance_rows(seed: int, drones: int = 8, weight: float = BALANCE_WEIGHT) -> list[dict]:
    """Linear cost ``C0[seed] + K x``; wall time ``x / (100 (seed + 1))`` s; length 50 + x/100."""
    x = env_steps()
    return [
        {
            "time/total_timesteps": xi * drones,
            "time/time_elapsed": xi / (100.0 * (seed + 1)),
            "reward_terms/tension_balance": -(C0[seed] + K * xi) * weight,
            "rollout/ep_len_mean": 50.0 + xi / 100.0 + seed,
        }
        for xi in x
    ]


def balance_evals(seed: int, drones: int = 8) -> list[dict[str, Any]]:
    """Evaluations at 4096 and 8192 env steps, 0.01 below the logged cost; fixed-frame
    baseline at 0.28, 400 steps."""
    baseline = {"tension_balance_cost_mean": 0.28, "formation_err_mean": 0.01, "steps_mean": 400}
    return [
        {
            "num_timesteps": steps * drones,
            "policies": {
                "ppo": {
                    "tension_balance_cost_mean": C0[seed] + K * steps - 0.01,
                    "formation_err_mean": 0.02,
                    "steps_mean": 100.0 * (k + 1) + seed,
                },
                "fixed-frame": baseline,
            },
        }
        for k, steps in enumerate((4096, 8192))
    ]


@pytest.fixture
def runs_root(tmp_path: Path) -> Path:
    """``runs/``: balance seeds 0-2 (shared, with eval.json) and one formation run (single)."""
    root = tmp_path / "runs"
    for seed in range(3):
        name = f"balance_shared-seed{seed}" if seed < 2 else "balance_shared_s2"
        write_run(
            root / "sweep" / name, seed=seed, rows=balance_rows(seed), evals=balance_evals(seed)
        )
    x = env_steps()
    err = 0.2 - 1e-6 * x  # formation error [m]; the term is -err / 0.1 m, times the weight
    write_run(
        root / "formation_single-20250101-120000",
        task="formation",
        mode="single",
        algo=None,
        rows=[
            {
                "time/total_timesteps": xi,
                "time/time_elapsed": xi / 100.0,
                "reward_terms/formation": -e / 0.1 * FORMATION_WEIGHT,
                "rollout/ep_len_mean": 300.0,
            }
            for xi, e in zip(x, err, strict=True)
        ],
    )
    (root / "not_a_run").mkdir()
    return root


def test_find_and_group_by_task_label_and_seed(runs_root: Path) -> None:
    paths = find_runs([runs_root])
    assert len(paths) == 4
    groups = group_runs(load_run(p) for p in paths)
    assert list(groups) == ["balance-ppo-shared", "formation-ppo-single"]
    assert [r.seed for r in groups["balance-ppo-shared"]] == [0, 1, 2]
    assert [r.seed for r in groups["formation-ppo-single"]] == [0]


def test_group_by_config_name_strips_seed_and_timestamp(runs_root: Path) -> None:
    groups = group_runs(load_run(p, "config_name") for p in find_runs([runs_root]))
    assert list(groups) == ["balance_shared", "formation_single"]
    assert [r.seed for r in groups["balance_shared"]] == [0, 1, 2]
    assert run_label(Path("gap-seed3"), {}, "config_name") == "gap"
    assert run_label(Path("seed3"), {}, "config_name") == "seed3"  # nothing left: kept


def test_repeated_seed_warns(tmp_path: Path) -> None:
    for name in ("a", "b"):
        write_run(tmp_path / name, rows=balance_rows(0))
    with pytest.warns(UserWarning, match="seed"):
        groups = group_runs(load_run(p) for p in find_runs([tmp_path]))
    assert len(groups["balance-ppo-shared"]) == 2


def test_env_steps_in_shared_and_single_mode(tmp_path: Path, runs_root: Path) -> None:
    shared = load_run(runs_root / "sweep" / "balance_shared-seed0")
    np.testing.assert_allclose(shared.env_steps, env_steps())  # drone steps / 8
    assert shared.num_drones == 8
    np.testing.assert_allclose(shared.cost, C0[0] + K * env_steps())
    single = load_run(runs_root / "formation_single-20250101-120000")
    np.testing.assert_allclose(single.env_steps, env_steps())  # as logged
    np.testing.assert_allclose(single.cost, 0.2 - 1e-6 * env_steps())  # metres
    # num_drones and the reward weight from the run's env overrides
    env = {"num_drones": 4, "reward_weights": {"tension_balance": 4.0}}
    run = load_run(write_run(tmp_path / "four", env=env, rows=balance_rows(1, 4, 4.0)))
    assert (run.num_drones, run.weight) == (4, 4.0)
    np.testing.assert_allclose(run.env_steps, env_steps())
    np.testing.assert_allclose(run.cost, C0[1] + K * env_steps())
    # eval.json steps are converted the same way, wall time interpolated from the log
    evals = shared.evals
    assert [e.env_steps for e in evals] == [4096.0, 8192.0]
    assert evals[0].wall_min == pytest.approx(4096.0 / 100.0 / 60.0)
    assert shared.baselines == {"fixed-frame": (0.28, 400.0)}


def test_an_ars_runs_cost_is_read_at_the_weights_its_search_logged(tmp_path: Path) -> None:
    """``ars.reward_weights`` rescale the logged terms (the search's objective): the cost
    divides by the weight the term was logged with, not the task's."""
    err = 0.05 - 1e-6 * env_steps()
    folder = write_run(
        tmp_path / "ars",
        task="formation",
        algo="ars",
        rows=[
            {
                "time/total_timesteps": 8 * xi,
                "time/time_elapsed": xi / 100.0,
                "reward_terms/formation": -e / 0.1 * 3.0,
                "rollout/ep_len_mean": 400.0,
            }
            for xi, e in zip(env_steps(), err, strict=True)
        ],
    )
    config = yaml.safe_load((folder / "config.yaml").read_text())
    config["train"]["ars"] = {"reward_weights": {"formation": 3.0, "tracking": 5.0}}
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    run = load_run(folder)
    assert run.weight == 3.0 != FORMATION_WEIGHT
    np.testing.assert_allclose(run.cost, err)


def test_wall_time_is_summed_over_resumes(tmp_path: Path) -> None:
    rows = [
        {"time/total_timesteps": 8.0 * s, "time/time_elapsed": t}
        for s, t in ((512, 10), (1024, 20), (1536, 30), (1024, 5), (1536, 15), (2048, 25))
    ]  # resumed from the checkpoint at 512 env steps, 30 s in
    run = load_run(write_run(tmp_path / "resumed", rows=rows))
    np.testing.assert_allclose(run.env_steps, [512, 1024, 1536, 2048])
    np.testing.assert_allclose(run.wall_min * 60.0, [10, 35, 45, 55])


def test_aggregate_mean_and_band_at_grid_points(runs_root: Path) -> None:
    runs = group_runs(load_run(p) for p in find_runs([runs_root]))["balance-ppo-shared"]
    curve = aggregate([(r.env_steps, r.cost) for r in runs], points=50)
    assert curve is not None
    assert curve.x[0] == env_steps()[0] and curve.x[-1] == env_steps()[-1]
    np.testing.assert_allclose(curve.mean, np.mean(C0) + K * curve.x)
    np.testing.assert_allclose(curve.lo, min(C0) + K * curve.x)
    np.testing.assert_allclose(curve.hi, max(C0) + K * curve.x)
    # against wall time: seed s runs at rate 100 (s + 1) env steps/s, so x = rate * t
    curve = aggregate([(r.wall_min, r.cost) for r in runs], points=50)
    assert curve is not None
    t_s = curve.x * 60.0
    expected = np.mean([C0[s] + K * 100.0 * (s + 1) * t_s for s in range(3)], axis=0)
    np.testing.assert_allclose(curve.mean, expected)
    # the grid spans only what every seed covers: from seed 0's first row (the slowest)
    # to seed 2's last (the fastest, 300 env steps/s)
    assert curve.x[0] == pytest.approx(env_steps()[0] / 100.0 / 60.0)
    assert curve.x[-1] == pytest.approx(env_steps()[-1] / 300.0 / 60.0)


def test_aggregate_uses_the_common_range() -> None:
    a = (np.array([0.0, 10.0]), np.array([0.0, 10.0]))  # y = x
    b = (np.array([5.0, 20.0]), np.array([1.0, 1.0]))  # y = 1
    curve = aggregate([a, b], points=6)
    assert curve is not None
    np.testing.assert_allclose(curve.x, np.linspace(5.0, 10.0, 6))
    np.testing.assert_allclose(curve.mean, (curve.x + 1.0) / 2.0)
    assert (
        aggregate([(np.array([0.0, 1.0]), np.ones(2)), (np.array([2.0, 3.0]), np.ones(2))]) is None
    )


def test_final_values_and_table(runs_root: Path) -> None:
    groups = group_runs(load_run(p) for p in find_runs([runs_root]))
    results = {r.label: r for r in final_results(groups)}
    bal = results["balance-ppo-shared"]
    tail = env_steps()[-2:].mean()  # last 10 % of 20 rows
    per_seed = np.array(C0) + K * tail
    assert bal.seeds == (0, 1, 2)
    assert bal.env_steps == pytest.approx(env_steps()[-1])
    wall = np.mean([env_steps()[-1] / (100.0 * (s + 1)) / 60.0 for s in range(3)])
    assert bal.wall_min == pytest.approx(wall)
    assert bal.cost[:2] == pytest.approx((per_seed.mean(), per_seed.std()))
    assert bal.cost[2] == 3
    eval_cost = np.array(C0) + K * 8192 - 0.01  # last evaluation, per seed
    assert bal.eval_cost[:2] == pytest.approx((eval_cost.mean(), eval_cost.std()))
    assert bal.eval_steps[0] == pytest.approx(201.0)
    ep_len = 50.0 + tail / 100.0 + np.arange(3)
    assert bal.ep_len[:2] == pytest.approx((ep_len.mean(), ep_len.std()))
    assert bal.baselines == {"fixed-frame": (0.28, 400.0)}
    form = results["formation-ppo-single"]
    assert form.cost[0] == pytest.approx(0.2 - 1e-6 * tail)
    assert form.eval_cost[2] == 0

    table = markdown_table(list(results.values()))
    row = next(line for line in table.splitlines() if line.startswith("| balance-ppo-shared"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "3"
    assert cells[2] == f"{env_steps()[-1]:,.0f}"
    assert cells[4] == f"{per_seed.mean():.4g} ± {per_seed.std():.2g}"
    assert cells[5] == f"{eval_cost.mean():.4g} ± {eval_cost.std():.2g}"
    assert "fixed-frame: cost 0.28, episode length 400" in table
    form_row = next(line for line in table.splitlines() if line.startswith("| formation"))
    assert "| – |" in form_row  # no eval.json


def test_cli_writes_figures_and_table(runs_root: Path, tmp_path: Path) -> None:
    out = tmp_path / "figures"
    assert main([str(runs_root / "sweep"), str(runs_root), "--out", str(out)]) == 0
    for task in ("balance", "formation"):
        png = out / f"learning_{task}.png"
        assert png.is_file() and png.stat().st_size > 10_000
        assert png.read_bytes()[:8] == PNG_SIGNATURE
    text = (out / "learning_curves.md").read_text()
    assert "| balance-ppo-shared | 3 |" in text and "| formation-ppo-single | 1 |" in text


def test_make_curves_with_config_name_labels(runs_root: Path, tmp_path: Path) -> None:
    written = make_curves([runs_root], tmp_path / "out", label_from="config_name", points=20)
    assert {p.name for p in written} == {
        "learning_balance.png",
        "learning_formation.png",
        "learning_curves.md",
    }
    assert "| balance_shared | 3 |" in (tmp_path / "out" / "learning_curves.md").read_text()


def test_no_runs_is_a_clear_error(
    tmp_path: Path, runs_root: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = runs_root / "not_a_run"
    with pytest.raises(ValueError, match="no run folders"):
        find_runs([empty])
    with pytest.raises(ValueError, match="does not exist"):
        find_runs([tmp_path / "missing"])
    assert main([str(empty), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rcdpr-curves: error: no run folders") and str(empty) in err
    assert not (tmp_path / "o").exists()
    with pytest.raises(SystemExit):
        main([str(empty)])  # --out is required


def test_warns_when_logged_and_evaluated_costs_disagree(tmp_path: Path) -> None:
    """A reward weight changed since training rescales the logged cost: a warning."""
    rows = balance_rows(0, weight=4.0 * BALANCE_WEIGHT)  # trained with 4x today's default
    evals = balance_evals(0)
    folder = write_run(tmp_path / "old_weight", rows=rows, evals=evals)
    with pytest.warns(UserWarning, match="weight"):
        run = load_run(folder)
    assert run.cost[0] == pytest.approx(4.0 * (C0[0] + K * env_steps()[0]))


def test_missing_cost_column_gives_nan_not_crash(tmp_path: Path) -> None:
    rows = [{"time/total_timesteps": 8.0 * x, "time/time_elapsed": 1.0 + x} for x in (1, 2)]
    run = load_run(write_run(tmp_path / "bare", rows=rows))
    assert all(math.isnan(c) for c in run.cost)
    (result,) = final_results({"g": [run]})
    assert result.cost[2] == 0


def test_reward_metric_reads_the_logged_and_evaluated_episode_reward(tmp_path: Path) -> None:
    """``--metric reward``: the log's ``rollout/ep_rew_mean`` as it is (no term weight) and
    the evaluations' ``episode_reward_mean``, in files of their own beside the cost's."""
    rows = [
        {**row, "rollout/ep_rew_mean": 100.0 + 0.01 * row["time/total_timesteps"] / 8}
        for row in balance_rows(0)
    ]
    evals = balance_evals(0)
    for k, entry in enumerate(evals):
        entry["policies"]["ppo"]["episode_reward_mean"] = 500.0 + k
        entry["policies"]["fixed-frame"] = {"episode_reward_mean": 170.0, "steps_mean": 400}
    folder = write_run(tmp_path / "runs" / "balance_shared-seed0", rows=rows, evals=evals)
    run = load_run(folder, metric="reward")
    np.testing.assert_allclose(run.cost, 100.0 + 0.01 * env_steps())
    assert [e.cost for e in run.evals] == [500.0, 501.0]
    assert run.baselines == {"fixed-frame": (170.0, 400.0)}
    assert load_run(folder).cost[0] == pytest.approx(C0[0] + K * env_steps()[0])  # the cost

    out = tmp_path / "out"
    assert main([str(tmp_path / "runs"), "--out", str(out), "--metric", "reward"]) == 0
    assert (out / "learning_balance_reward.png").read_bytes()[:8] == PNG_SIGNATURE
    table = (out / "learning_curves_reward.md").read_text()
    assert "## balance (reward: episode reward)" in table
    assert "fixed-frame: reward 170, episode length 400" in table
    assert not (out / "learning_curves.md").exists()
    with pytest.raises(ValueError, match="metric must be one of"):
        load_run(folder, metric="return")
