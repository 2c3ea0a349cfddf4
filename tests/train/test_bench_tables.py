"""The benchmark's tables: rliable's aggregates on known scores, and the tables in README.md
and docs/benchmark.md, which must say what the committed benchmark.json says."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rcdpr_train.report import bench
from tests.train.train_cli_testlib import REPO


def _rows(rewards: list[float], costs: list[float]) -> list[dict]:
    return [
        {
            "seed": 1000 + k,
            "episode_reward": r,
            "tension_balance_cost": c,
            "termination": "time_limit",
        }
        for k, (r, c) in enumerate(zip(rewards, costs, strict=True))
    ]


COST = bench.Cost("tension_balance_cost", "tension-balance cost")


def test_aggregates_of_known_scores() -> None:
    """A recipe better on every seed: probability of improvement 1 (a tie 0.5); the IQM is
    the mean of the middle half; intervals hold their point and stay in the data's range."""
    pytest.importorskip("rliable")  # the bench extra: not in the RLlib venv
    recipe = [_rows([10, 12, 14, 16], [0.1, 0.1, 0.1, 0.1]), _rows([11, 13, 15, 17], [0.2] * 4)]
    worse = [_rows([1, 2, 3, 4], [0.5] * 4)]
    tied = [_rows([11, 13, 15, 17], [0.1, 0.2, 0.1, 0.2])]
    aggregates, improvement = bench.aggregate(
        {"mine": recipe, "worse": worse, "tied": tied}, "mine", COST, reps=300
    )
    iqm = aggregates["mine"]["episode_reward"]
    assert iqm["value"] == pytest.approx(np.mean([12, 13, 14, 15]))
    assert 10 <= iqm["ci"][0] <= iqm["value"] <= iqm["ci"][1] <= 17
    assert aggregates["worse"]["cost"]["value"] == pytest.approx(0.5)
    assert aggregates["worse"]["cost"]["ci"] == pytest.approx([0.5, 0.5])
    assert aggregates["worse"]["runs"] == 1 and aggregates["mine"]["runs"] == 2
    assert improvement["worse"]["episode_reward"]["value"] == pytest.approx(1.0)
    assert improvement["worse"]["cost"]["value"] == pytest.approx(1.0)  # lower cost is better
    # on each seed: one of the two runs ties the baseline's reward, the other is below it
    assert improvement["tied"]["episode_reward"]["value"] == pytest.approx(0.25)
    assert set(improvement) == {"worse", "tied"}


def _entry() -> dict:
    return {
        "task": "balance",
        "algo": "mappo",
        "total_timesteps": 1600000,
        "cost": {"column": "tension_balance_cost", "label": "tension-balance cost"},
        "training_seeds": [100000, 100004],
        "eval_seeds": [1000, 1001],
        "seeds": {
            "100000": {
                "run_dir": "r0",
                "train_wall_s": 201.0,
                "episodes": _rows([3, 4], [0.1, 0.2]),
            },
            "100004": {
                "run_dir": "r4",
                "train_wall_s": None,
                "episodes": _rows([5, 6], [0.1, 0.1]),
            },
        },
        "aggregates": {
            "balance_mappo": {
                "runs": 2,
                "episodes": 2,
                "episode_reward": {"value": 4.5, "ci": [3.5, 5.5]},
                "cost": {"value": 0.125, "ci": [0.1, 0.15]},
            },
            "zero": {
                "runs": 1,
                "episodes": 2,
                "episode_reward": {"value": -8.25, "ci": [-9.0, -7.5]},
                "cost": {"value": 0.377, "ci": [0.37, 0.38]},
            },
        },
        "probability_of_improvement": {
            "zero": {
                "episode_reward": {"value": 1.0, "ci": [1.0, 1.0]},
                "cost": {"value": 0.75, "ci": [0.5, 1.0]},
            }
        },
        "figure": "profile_balance_mappo.png",
    }


