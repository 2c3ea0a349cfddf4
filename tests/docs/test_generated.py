"""The documentation's generated parts: the task pages and the env card come from the
code, the README's and the benchmark page's blocks are fresh, the clips are small."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from rcdpr_agents.baselines import baselines_for
from rcdpr_agents.oracle import ORACLE
from rcdpr_env.envs.rewards import TERMS
from rcdpr_env.envs.scenes import task_names
from rcdpr_env.envs.terminations import TERMINATION_REASONS
from tests.docs.docs_testlib import DOCS, ROOT, docs_tool
from tests.toy import hover

tool = docs_tool()


@pytest.fixture
def toy_task() -> Iterator[str]:
    hover.register()
    yield hover.NAME
    hover.unregister()


@pytest.mark.parametrize("task", task_names())
def test_a_task_page_holds_its_tables_settings_and_baselines(task: str) -> None:
    page = tool.task_page(task)
    assert page.startswith(f"# `{task}`")
    for term in TERMS:
        assert f"| `{term}` |" in page
    for reason in TERMINATION_REASONS:
        assert f"| {reason} " in page
    for name in baselines_for(task):
        assert f"| `{name}` |" in page
    assert "`termination.slack_time`" in page and "`control_ticks_per_step`" in page


def test_a_task_registered_outside_the_package_gets_its_page(toy_task: str) -> None:
    page = tool.task_page(toy_task)
    assert "`reference.bob` | `0.1`" in page  # its own YAML, merged over the defaults
    assert "`num_drones` | `4`" in page and "Box(-1.0, 1.0, (8,), float32)" in page
    assert f"[`{toy_task}`]({toy_task}.md)" in tool.tasks_index()


def test_the_pages_are_written_for_the_registry_and_stale_ones_removed(tmp_path: Path) -> None:
    (tmp_path / "tasks").mkdir()
    (tmp_path / "tasks" / "gone.md").write_text("# a task no longer registered\n")
    written = tool.write_pages(tmp_path)
    assert {p.name for p in (tmp_path / "tasks").iterdir()} == {
        "index.md",
        *(f"{task}.md" for task in task_names()),
    }
    assert {tmp_path / "env-card.md", tmp_path / "env-card-pettingzoo.md"} <= set(written)
    card = (tmp_path / "env-card.md").read_text()
    assert "{observation_table}" not in card and "| alive " in card


def test_the_blocks_of_the_readme_and_the_benchmark_page_are_fresh() -> None:
    assert tool.stale_blocks() == [], "run make docs-blocks"


def test_a_block_is_refilled_between_its_markers() -> None:
    text = "a\n<!-- tasks:start -->\nold\n<!-- tasks:end -->\nb\n"
    filled = tool.fill_blocks(text, {"tasks": lambda: "new"}, "x.md")
    assert filled == "a\n<!-- tasks:start -->\nnew\n<!-- tasks:end -->\nb\n"
    with pytest.raises(ValueError, match="one <!-- other:start -->"):
        tool.fill_blocks(text, {"other": lambda: "new"}, "x.md")


def test_every_task_with_shipped_results_has_them_for_every_baseline() -> None:
    for task, shipped in tool.SHIPPED.items():
        results = json.loads((DOCS / "results" / f"{task}.json").read_text())
        labels = set(results["policies"])
        assert set(baselines_for(task)) <= labels
        assert {Path(p).name for p in shipped} <= labels
        assert results["meta"]["command"].startswith("rcdpr-eval ")


@pytest.mark.parametrize("task", tool.ROBUST_TASKS)
def test_each_robust_task_has_results_for_every_baseline_and_the_oracle(task: str) -> None:
    results = json.loads((DOCS / "results" / "robust" / f"{task}.json").read_text())
    shipped = {Path(p).name for p in tool.ROBUST_SHIPPED.get(task, ())}
    assert set(results["policies"]) == {*baselines_for(task), ORACLE, *shipped}
    assert all(s["episodes"] == tool.ROBUST_EPISODES for s in results["policies"].values())
    assert f"--seed {tool.ROBUST_SEED}" in results["meta"]["command"]
    table = tool.robust_block()
    assert f"### `{task}`" in table and f"*`{ORACLE}`* (privileged)" in table


@pytest.mark.parametrize("task", task_names())
def test_every_task_has_a_small_clip(task: str) -> None:
    clip = tool.clip_for(task)
    assert clip is not None, f"no docs/media/{task}.gif: run make docs-media"
    assert (DOCS / "media" / clip[0]).stat().st_size < 1_000_000


def test_the_readme_is_a_front_door() -> None:
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    assert "make demo" in readme and "make test" in readme


def test_paired_gain_counts_the_episodes_won_and_the_spread_of_the_gains() -> None:
    ours, theirs = {1: 10.0, 2: 5.0, 3: 7.5, 9: 1.0}, {1: 4.0, 2: 6.0, 3: 7.5}
    # seed 9 is only ours; gains 6.0, -1.0 and 0.0: one of three more
    assert tool.paired_gain(ours, theirs) == "more on 1 of 3 (by -1.0 to 6.0)"
    assert tool.paired_gain(theirs, theirs) == "equal on all 3"
    with pytest.raises(ValueError, match="no evaluation seed"):
        tool.paired_gain({1: 1.0}, {2: 1.0})


def test_episode_rewards_reads_each_policys_episodes_by_seed(tmp_path: Path) -> None:
    episodes = tmp_path / "episodes.csv"
    episodes.write_text(
        "policy,seed,episode_reward,steps\nzero,1000,-2.5,40\nzero,1001,3,400\na,1000,7.25,400\n"
    )
    assert tool.episode_rewards(episodes) == {"zero": {1000: -2.5, 1001: 3.0}, "a": {1000: 7.25}}


@pytest.mark.parametrize("task", task_names())
def test_each_shipped_policy_beats_the_open_loop_schedule_on_every_episode(task: str) -> None:
    """Issue 33's bar, on the committed evaluation the open-loop table is made from."""
    shipped = tool.shipped_policy(task)
    if shipped is None:
        pytest.skip(f"no policy shipped for {task}")
    episodes_csv, results = tool.results_of(task)
    rewards = tool.episode_rewards(episodes_csv)
    ours, schedule = rewards[shipped], rewards[tool.OPEN_LOOP]
    assert ours.keys() == schedule.keys() and len(ours) == results["meta"]["episodes"]
    assert all(ours[seed] > schedule[seed] for seed in ours)


