"""Bad input to ``rcdpr-train`` / ``rcdpr-eval``: a one-line error, exit status 2, and
nothing already saved is overwritten or lost.

The cases the CLI documents run as subprocesses (so nothing but the message reaches
stderr); further cases call ``train_main`` / ``eval_main`` in-process, which is what the
console scripts run.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from rcdpr_train.cli import eval_main, train_main
from tests.train.train_cli_testlib import (
    REPO,
    TIMEOUT_S,
    TINY,
    Run,
    assert_one_line_error,
    cli_env,
    console_script,
    latest,
    run_cli,
    snapshot,
)


def _train(run_dir: Path, *args: object) -> subprocess.CompletedProcess:
    return run_cli("train", "--run-dir", run_dir, "--no-progress", *args)


def _copy(run: Run, tmp_path: Path, name: str = "run") -> Path:
    target = tmp_path / name
    shutil.copytree(run.run_dir, target)
    return target


def _previous_results(out: Path) -> dict:
    """An eval folder holding earlier results, which a failed evaluation must leave alone."""
    out.mkdir(parents=True)
    (out / "results.json").write_text('{"earlier": true}\n')
    (out / "results.csv").write_text("policy\nearlier\n")
    (out / "episode_zero.png").write_bytes(b"earlier")
    return snapshot(out)


def _in_process(main, argv, capsys) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().err


# ---------------------------------------------------------------- configs (rcdpr-train)
def test_unknown_override_key(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    result = _train(run_dir, "--config", "demo", "-o", "nonsense=1")
    assert_one_line_error(result, "rcdpr-train", "train.nonsense", "unknown key")
    assert not run_dir.exists()


def test_unknown_key_in_yaml(tmp_path: Path) -> None:
    config = tmp_path / "mine.yaml"
    config.write_text(
        yaml.safe_dump({"train": {"task": "balance", "mode": "shared", "learning_rat": 0.1}})
    )
    run_dir = tmp_path / "run"
    result = _train(run_dir, "--config", config)
    assert_one_line_error(result, "rcdpr-train", "train.learning_rat", "unknown key")
    assert not run_dir.exists()


def test_wrong_type(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    result = _train(run_dir, "--config", "demo", "-o", "n_envs=two")
    assert_one_line_error(result, "rcdpr-train", "train.n_envs", "integer", "'two'")
    assert not run_dir.exists()


def test_missing_config_file(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    result = _train(run_dir, "--config", tmp_path / "absent.yaml")
    assert_one_line_error(result, "rcdpr-train", "absent.yaml", "not found")
    result = _train(run_dir, "--config", "no_such_config")
    assert_one_line_error(result, "rcdpr-train", "'no_such_config' not found", "demo")
    assert not run_dir.exists()


def test_console_script_reports_the_same_error(tmp_path: Path) -> None:
    script = console_script("rcdpr-train")
    if script is None:
        pytest.skip("rcdpr-train is not installed beside this interpreter")
    result = subprocess.run(
        [str(script), "--config", "demo", "-o", "n_envs=0", "--run-dir", str(tmp_path / "r")],
        cwd=REPO,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )
    assert_one_line_error(result, "rcdpr-train", "train.n_envs", ">= 1")


@pytest.mark.parametrize(
    ("overrides", "needles"),
    [
        (["n_envs=["], ["train.n_envs", "unreadable value"]),  # not YAML
        (["ppo.nonsense=1"], ["train.ppo.nonsense", "unknown key"]),
        (["env=3"], ["train.env", "mapping"]),
        (["mode=both"], ["train.mode", "'both'"]),
        (["eval_episodes=-1"], ["train.eval_episodes"]),
        # PPO refuses it (after the env is built: one env in-process keeps that cheap)
        (["ppo.learning_rate=fast", "vec_env=dummy", "n_envs=1"], ["train.ppo", "learning_rate"]),
        (["env.nonsense=1"], ["task.nonsense", "unknown key"]),  # the task refuses it
        (["env.num_drones=2"], ["num_drones"]),
        # found by the CLI fuzz (test_cli_fuzz.py): SB3 or numpy refused them after the
        # config had accepted them
        (["seed=-1"], ["train.seed", "0..2147483647"]),
        (["ppo.policy_kwargs=0"], ["train.ppo.policy_kwargs", "mapping"]),
        (["ppo.policy_kwargs={a: 1}"], ["train.ppo.policy_kwargs.a", "unknown key"]),
    ],
)
def test_more_bad_settings_in_process(overrides, needles, tmp_path: Path, capsys) -> None:
    """Each refused before anything is written (demo.yaml uses 2 subprocess envs: the env
    settings are checked in the main process first)."""
    run_dir = tmp_path / "run"
    argv = ["--config", "demo", "--run-dir", run_dir, "--no-progress"]
    for item in overrides:
        argv += ["-o", item]
    assert_one_line_error(_in_process(train_main, argv, capsys), "rcdpr-train", *needles)
    assert not run_dir.exists()


def test_unreadable_yaml_file(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("train: {task: balance, mode: [shared\n")
    argv = ["--config", bad, "--run-dir", tmp_path / "run"]
    assert_one_line_error(_in_process(train_main, argv, capsys), "rcdpr-train", "unreadable YAML")
    listed = tmp_path / "list.yaml"
    listed.write_text("- task\n- balance\n")
    argv = ["--config", listed, "--run-dir", tmp_path / "run"]
    assert_one_line_error(_in_process(train_main, argv, capsys), "rcdpr-train", "mapping")
    assert not (tmp_path / "run").exists()


# ---------------------------------------------------------------- run folders (rcdpr-train)
def test_new_run_into_an_existing_run_folder(shared_run: Run, tmp_path: Path) -> None:
    run_dir = _copy(shared_run, tmp_path)
    before = snapshot(run_dir)
    result = _train(run_dir, "--config", "demo", *TINY, "-o", "total_timesteps=256")
    assert_one_line_error(result, "rcdpr-train", "already holds a run", "--resume")
    assert snapshot(run_dir) == before


def test_resume_of_a_folder_without_a_run(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("mine")
    before = snapshot(empty)
    result = run_cli("train", "--resume", empty)
    assert_one_line_error(result, "rcdpr-train", str(empty), "not a run folder")
    assert snapshot(empty) == before
    result = run_cli("train", "--resume", tmp_path / "absent")
    assert_one_line_error(result, "rcdpr-train", "not a run folder")
    assert not (tmp_path / "absent").exists()


def test_resume_of_a_truncated_checkpoint(interrupted_run: Run, tmp_path: Path) -> None:
    run_dir = _copy(interrupted_run, tmp_path)
    model = run_dir / "checkpoints" / latest(run_dir)["model"]
    data = model.read_bytes()
    model.write_bytes(data[: len(data) // 2])
    before = snapshot(run_dir)
    result = run_cli("train", "--resume", run_dir)
    assert_one_line_error(result, "rcdpr-train", model.name, "cannot load checkpoint")
    assert snapshot(run_dir) == before


@pytest.mark.parametrize(
    ("index", "needle"),
    [
        ("{not json", "corrupt checkpoint index"),
        ('{"step": 1}', "corrupt checkpoint index"),
        ("[]", "corrupt checkpoint index"),
    ],
)
def test_resume_with_a_garbage_latest_json(
    index: str, needle: str, interrupted_run: Run, tmp_path: Path
) -> None:
    run_dir = _copy(interrupted_run, tmp_path)
    (run_dir / "checkpoints" / "latest.json").write_text(index)
    before = snapshot(run_dir)
    result = run_cli("train", "--resume", run_dir)
    assert_one_line_error(result, "rcdpr-train", "latest.json", needle)
    assert snapshot(run_dir) == before


def test_resume_with_missing_or_corrupt_files_in_process(
    interrupted_run: Run, tmp_path: Path, capsys
) -> None:
    run_dir = _copy(interrupted_run, tmp_path)
    entry = latest(run_dir)
    # latest.json pointing at a file that is gone
    pointer = run_dir / "checkpoints" / "latest.json"
    original = pointer.read_text()
    missing = {"step": 999999, "model": "step_999999.zip", "vecnorm": None}
    pointer.write_text(json.dumps(missing))
    before = snapshot(run_dir)
    code_err = _in_process(train_main, ["--resume", run_dir], capsys)
    assert_one_line_error(code_err, "rcdpr-train", "step_999999.zip", "missing")
    assert snapshot(run_dir) == before
    # latest.json whose step is not its model's own count (the model is the truth)
    (run_dir / "checkpoints" / f"step_{entry['step'] + 5}.zip").write_bytes(
        (run_dir / "checkpoints" / entry["model"]).read_bytes()
    )
    shifted = {**entry, "step": entry["step"] + 5, "model": f"step_{entry['step'] + 5}.zip"}
    pointer.write_text(json.dumps({**shifted, "vecnorm": None}))
    before = snapshot(run_dir)
    code_err = _in_process(train_main, ["--resume", run_dir], capsys)
    assert_one_line_error(code_err, "rcdpr-train", f"its model has {entry['step']}", "corrupt")
    assert snapshot(run_dir) == before
    (run_dir / "checkpoints" / f"step_{entry['step'] + 5}.zip").unlink()
    # a corrupt VecNormalize pickle
    pointer.write_text(original)
    (run_dir / "checkpoints" / entry["vecnorm"]).write_bytes(b"\x80\x04garbage")
    before = snapshot(run_dir)
    code_err = _in_process(train_main, ["--resume", run_dir], capsys)
    assert_one_line_error(code_err, "rcdpr-train", entry["vecnorm"], "cannot load normalisation")
    assert snapshot(run_dir) == before
    # overrides cannot change a run's saved config
    code_err = _in_process(train_main, ["--resume", run_dir, "-o", "n_envs=2"], capsys)
    assert_one_line_error(code_err, "rcdpr-train", "--override", "--resume")
    assert snapshot(run_dir) == before


# ---------------------------------------------------------------- policies (rcdpr-eval)
def test_eval_of_a_policy_from_another_task(shared_run: Run, tmp_path: Path) -> None:
    run_dir = _copy(shared_run, tmp_path, "formation-run")
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    config["train"]["task"] = "formation"
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    out = tmp_path / "eval"
    before = _previous_results(out)
    result = run_cli(
        "eval", "--policy", "zero", "--policy", run_dir, "--task", "balance", "--out", out
    )
    assert_one_line_error(
        result, "rcdpr-eval", "formation-run", "trained on task 'formation'", "'balance'"
    )
    assert snapshot(out) == before


def test_eval_of_a_policy_whose_spaces_do_not_fit(single_run: Run, tmp_path: Path) -> None:
    """A team policy for 4 drones (4 x 36 observations) on the default 8-drone task."""
    out = tmp_path / "eval"
    before = _previous_results(out)
    result = run_cli(
        "eval", "--policy", single_run.run_dir, "--episodes", 1, "--out", out, "-e", "num_drones=8"
    )
    line = assert_one_line_error(
        result, "rcdpr-eval", "shape (144,)", "needs (288,)", "8 drones x 36"
    )
    assert "team policy" in line
    assert snapshot(out) == before


def test_eval_of_a_corrupt_policy_zip(shared_run: Run, tmp_path: Path) -> None:
    broken = tmp_path / "broken.zip"
    data = (shared_run.run_dir / "model.zip").read_bytes()
    broken.write_bytes(data[: len(data) // 3])
    out = tmp_path / "eval"
    before = _previous_results(out)
    result = run_cli("eval", "--policy", "greedy", "--policy", broken, "--out", out)
    assert_one_line_error(result, "rcdpr-eval", "broken.zip", "cannot load policy")
    assert snapshot(out) == before


def test_eval_more_bad_inputs_in_process(shared_run: Run, tmp_path: Path, capsys) -> None:
    out = tmp_path / "eval"
    before = _previous_results(out)
    # a run folder whose obs_norm.npz is torn
    run_dir = _copy(shared_run, tmp_path)
    norm = run_dir / "obs_norm.npz"
    norm.write_bytes(norm.read_bytes()[:100])
    argv = ["--policy", run_dir, "--out", out]
    assert_one_line_error(
        _in_process(eval_main, argv, capsys), "rcdpr-eval", "obs_norm.npz", "unreadable"
    )
    # neither a baseline nor a policy file
    argv = ["--policy", "fixed_frame", "--out", out]
    assert_one_line_error(
        _in_process(eval_main, argv, capsys), "rcdpr-eval", "fixed_frame", "neither a baseline"
    )
    # an unknown task, a bad env override, no episodes
    argv = ["--policy", "zero", "--task", "juggle", "--out", out]
    assert_one_line_error(_in_process(eval_main, argv, capsys), "rcdpr-eval", "'juggle'")
    argv = ["--policy", "zero", "-e", "num_drones=99", "--out", out]
    assert_one_line_error(_in_process(eval_main, argv, capsys), "rcdpr-eval", "num_drones")
    argv = ["--policy", "zero", "--episodes", 0, "--out", out]
    assert_one_line_error(_in_process(eval_main, argv, capsys), "rcdpr-eval", "--episodes")
    assert snapshot(out) == before


def test_eval_of_a_mistyped_baseline_lists_the_baselines(tmp_path: Path) -> None:
    result = run_cli("eval", "--policy", "fixed-framee", "--episodes", 1, "--out", tmp_path / "e")
    assert_one_line_error(
        result, "rcdpr-eval", "fixed-framee", "neither a baseline", "fixed-frame, shrink-bloom"
    )


@pytest.mark.parametrize(
    ("command", "args", "option"),
    [
        ("eval", ["--policy", "zero", "--episodes", 1, "--out"], "--out"),
        (
            "train",
            ["--config", "demo", *TINY, "-o", "total_timesteps=64", "--run-dir"],
            "--run-dir",
        ),
    ],
)
def test_an_unwritable_output_fails_before_any_work(
    command: str, args: list, option: str, tmp_path: Path
) -> None:
    """An output under a regular file (what root cannot write either) is a one-line error."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    result = run_cli(command, *args, blocker / "out")
    assert_one_line_error(result, f"rcdpr-{command}", option, "cannot write there", "not a folder")
    assert blocker.read_text() == "not a folder"


NO_RAY = importlib.util.find_spec("ray") is None


@pytest.mark.skipif(not NO_RAY, reason="Ray is installed here: tests/rllib trains with it")
def test_the_rllib_engine_without_ray_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    """In a venv without Ray (the main one), an RLlib run is refused before anything is
    written, and an RLlib run folder cannot be evaluated; both say where Ray is."""
    run_dir = tmp_path / "run"
    argv = ["--config", "balance_rllib", "--run-dir", run_dir]
    line = assert_one_line_error(_in_process(train_main, argv, capsys), "rcdpr-train", "Ray")
    assert "make install-rllib" in line
    assert not run_dir.exists()
    run_dir.mkdir()
    config = yaml.safe_load((REPO / "configs" / "train" / "balance_rllib.yaml").read_text())
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config))
    argv = ["--policy", run_dir, "--episodes", 1, "--out", tmp_path / "eval"]
    line = assert_one_line_error(_in_process(eval_main, argv, capsys), "rcdpr-eval", "RLlib")
    assert ".venv-rllib" in line