def test_tables_render_every_number_from_the_file() -> None:
    data = {"format": bench.FORMAT, "recipes": {"balance_mappo": _entry()}}
    readme = bench.readme_tables(data)
    assert (
        "| `balance_mappo` | `balance` | 2 (final policies) | 1000–1001 | 4.5 [3.5, 5.5] "
        "| zero | −8.25 [−9, −7.5] | 1 [1, 1] |" in readme
    )
    docs = bench.docs_tables(data)
    assert "| **balance_mappo** (2 seeds) | 4.5 [3.5, 5.5] | 0.125 [0.1, 0.15] | – | – |" in docs
    assert "| zero | −8.25 [−9, −7.5] | 0.377 [0.37, 0.38] | 1 [1, 1] | 0.75 [0.5, 1] |" in docs
    assert "training seeds 100000, 100004, final policies; evaluation seeds 1000–1001" in docs
    best_entry = {**_entry(), "checkpoint": "best"}
    assert "100004, each seed's `best/`, chosen on its tuning seeds;" in bench.recipe_table(
        "balance_mappo", best_entry
    )
    assert (
        "| 100000 | 3.5 | 0.15 | 0/2 | 201 |" in docs and "| 100004 | 5.5 | 0.1 | 0/2 | – |" in docs
    )
    assert "](benchmark/profile_balance_mappo.png)" in docs


def test_early_ends_count_the_episodes_cut_short_and_name_why() -> None:
    def row(reason: str) -> dict[str, str]:
        return {"termination": reason}

    assert bench.early_ends([row("time_limit")] * 3) == "0/3"
    rows = [row(r) for r in ("wall_collision", "time_limit", "td_infeasible", "wall_collision")]
    assert bench.early_ends(rows) == "3/4 (wall_collision 2, td_infeasible 1)"
    tie = [row("td_infeasible"), row("drone_collision")]
    assert bench.early_ends(tie) == "2/2 (drone_collision 1, td_infeasible 1)"


def test_a_reused_runs_wall_time_is_its_logs_and_marked() -> None:
    entry = _entry()
    entry["seeds"]["100004"].update(train_wall_s=1150.4, train_wall_from="log")
    table = bench.seeds_table("balance_mappo", entry)
    assert "| 100004 | 5.5 | 0.1 | 0/2 | 1150 (log) |" in table
    assert "| 100000 | 3.5 | 0.15 | 0/2 | 201 |" in table
    assert "(log): a run the bench reused" in table
    assert "(log)" not in bench.seeds_table("balance_mappo", _entry())


def _progress(path: Path, elapsed: list[str]) -> None:
    path.mkdir(parents=True)
    rows = [f"{t},{k}" for k, t in enumerate(elapsed)]
    (path / "progress.csv").write_text("time/time_elapsed,time/iterations\n" + "\n".join(rows))


def test_logged_train_wall_sums_the_stretches_of_a_resumed_run(tmp_path: Path) -> None:
    # trained for 300 s, resumed (the column restarts), 120 s more; a row without the column
    _progress(tmp_path / "run" / "tb", ["100", "300", "", "20", "120"])
    assert bench.logged_train_wall(tmp_path / "run") == pytest.approx(420.0)
    _progress(tmp_path / "fresh" / "tb", ["5", "50", "90"])
    assert bench.logged_train_wall(tmp_path / "fresh") == pytest.approx(90.0)
    assert bench.logged_train_wall(tmp_path / "missing") is None


def test_the_summary_compares_with_the_strongest_baseline() -> None:
    """The README's row names the baseline of highest IQM reward and the recipe's P(better)
    against it, whichever order the baselines come in."""
    entry = _entry()
    entry["aggregates"]["greedy"] = {
        "runs": 1,
        "episodes": 2,
        "episode_reward": {"value": 6.0, "ci": [5.0, 7.0]},
        "cost": {"value": 0.2, "ci": [0.1, 0.3]},
    }
    entry["probability_of_improvement"]["greedy"] = {
        "episode_reward": {"value": 0.25, "ci": [0.0, 0.5]},
        "cost": {"value": 0.5, "ci": [0.25, 0.75]},
    }
    table = bench.summary_table({"recipes": {"balance_mappo": entry}})
    assert "| greedy | 6 [5, 7] | 0.25 [0, 0.5] |" in table and "| zero |" not in table


