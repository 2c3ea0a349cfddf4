"""Helpers for the ``rcdpr-train`` / ``rcdpr-eval`` tests: subprocess runs and run-folder checks.

Every training run here is tiny (a few hundred env steps, one env in-process, no
evaluation unless a test asks for it); the commands run as ``python -m rcdpr_train.cli ...``
from the repository root with ``MUJOCO_GL=egl``.
"""

from __future__ import annotations

import base64
import csv
import hashlib
import json
import os
import pickletools
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
TIMEOUT_S = 300

SHARED_STEPS = 1024  # drone slots: 128 env steps of 8 drones
SINGLE_STEPS = 256  # env steps: 2 envs x 64 steps x 2 rollouts
INTERRUPT_TARGET = 2048  # slots; that run is stopped with SIGINT after its first checkpoint
OBS_DIM = 36  # per drone, with the default 2 neighbours


@dataclass
class Run:
    """A finished (or interrupted) CLI run and its folder."""

    run_dir: Path
    result: subprocess.CompletedProcess


TINY = (
    "-o",
    "n_envs=1",
    "-o",
    "vec_env=dummy",
    "-o",
    "ppo.n_steps=32",
    "-o",
    "ppo.batch_size=64",
    "-o",
    "ppo.n_epochs=2",
    "-o",
    "eval_episodes=0",
    "-o",
    "normalize_obs=true",  # off in the shipped configs; on here, so that its files are tested
)
"""Overrides that make any training config a run of seconds (add total_timesteps)."""

TINY_SHARED_CONFIG: dict[str, Any] = {
    "task": "balance",
    "mode": "shared",
    "algo": "ppo",
    "n_envs": 1,
    "vec_env": "dummy",
    "total_timesteps": 256,  # drone slots: 32 env steps of 8 drones, one update
    "checkpoint_every": 256,
    "eval_episodes": 0,
    "ppo": {"n_steps": 32, "batch_size": 64, "n_epochs": 1, "policy_kwargs": {"net_arch": [16]}},
}
"""A training config (for :func:`rcdpr_train.config.load_train_config`) of a second or two."""


def tiny_demo(run_dir: Path, total: int, checkpoint_every: int = 256) -> tuple[Any, ...]:
    """``train`` arguments: the ``demo`` config made tiny, ``total`` drone slots."""
    return (
        "train",
        "--config",
        "demo",
        "--run-dir",
        run_dir,
        "--no-progress",
        *TINY,
        "-o",
        f"total_timesteps={total}",
        "-o",
        f"checkpoint_every={checkpoint_every}",
    )


def cli_env() -> dict[str, str]:
    """The environment of every CLI subprocess: headless rendering (run from the repo root,
    so ``-m rcdpr_train.cli`` imports this checkout)."""
    return {**os.environ, "MUJOCO_GL": "egl"}


def cli_command(command: str, *args: Any) -> list[str]:
    """``python -m rcdpr_train.cli COMMAND ARGS...``."""
    return [sys.executable, "-m", "rcdpr_train.cli", command, *map(str, args)]


def run_cli(command: str, *args: Any, timeout: float = TIMEOUT_S) -> subprocess.CompletedProcess:
    """Run ``rcdpr_train.cli COMMAND`` to completion, capturing its output."""
    return run_in_repo(cli_command(command, *args), timeout)


