"""Run folders and atomic checkpoints: nothing already saved is torn or lost.

A run folder holds::

    config.yaml            the resolved TrainConfig (written once, at the start)
    checkpoints/
      step_<N>.zip         PPO model (policy, optimiser, step count); an ars run's
                           step_<N>.npz holds its weights and search state instead
      step_<N>.vecnorm.pkl VecNormalize state (running means, return statistics)
      latest.json          {"step": N, "model": ..., "vecnorm": ...}: written last
    model.zip, obs_norm.npz  the final policy and its observation normalisation (ars:
                           model.npz)
    eval.json, tb/         evaluation results, TensorBoard logs

Every file is written to a temporary name in the same folder and renamed into place
(``os.replace`` is atomic on POSIX), and ``latest.json`` only ever points at complete
files, so an interrupted run always resumes from its last good checkpoint.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

KEEP_CHECKPOINTS = 3


class CheckpointError(RuntimeError):
    """A run folder or checkpoint that cannot be used (missing, corrupt, other task)."""


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: Path, write: Callable[[Path], Any]) -> None:
    """``write(tmp_path)``, then rename onto ``path``; the temporary file never lingers."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        # mkstemp creates the file 0600; give it the mode a plain open() would (umask).
        os.chmod(tmp, 0o666 & ~_umask())
        write(Path(tmp))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


_TEMPORARY = re.compile(
    r"\.(step_\d+\.(zip|npz)|step_\d+\.vecnorm\.pkl|latest\.json|model\.(zip|npz)|obs_norm\.npz"
    r"|config\.yaml|eval\.json|pretrain\.json)\..+"
)
"""Names :func:`atomic_write` gives its temporary files in a run folder."""


def remove_stale_temporaries(run_dir: Path) -> list[Path]:
    """Delete the temporary files a killed :func:`atomic_write` left in a run folder (and
    its ``checkpoints/``); the removed paths."""
    removed = []
    for folder in (run_dir, run_dir / "checkpoints"):
        for path in folder.glob(".*") if folder.is_dir() else ():
            if path.is_file() and _TEMPORARY.fullmatch(path.name):
                path.unlink()
                removed.append(path)
    return removed


def check_new_run_dir(run_dir: Path) -> None:
    """Refuse a folder a new run must not use: one holding a run (resume it instead) or
    anything else (the run's files could overwrite it), or a file. Temporaries of this
    package's own killed writes do not count (they are removed)."""
    if (run_dir / "config.yaml").exists():
        raise CheckpointError(
            f"{run_dir} already holds a run; use --resume {run_dir} or choose another --run-dir"
        )
    if run_dir.is_dir():  # a run killed while writing its config left only a temporary
        remove_stale_temporaries(run_dir)
    if run_dir.is_dir() and any(run_dir.iterdir()):
        raise CheckpointError(
            f"{run_dir} is not empty and holds no run (its files could be overwritten); "
            "choose a new or empty --run-dir"
        )
    if run_dir.exists() and not run_dir.is_dir():
        raise CheckpointError(f"{run_dir} is a file; choose a new or empty --run-dir")


def atomic_write_text(path: Path, text: str) -> None:
    """Atomic text file."""
    atomic_write(path, lambda p: p.write_text(text))


def save_checkpoint(run_dir: Path, model: Any, vecnorm: Any | None, suffix: str = ".zip") -> Path:
    """Save model (+ VecNormalize) at its current step; update ``latest.json`` last.
    ``model.save(path)`` writes the model file, ``step_<N><suffix>``."""
    step = int(model.num_timesteps)
    folder = run_dir / "checkpoints"
    model_path = folder / f"step_{step}{suffix}"
    atomic_write(model_path, lambda p: model.save(p))
    entry: dict[str, Any] = {"step": step, "model": model_path.name, "vecnorm": None}
    if vecnorm is not None:
        norm_path = folder / f"step_{step}.vecnorm.pkl"
        atomic_write(norm_path, lambda p: vecnorm.save(str(p)))
        entry["vecnorm"] = norm_path.name
    atomic_write_text(folder / "latest.json", json.dumps(entry) + "\n")
    _prune(folder, {model_path.name, entry["vecnorm"]}, suffix)
    return model_path


def _prune(folder: Path, keep: set[str | None], suffix: str) -> None:
    steps = sorted(
        (int(p.stem.split("_")[1]) for p in folder.glob(f"step_*{suffix}")), reverse=True
    )
    for step in steps[KEEP_CHECKPOINTS:]:
        for path in (folder / f"step_{step}{suffix}", folder / f"step_{step}.vecnorm.pkl"):
            if path.name not in keep and path.exists():
                path.unlink()


def latest_checkpoint(run_dir: Path, suffix: str = ".zip") -> tuple[Path, Path | None, int]:
    """``(model, vecnorm or None, step)`` of the newest complete checkpoint (model files
    ``step_<N><suffix>``)."""
    pointer = run_dir / "checkpoints" / "latest.json"
    if not pointer.is_file():
        raise CheckpointError(f"{run_dir}: no checkpoint to resume from (missing {pointer})")
    try:
        entry = json.loads(pointer.read_text())
        step = entry["step"]
        if isinstance(step, bool) or not isinstance(step, int) or step < 0:
            raise ValueError(f"step must be an integer >= 0, got {step!r}")
        names = {"model": f"step_{step}{suffix}", "vecnorm": f"step_{step}.vecnorm.pkl"}
        for key in ("model", "vecnorm"):  # only this run's own files, nothing elsewhere
            if entry.get(key) not in (names[key], None if key == "vecnorm" else names[key]):
                raise ValueError(f"{key} must be {names[key]!r}, got {entry.get(key)!r}")
        model = run_dir / "checkpoints" / names["model"]
        norm = run_dir / "checkpoints" / names["vecnorm"] if entry.get("vecnorm") else None
    except (ValueError, KeyError, TypeError, AttributeError) as err:
        raise CheckpointError(f"{pointer}: corrupt checkpoint index ({err})") from None
    for path in (model, norm):
        if path is not None and not path.is_file():
            raise CheckpointError(f"{run_dir}: checkpoint file {path.name} is missing")
    return model, norm, step


def save_obs_norm(path: Path, vecnorm: Any | None) -> None:
    """The observation normalisation a deployed policy needs (mean, var, clip), as npz."""

    def write(p: Path) -> None:
        with open(p, "wb") as fh:
            if vecnorm is None or not vecnorm.norm_obs:
                np.savez(fh, enabled=False)
            else:
                np.savez(
                    fh,
                    enabled=True,
                    mean=vecnorm.obs_rms.mean,
                    var=vecnorm.obs_rms.var,
                    clip=vecnorm.clip_obs,
                    epsilon=vecnorm.epsilon,
                )

    atomic_write(path, write)
