"""What a run folder holds decides what ``rcdpr-train`` may do there (rcdpr_train.checkpoints).

Two classes of bad input, each a property over many folders:

- a folder where neither a new run nor ``--resume`` may write (a trained policy whose
  checkpoints are gone, a corrupt index, someone else's files, no run at all): both are
  refused with a one-line error and the folder is left byte for byte as it was (the old
  ``--resume`` said "starting over" and trained over ``model.zip``);
- a checkpointed run whose ``config.yaml`` was edited in a setting that shapes training
  (the task, its env, the algorithm's settings, the seed ...): ``--resume`` refuses,
  naming every such setting, while the settings it may change (``RESUME_SETTINGS``) go
  unnamed.

The CLI runs in-process; no example trains.
"""

from __future__ import annotations

import io
import shutil
import tempfile
from collections.abc import Sequence
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import fields
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rcdpr_env.config import config_dir
from rcdpr_train.checkpoints import TRAINED, _flat
from rcdpr_train.cli import train_main
from rcdpr_train.config import (
    RESUME_SETTINGS,
    TrainConfig,
    load_train_config,
    train_config_from_dict,
)
from tests.train.train_cli_testlib import TINY, Run, assert_one_line_error, snapshot

NEW_RUN = ["--config", "demo", *TINY, "-o", "total_timesteps=64", "--no-progress"]

CONFIG = yaml.safe_dump(
    {"train": load_train_config("demo", [*TINY[1::2], "total_timesteps=64"]).to_dict()}
)
ENTRIES: dict[str, bytes] = {
    "config.yaml": CONFIG.encode(),
    # an index whose checkpoint file is gone
    "checkpoints/latest.json": b'{"step": 64, "model": "step_64.zip", "vecnorm": null}\n',
    "model.zip": b"a trained policy",
    "model.npz": b"a trained linear policy",
    "obs_norm.npz": b"its normalisation",
    "best/model.zip": b"the best evaluated policy",
    "eval.json": b"[]\n",
    "tb/progress.csv": b"time/total_timesteps\n64\n",
    "notes.txt": b"someone else's file",
    # temporaries of writes under way (or killed): a refusal leaves them too
    ".config.yaml.k1ll3d.yaml": b"train: {tas",
    "checkpoints/.step_64.zip.k1ll3d.zip": b"partial",
}
"""What a folder may hold, each with stand-in contents (nothing here is loaded)."""
TEMPORARIES = {name for name in ENTRIES if name.split("/")[-1].startswith(".")}


def _train(argv: Sequence[Any]) -> tuple[int, str]:
    """Exit status and stderr of ``rcdpr-train ARGV``, in-process."""
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        try:
            code = train_main([str(a) for a in argv])
        except SystemExit as stop:  # argparse
            code = int(stop.code or 0)
    return code, err.getvalue()


def _trains(entries: set[str]) -> bool:
    """Whether ``--resume`` may train in a folder of ``entries``: a run that stopped
    before its first checkpoint and has trained nothing (it starts over)."""
    trained = {e.split("/")[0] for e in entries} & set(TRAINED)
    return "config.yaml" in entries and "checkpoints/latest.json" not in entries and not trained


@settings(max_examples=60, deadline=None)
@given(entries=st.sets(st.sampled_from(sorted(ENTRIES)), min_size=1), as_file=st.booleans())
def test_no_start_writes_into_a_folder_it_may_not_use(entries: set[str], as_file: bool) -> None:
    assume(not _trains(entries))
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        if as_file:  # a file where the folder should be
            run_dir.write_bytes(b"a file")
        else:
            for name in entries:
                (run_dir / name).parent.mkdir(parents=True, exist_ok=True)
                (run_dir / name).write_bytes(ENTRIES[name])
        before = snapshot(Path(tmp))
        line = assert_one_line_error(_train(["--resume", run_dir, "--no-progress"]), "rcdpr-train")
        checkpointed = {"config.yaml", "checkpoints/latest.json"} <= entries and not as_file
        if not as_file and "config.yaml" in entries and not checkpointed:
            # a trained run whose checkpoints are gone (nothing trained: _trains)
            trained = next(n for n in TRAINED if (run_dir / n).exists())
            assert f"{run_dir / trained}:" in line and "would overwrite it" in line, line
        if checkpointed:  # resumed up to the missing checkpoint: stale temporaries went first
            before = {k: v for k, v in before.items() if k.split("/")[-1][0] != "."}
        assert snapshot(Path(tmp)) == before
        if as_file or not entries <= TEMPORARIES:  # else a new folder: a new run takes it
            new = _train([*NEW_RUN, "--run-dir", run_dir])
            assert_one_line_error(new, "rcdpr-train", str(run_dir))
            assert snapshot(Path(tmp)) == before