def test_with_tables_replaces_the_block_only() -> None:
    text = f"before\n{bench.START}\nold\n{bench.END}\nafter\n"
    new = bench.with_tables(text, "new table\n", "f")
    assert new == f"before\n{bench.START}\nnew table\n{bench.END}\nafter\n"
    assert bench.with_tables(new, "new table\n", "f") == new
    with pytest.raises(bench.BenchError, match="exactly one"):
        bench.with_tables(text + bench.START, "x", "f")


def test_write_tables_writes_both_files_and_the_benchmarks_own(tmp_path: Path) -> None:
    for name in bench.TABLE_FILES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(f"# {name}\n{bench.START}\n{bench.END}\n")
    source = tmp_path / "benchmark.json"
    source.write_text(json.dumps({"format": bench.FORMAT, "recipes": {"balance_mappo": _entry()}}))
    written = bench.write_tables(source, tmp_path)
    beside = tmp_path / "benchmark.md"
    assert sorted(written) == sorted([beside, *(tmp_path / n for n in bench.TABLE_FILES)])
    assert "| 100000 | 3.5 | 0.15 | 0/2 | 201 |" in beside.read_text()
    assert "| zero |" in (tmp_path / "README.md").read_text()
    assert "| 100000 |" in (tmp_path / "docs" / "benchmark.md").read_text()


@pytest.mark.parametrize("name", list(bench.TABLE_FILES))
def test_committed_tables_are_what_benchmark_json_says(name: str) -> None:
    """README.md and docs/benchmark.md hold the tables of docs/benchmark/benchmark.json
    (or the placeholder while there is none): `rcdpr-bench --tables` rewrites them."""
    source = REPO / bench.DEFAULT_BENCHMARK
    data = bench.read_benchmark(source) if source.is_file() else {"recipes": {}}
    text = (REPO / name).read_text()
    assert bench.with_tables(text, bench.TABLE_FILES[name](data), name) == text, (
        f"{name} is out of date with {bench.DEFAULT_BENCHMARK}: run `rcdpr-bench --tables`"
    )


def test_the_committed_benchmark_md_is_what_benchmark_json_says() -> None:
    """docs/benchmark/benchmark.md, written beside benchmark.json, holds its tables."""
    source = REPO / bench.DEFAULT_BENCHMARK
    if not source.is_file():
        pytest.skip(f"no {bench.DEFAULT_BENCHMARK} yet")
    written = source.with_name("benchmark.md").read_text()
    assert written == bench.docs_tables(bench.read_benchmark(source), figures=""), (
        f"{source.with_name('benchmark.md')} is out of date: run `rcdpr-bench --tables`"
    )


def test_shipped_policies_are_the_benchmarked_ones() -> None:
    """Each policy folder the committed benchmark names holds the model it evaluated."""
    source = REPO / bench.DEFAULT_BENCHMARK
    if not source.is_file():
        pytest.skip(f"no {bench.DEFAULT_BENCHMARK} yet")
    for name, entry in bench.read_benchmark(source)["recipes"].items():
        model = "model.npz" if entry["algo"] == "ars" else "model.zip"
        for seed, s in entry["seeds"].items():
            path = REPO / s["shipped"] / model
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            assert digest == s["model_sha256"], (
                f"{name} seed {seed}: {path} is not what was evaluated"
            )


def test_the_episode_cache_key_follows_the_task_yaml(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same settings give the same key; a changed task YAML (here formation's target
    margin) another, with the same overrides, seeds and policy."""
    from rcdpr_env.envs import tasks

    evaluator = bench.Evaluator(Path("unused"), [1000, 1001])
    identity = {"policy": "zero"}
    key = evaluator.key("formation", {}, identity)
    assert evaluator.key("formation", {}, identity) == key
    read = tasks.default_task_dict

    def edited(task: str) -> dict[str, Any]:
        settings = read(task)
        settings["goal"]["target_tension_margin"] = 0.5
        return settings

    monkeypatch.setattr(tasks, "default_task_dict", edited)
    assert evaluator.key("formation", {}, identity) != key
