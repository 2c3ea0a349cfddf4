"""Bad input to ``rcdpr-bench``: a one-line error, exit status 2, and nothing written.

In-process (``bench_main``, what the console script runs): every case here is refused
before anything is trained, so each takes a fraction of a second.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from rcdpr_train.cli import bench_main
from rcdpr_train.report.bench import BenchError, parse_seeds
from tests.train.train_cli_testlib import assert_one_line_error, snapshot


def _bench(capsys: pytest.CaptureFixture[str], tmp_path: Path, *args: object) -> tuple[int, str]:
    argv = [
        *map(str, args),
        "--out",
        str(tmp_path / "out"),
        "--runs",
        str(tmp_path / "runs"),
        "--no-progress",
    ]
    code = bench_main(argv)
    return code, capsys.readouterr().err


def _nothing_written(tmp_path: Path) -> None:
    assert not (tmp_path / "out").exists()
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["no_such_recipe"], ["'no_such_recipe' not found", "balance_mappo"]),
        (["configs/train/demo.yaml"], ["a recipe is the name of a config"]),
        (["demo", "demo"], ["named twice"]),
        (["demo", "--eval-seeds", "10000-10004"], ["10000-10004", "tuning range"]),
        (["demo", "--eval-seeds", "19990-20010"], ["19990-19999", "tuning range"]),
        (["demo", "--eval-seeds", "100000-100001"], ["overlap the training seeds"]),
        (["demo", "--train-seeds", "0-8:4"], ["training seed 0 is below 100000"]),
        (["demo", "--train-seeds", "10000"], ["training seed 10000 is below 100000"]),
        (["demo", "--train-seeds", "100000,100001"], ["100000 and 100001 share the env seed"]),
        (["demo", "--train-seeds", "100000-99999"], ["empty range"]),
        (["demo", "--train-seeds", "a-b"], ["--train-seeds 'a-b'"]),
        (["demo", "--eval-seeds", "1000,1002"], ["one range"]),
        (["demo", "--eval-seeds", "1000,1000"], ["given twice"]),
        (["demo", "-o", "eval_seed=1000", "-o", "eval_episodes=3"], ["tunes on seeds 1000-1002"]),
        (["demo", "-o", "nonsense=1"], ["train.nonsense", "unknown key"]),
        (["balance_rllib"], ["engine: rllib"]),
        (["demo", "--bootstrap-reps", "5"], ["--bootstrap-reps"]),
        ([], ["name at least one recipe"]),
        (["demo", "--checkpoint", "best"], ["demo evaluates no checkpoint", "--checkpoint final"]),
    ],
)
def test_refused_before_any_work(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, args: list[str], needles: list[str]
) -> None:
    result = _bench(capsys, tmp_path, *args)
    assert_one_line_error(result, "rcdpr-bench", *needles)
    _nothing_written(tmp_path)


def _run_folder(tmp_path: Path, shared_run_dir: Path, seed: int) -> Path:
    """A copy of a finished tiny run as the bench's run folder of ``demo`` seed ``seed``."""
    target = tmp_path / "runs" / f"demo-seed{seed}"
    shutil.copytree(shared_run_dir, target)
    return target


def test_a_run_folder_of_another_recipe_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, shared_run
) -> None:
    """The tiny ``demo`` run (seed 0, its own budget) is no run of ``demo`` seed 100000."""
    folder = _run_folder(tmp_path, shared_run.run_dir, 100000)
    before = snapshot(folder)
    result = _bench(capsys, tmp_path, "demo", "--train-seeds", "100000")
    assert_one_line_error(
        result, "rcdpr-bench", str(folder), "another recipe than demo", "train.seed is 100000"
    )
    assert snapshot(folder) == before
    assert not (tmp_path / "out").exists()


def test_a_run_folder_of_another_task_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, shared_run
) -> None:
    folder = _run_folder(tmp_path, shared_run.run_dir, 100000)
    config = yaml.safe_load((folder / "config.yaml").read_text())
    config["train"]["task"] = "formation"
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    result = _bench(capsys, tmp_path, "demo", "--train-seeds", "100000")
    assert_one_line_error(result, "rcdpr-bench", "a run on task formation, not demo's balance")
    assert not (tmp_path / "out").exists()


def test_a_folder_of_other_files_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    folder = tmp_path / "runs" / "demo-seed100000"
    folder.mkdir(parents=True)
    (folder / "notes.txt").write_text("mine\n")
    result = _bench(capsys, tmp_path, "demo", "--train-seeds", "100000")
    assert_one_line_error(result, "rcdpr-bench", "no run")
    assert (folder / "notes.txt").read_text() == "mine\n"


def test_an_output_folder_holding_another_file_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "benchmark.json").write_text('{"something": "else"}\n')
    result = _bench(capsys, tmp_path, "demo", "--train-seeds", "100000")
    assert_one_line_error(result, "rcdpr-bench", "not a benchmark.json")
    assert not (tmp_path / "runs").exists()


def test_tables_need_their_markers(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch
) -> None:
    """--tables from a benchmark into files without the markers: refused, none written."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text("<!-- benchmark:start -->\nold\n<!-- benchmark:end -->\n")
    (tmp_path / "docs" / "benchmark.md").write_text("no markers\n")
    (tmp_path / "b.json").write_text('{"format": 1, "recipes": {}}\n')
    code = bench_main(["--tables", "--out", str(tmp_path)])
    assert code == 2  # tmp_path/benchmark.json is absent
    capsys.readouterr()
    (tmp_path / "benchmark.json").write_text('{"format": 1, "recipes": {}}\n')
    result = bench_main(["--tables", "--out", str(tmp_path)]), capsys.readouterr().err
    assert_one_line_error(result, "rcdpr-bench", "docs/benchmark.md", "benchmark:start")
    assert "old" in (tmp_path / "README.md").read_text()


def test_seed_syntax() -> None:
    assert parse_seeds("1000-1003", "--x") == [1000, 1001, 1002, 1003]
    assert parse_seeds("100000-100016:4", "--x") == [100000, 100004, 100008, 100012, 100016]
    assert parse_seeds("7, 3,10-11", "--x") == [3, 7, 10, 11]
    with pytest.raises(BenchError, match="at most"):
        parse_seeds(f"{2**31}", "--x")


def test_tables_after_a_run_are_checked_before_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`--tables` with recipes, away from files with the markers: refused before training."""
    monkeypatch.chdir(tmp_path)
    result = _bench(capsys, tmp_path, "demo", "--train-seeds", "100000", "--tables")
    assert_one_line_error(result, "rcdpr-bench", "README.md: not found")
    _nothing_written(tmp_path)