SHAPING: list[tuple[str, Any]] = [
    ("task", "formation"),
    ("task", "gap"),
    ("mode", "single"),
    ("env.num_drones", 6),
    ("env.reward_weights.tracking", 3.0),
    ("env.action_mode", "rate"),
    ("seed", 7),
    ("n_envs", 2),
    ("normalize_obs", False),
    ("normalize_reward", False),
    ("eval_seed", 123),
    ("eval_episodes", 2),
    ("lr_schedule", "linear"),
    ("ppo.learning_rate", 0.001),
    ("ppo.n_epochs", 3),
    ("ppo.policy_kwargs.net_arch", [32]),
]
"""Edits of ``shared_run``'s config that change what it learns (each a valid config)."""

EDITABLE: list[tuple[str, Any]] = [
    ("total_timesteps", 2048),
    ("checkpoint_every", 512),
    ("eval_every", 4096),
    ("eval_baselines", ["greedy"]),
    ("torch_threads", 2),
    ("vec_env", "batched"),
]
"""Edits ``--resume`` takes (:data:`~rcdpr_train.config.RESUME_SETTINGS`)."""


def _set(data: dict[str, Any], key: str, value: Any) -> None:
    *parents, leaf = key.split(".")
    for part in parents:
        data = data.setdefault(part, {})
    data[leaf] = value


@settings(max_examples=25, deadline=None)
@given(
    shaping=st.lists(st.sampled_from(SHAPING), min_size=1, max_size=3, unique_by=lambda e: e[0]),
    editable=st.lists(st.sampled_from(EDITABLE), max_size=2, unique_by=lambda e: e[0]),
)
def test_resume_refuses_a_config_edited_since_the_checkpoint(
    shared_run: Run, shaping: list[tuple[str, Any]], editable: list[tuple[str, Any]]
) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        shutil.copytree(shared_run.run_dir, run_dir)
        config = yaml.safe_load((run_dir / "config.yaml").read_text())
        for key, value in [*shaping, *editable]:
            _set(config["train"], key, value)
        (run_dir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
        before = snapshot(run_dir)
        line = assert_one_line_error(
            _train(["--resume", run_dir]), "rcdpr-train", "config.yaml", "differs from"
        )
        for key, _ in shaping:
            assert f"train.{key} is " in line, (key, line)
        for key, _ in editable:
            assert f"train.{key} is " not in line, (key, line)
        assert snapshot(run_dir) == before


@pytest.mark.parametrize(
    "name", sorted(p.stem for p in (config_dir() / "train").glob("*.yaml")), ids=str
)
def test_the_record_of_every_shipped_config_survives_its_config_yaml(name: str) -> None:
    """A run's ``config.yaml`` read back gives the settings its checkpoints record, so an
    unedited run always resumes (JSON and YAML agree on every value)."""
    cfg = load_train_config(name)
    written = yaml.safe_dump({"train": cfg.to_dict()}, sort_keys=False)
    again = train_config_from_dict(yaml.safe_load(written))
    assert _flat(again.training_settings()) == _flat(cfg.training_settings())
    assert set(cfg.training_settings()) == {f.name for f in fields(TrainConfig)} - set(
        RESUME_SETTINGS
    )
