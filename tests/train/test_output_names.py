"""Outputs named so that they cannot collide: no writer puts two of its outputs, or an
output and its own input, in one place, whatever names it is given.

- ``rcdpr-reproduce``: scenarios with one file stem (the same scenario twice, two files
  of one name, names that differ only in unsafe characters or in case) would share an
  output folder, the second over the first: refused before any work;
- ``rcdpr-eval``: each policy's episode files are named by its label, so labels differ
  also when case is ignored (a case-insensitive file system holds ``episode_Run.png`` and
  ``episode_run.png`` as one file);
- ``rcdpr-teleop --replay``: a replay recorded into the folder of the session it replays
  would write over that recording: refused.

(``rcdpr-curves`` writes one figure per task and one table per metric, names it makes
itself, and ``rcdpr-train`` one run per folder, tests/train/test_resume_guard.py.)
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Callable, Sequence
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any
from unittest import mock

from hypothesis import given, settings
from hypothesis import strategies as st

import rcdpr_train.apps.reproduce as reproduce_module
import rcdpr_train.apps.teleop as teleop_module
from rcdpr_train.cli import reproduce_main
from rcdpr_train.report.evaluate import _unique_labels
from tests.train.train_cli_testlib import assert_one_line_error, snapshot


def _run(main: Callable[[list[str]], int], argv: Sequence[Any]) -> tuple[int, str]:
    """Exit status and stderr of ``main(argv)``, in-process."""
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as stop:  # argparse
            code = int(stop.code or 0)
    return code, err.getvalue()


SCENARIOS = [
    "paper_sim1",
    "paper_sim2",
    "configs/scenarios/paper_sim1.yaml",
    "elsewhere/paper_sim1.yaml",
    "/absolute/paper_sim2.yml",
    "../up/paper_experiment.yaml",
    "Paper_Sim1",
    "a b.yaml",
    "a_b.yaml",
    ".hidden.yaml",
    "hidden.yaml",
]
"""Scenario names and paths, several of which share an output folder name."""


@settings(max_examples=80, deadline=None)
@given(names=st.lists(st.sampled_from(SCENARIOS), min_size=1, max_size=4))
def test_reproduce_gives_every_scenario_a_folder_of_its_own_or_refuses(names: list[str]) -> None:
    written: list[Path] = []

    def reproduce(name: str, out_dir: Path, **kwargs: Any) -> dict[str, float]:
        written.append(out_dir)
        return {}

    with (
        tempfile.TemporaryDirectory() as tmp,
        mock.patch.object(reproduce_module, "reproduce", reproduce),
    ):
        out = Path(tmp) / "out"
        code, err = _run(reproduce_main, [*names, "--out", out])
        if code == 0:
            assert len(written) == len(names)
            assert len({str(folder).casefold() for folder in written}) == len(names), written
            assert all(folder == out or folder.parent == out for folder in written)
        else:
            assert_one_line_error((code, err), "rcdpr-reproduce", "would both write", str(out))
            assert not written and not out.exists()


POLICIES = [
    "zero",
    "fixed-frame",
    "runs/zero",
    "runs/Zero",
    "a/run",
    "b/RUN",
    "c/run-2",
    "d/Run-2",
    "e/model.zip",
    "f/MODEL.zip",
]


@given(names=st.lists(st.sampled_from(POLICIES), min_size=1, max_size=6))
def test_evaluation_labels_name_files_that_cannot_collide(names: list[str]) -> None:
    labels = _unique_labels(names)
    assert len(labels) == len(names)
    files = {f"episode_{label}.png".casefold() for label in labels}
    assert len(files) == len(names), labels
    assert labels[0] in (names[0], Path(names[0]).name)  # the first keeps its name


SAME_FOLDER: list[Callable[[Path], str]] = [
    str,
    lambda src: f"{src}/",
    lambda src: str(src / "."),
    lambda src: str(src / "sub" / ".."),
    lambda src: os.path.relpath(src),
    lambda src: str(src.parent / "link"),  # a symbolic link to it
]
"""Spellings of the folder that holds the session."""
OTHER_FOLDER: list[Callable[[Path], str]] = [
    lambda src: str(src.parent / "replayed"),
    lambda src: str(src / "replay"),
]


@settings(max_examples=30, deadline=None)
@given(spelling=st.sampled_from(SAME_FOLDER + OTHER_FOLDER))
def test_a_replay_never_writes_over_the_session_it_replays(
    spelling: Callable[[Path], str],
) -> None:
    replayed: list[Path] = []
    with (
        tempfile.TemporaryDirectory() as tmp,
        mock.patch.object(teleop_module, "replay", lambda session, out: replayed.append(out)),
    ):
        src = Path(tmp) / "flown"
        src.mkdir()
        (src / "session.json").write_text('{"settings": {}, "steps": 0, "events": []}\n')
        (Path(tmp) / "link").symlink_to(src)
        before = snapshot(src)
        code, err = _run(
            teleop_module.main, ["--replay", src / "session.json", "--record", spelling(src)]
        )
        if spelling in SAME_FOLDER:
            assert code == 2 and not replayed, err
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("rcdpr-teleop: error: --record "), err
            assert "would write over that recording" in lines[0]
        else:
            assert code == 0 and replayed == [Path(spelling(src))], err
        assert snapshot(src) == before
