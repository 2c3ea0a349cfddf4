"""Real SIGKILLs in the middle of a save: ``--resume`` always finishes the run.

The process is killed the moment a temporary file of an atomic write appears in the run
folder (a checkpoint, the index, the deployable policy or the final save being written),
which is the worst moment for a run folder. After each kill the run is resumed and killed
again at its next save, then resumed to the end: the final policy must load, be at the
configured step, and no temporary file may be left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from rcdpr_agents.learned import LearnedPolicy
from tests.train.train_cli_testlib import (
    REPO,
    TIMEOUT_S,
    assert_ok,
    cli_command,
    cli_env,
    latest,
    run_in_repo,
    tiny_demo,
)

TARGET = 1024  # drone slots: 128 env steps of 8 drones
KILLS = 3


def _temporaries(run_dir: Path) -> list[Path]:
    """Temporary files of atomic writes (``.NAME.XXXX``) in the run folder and its checkpoints."""
    found = []
    for folder in (run_dir, run_dir / "checkpoints"):
        if folder.is_dir():
            found += [p for p in folder.iterdir() if p.name.startswith(".") and p.is_file()]
    return found


def _kill_at_first_save(argv: list[str], run_dir: Path) -> bool:
    """Run ``argv``; SIGKILL it as soon as an atomic write is under way. True if killed,
    False if the process ended first."""
    proc = subprocess.Popen(
        argv, cwd=REPO, env=cli_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            if _temporaries(run_dir):
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait(timeout=30)
                return True
            time.sleep(0.001)
        assert proc.poll() is not None, "training did not finish in time"
        return False
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


def _next(start: list[str], resume: list[str], run_dir: Path) -> list[str]:
    """``--resume`` once the run's config exists, else the starting command again."""
    return resume if (run_dir / "config.yaml").is_file() else start


@pytest.mark.slow
@pytest.mark.cli
def test_sigkill_during_saves_then_resume_completes(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    start = cli_command(*tiny_demo(run_dir, TARGET))
    resume = cli_command("train", "--resume", run_dir, "--no-progress")
    kills = 0
    # A kill while the config itself is written leaves no run to resume: the same command
    # starts it again (the run folder's temporaries do not block it), as the CLI says.
    while kills < KILLS and _kill_at_first_save(_next(start, resume, run_dir), run_dir):
        kills += 1
    assert kills == KILLS, f"only {kills} saves interrupted before the run ended"

    assert_ok(run_in_repo(_next(start, resume, run_dir)))
    assert latest(run_dir)["step"] == TARGET
    assert not _temporaries(run_dir), "temporary files left behind"
    policy = LearnedPolicy.load(run_dir)
    assert policy.model.num_timesteps == TARGET