def run_in_repo(argv: list[str], timeout: float = TIMEOUT_S) -> subprocess.CompletedProcess:
    """Run ``argv`` from the repository root with :func:`cli_env`, capturing its output."""
    return subprocess.run(
        argv,
        cwd=REPO,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def console_script(name: str) -> Path | None:
    """The installed console script (``rcdpr-train``...) beside the interpreter, if any."""
    path = Path(sys.executable).parent / name
    return path if path.is_file() else None


def describe(result: subprocess.CompletedProcess) -> str:
    """Exit code and output tails, for assertion messages."""
    return (
        f"exit code {result.returncode}\n--- stdout (tail) ---\n{result.stdout[-3000:]}"
        f"\n--- stderr (tail) ---\n{result.stderr[-3000:]}"
    )


def assert_ok(result: subprocess.CompletedProcess) -> None:
    """Exit code 0."""
    assert result.returncode == 0, describe(result)


def assert_one_line_error(result: Any, prog: str, *needles: str) -> str:
    """Exit code 2 and exactly one line on stderr, ``PROG: error: ...`` naming every needle.

    ``result`` is a CompletedProcess, or a ``(returncode, stderr)`` pair for in-process calls.
    """
    if isinstance(result, subprocess.CompletedProcess):
        code, stderr, detail = result.returncode, result.stderr, describe(result)
    else:
        code, stderr = result
        detail = f"exit code {code}, stderr:\n{stderr}"
    assert code == 2, detail
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, f"expected a one-line error, got {len(lines)} lines:\n{detail}"
    line = lines[0]
    assert line.startswith(f"{prog}: error: "), line
    assert "Traceback" not in line, line
    for needle in needles:
        assert needle in line, f"{needle!r} not in the error {line!r}"
    return line


def snapshot(folder: Path) -> dict[str, tuple[str, int, int]]:
    """Every file under ``folder``: relative path -> (sha256, size, mtime_ns)."""
    out = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            st = path.stat()
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            out[str(path.relative_to(folder))] = (digest, st.st_size, st.st_mtime_ns)
    return out


def latest(run_dir: Path) -> dict[str, Any]:
    """``checkpoints/latest.json`` of a run."""
    return json.loads((run_dir / "checkpoints" / "latest.json").read_text())


def read_progress(run_dir: Path) -> tuple[list[str], list[dict[str, str]]]:
    """Header and rows of ``tb/progress.csv``."""
    with open(run_dir / "tb" / "progress.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        return list(reader.fieldnames or []), rows


def progress_steps(run_dir: Path) -> list[int]:
    """The ``time/total_timesteps`` column of ``tb/progress.csv``, row by row."""
    _, rows = read_progress(run_dir)
    return [int(float(r["time/total_timesteps"])) for r in rows if r.get("time/total_timesteps")]


def tensorboard_scalar_tags(run_dir: Path) -> set[str]:
    """Scalar tags over every TensorBoard event file of a run."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags: set[str] = set()
    for path in sorted((run_dir / "tb").glob("events.out.tfevents.*")):
        acc = EventAccumulator(str(path))
        acc.Reload()
        tags.update(acc.Tags()["scalars"])
    return tags


def _progress_rows(run_dir: Path) -> int:
    path = run_dir / "tb" / "progress.csv"
    return max(len(path.read_text().splitlines()) - 1, 0) if path.is_file() else 0


def interrupt_run(
    run_dir: Path, signum: int, extra: Sequence[str] = (), group: bool = False
) -> Run:
    """``demo`` aiming at INTERRUPT_TARGET slots (``extra`` overrides on top), started with
    SIGINT ignored (as a shell without job control starts a background job: the CLI must
    restore it) and sent ``signum`` once its first checkpoint and first progress.csv row
    exist; with ``group``, in a session of its own, to its whole process group (as a
    terminal's Ctrl-C or a scheduler's stop reaches every worker process too)."""
    command = cli_command(*tiny_demo(run_dir, INTERRUPT_TARGET), *extra)
    proc = subprocess.Popen(
        command,
        cwd=REPO,
        env=cli_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
        start_new_session=group,
    )
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while not ((run_dir / "checkpoints" / "latest.json").is_file() and _progress_rows(run_dir)):
            if proc.poll() is not None:
                out, err = proc.communicate()
                pytest.fail(
                    "the run ended before it could be interrupted:\n"
                    + describe(subprocess.CompletedProcess(command, proc.returncode, out, err))
                )
            if time.monotonic() > deadline:
                pytest.fail("no checkpoint appeared in time")
            time.sleep(0.02)
        if group:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        out, err = proc.communicate(timeout=TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return Run(run_dir, subprocess.CompletedProcess(command, proc.returncode, out, err))


def stored_policy_class(model_zip: Path) -> tuple[str, str]:
    """``(module, name)`` of the policy class a stable-baselines3 zip names, read from its
    pickle's opcodes without unpickling; it fails unless the class is stored by reference
    (a module path ``PPO.load`` imports), the only way SB3 stores an importable class."""
    data = json.loads(zipfile.ZipFile(model_zip).read("data"))
    blob = base64.b64decode(data["policy_class"][":serialized:"])
    ops = [(op.name, arg) for op, arg, _ in pickletools.genops(blob)]
    names = [name for name, _ in ops if name not in ("PROTO", "FRAME", "MEMOIZE")]
    assert names == ["SHORT_BINUNICODE", "SHORT_BINUNICODE", "STACK_GLOBAL", "STOP"], ops
    module, name = (arg for op, arg in ops if op == "SHORT_BINUNICODE")
    return str(module), str(name)


def interrupt_then_resume(
    cfg: Any, run_dir: Path, step: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Train ``cfg`` in-process, stopped by Ctrl-C (as a user would press it) once the run
    has reached ``step``, then ``resume`` it to the end."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    import rcdpr_train.engines.ppo as ppo_module

    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= step:
                raise KeyboardInterrupt
            return True

    callbacks = ppo_module._callbacks

    def interrupting(*args: Any) -> CallbackList:
        return CallbackList([callbacks(*args), StopAt()])

    monkeypatch.setattr(ppo_module, "_callbacks", interrupting)
    assert not ppo_module.train(cfg, run_dir, False)
    monkeypatch.setattr(ppo_module, "_callbacks", callbacks)
    assert ppo_module.resume(run_dir, False)