@pytest.mark.parametrize("task", task_names())
def test_the_open_loop_table_has_a_row_for_every_task(task: str) -> None:
    """Shipped or not (drone_fault: the best other baseline), each task has its row."""
    assert tool.results_path(task).is_file(), f"no committed evaluation of {task}"
    (row,) = [line for line in tool.open_loop_block().splitlines() if f"| `{task}` |" in line]
    shipped = tool.shipped_policy(task)
    assert (f"| `{shipped}` " if shipped else "| none shipped; `") in row


def test_the_margin_table_reads_every_committed_formation_evaluation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """One row per evaluation file, ordered by seeds then margin, each policy's whole
    episodes counted from its terminations (written here, not the committed files)."""

    def run(seed: int, margin: float, whole: int) -> dict[str, Any]:
        stats = {"episodes": 4, "episode_reward_mean": 10.0 * whole}
        stats["terminations"] = {"time_limit": whole, "td_infeasible": 4 - whole}
        meta = {"seed": seed, "episodes": 4, "env_overrides": {"goal": {}}}
        meta["env_overrides"]["goal"]["target_tension_margin"] = margin
        return {"meta": meta, "policies": {"law": stats, "learned": {**stats, "terminations": {}}}}

    files = {"a": (7, 0.5, 4), "b": (3, 0.5, 2), "c": (3, 0.0, 1)}
    for name, (seed, margin, whole) in files.items():
        (tmp_path / f"{name}.json").write_text(json.dumps(run(seed, margin, whole)))
    monkeypatch.setattr(tool, "MARGIN_DIR", tmp_path)
    rows = [line for line in tool.formation_margin_block().splitlines() if line[:3] == "| 0"]
    assert rows == [
        "| 0 | 3–6 | 1/4, 10.0 | 0/4, 10.0 |",
        "| 0.5 | 3–6 | 2/4, 20.0 | 0/4, 20.0 |",
        "| 0.5 | 7–10 | 4/4, 40.0 | 0/4, 40.0 |",
    ]
