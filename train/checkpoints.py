"""Run folders and atomic checkpoints: nothing already saved is torn or lost.

A run folder holds::

    config.yaml            the resolved TrainConfig (written once, at the start)
    checkpoints/
      step_<N>.zip         PPO model (policy, optimiser, step count); an ars run's
                           step_<N>.npz holds its weights and search state instead
      step_<N>.vecnorm.pkl VecNormalize state (running means, return statistics)
      latest.json          {"step": N, "model": ..., "vecnorm": ..., "trained_with":
                           the settings that shaped the checkpoint}: written last
    model.zip, obs_norm.npz  the final policy and its observation normalisation (ars:
                           model.npz)
    eval.json, tb/         evaluation results, TensorBoard logs

Every file is written to a temporary name in the same folder and renamed into place
(``os.replace`` is atomic on POSIX), and ``latest.json`` only ever points at complete
files, so an interrupted run always resumes from its last good checkpoint.

What a folder holds (:func:`run_state`) decides what may happen there: a new run starts
only in a new or empty folder (:func:`check_new_run_dir`), and ``--resume`` continues from
the latest checkpoint, with the settings it was trained with, or starts over a run that
has trained nothing yet (:func:`resume_from_checkpoint`). Nothing a run has trained is
ever overwritten by another start.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Callable, Mapping
from enum import Enum, auto
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rcdpr_train.config import RESUME_SETTINGS, TrainConfig, train_config_from_dict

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


def _temporaries(run_dir: Path) -> list[Path]:
    """The temporary files of :func:`atomic_write` in a run folder and its ``checkpoints/``."""
    return [
        path
        for folder in (run_dir, run_dir / "checkpoints")
        for path in (folder.glob(".*") if folder.is_dir() else ())
        if path.is_file() and _TEMPORARY.fullmatch(path.name)
    ]


def remove_stale_temporaries(run_dir: Path) -> list[Path]:
    """Delete the temporary files a killed :func:`atomic_write` left in a run folder (and
    its ``checkpoints/``); the removed paths. Only for a run about to write there: a run
    still writing would lose its file."""
    removed = _temporaries(run_dir)
    for path in removed:
        path.unlink()
    return removed


TRAINED = ("model.zip", "model.npz", "obs_norm.npz", "best")
"""What only training writes into a run folder: the policy of its final save (``model.zip``
and ``obs_norm.npz``; ``model.npz`` for ars) and the best evaluated one (``best/``)."""


class RunState(Enum):
    """What a folder holds, as far as a run is concerned (:func:`run_state`)."""

    NEW = auto()  # no folder, or an empty one: a new run may start there
    FOREIGN = auto()  # a file, or a folder of files that are no run: no run writes there
    STARTED = auto()  # a config, no checkpoint, nothing trained: --resume starts it over
    CHECKPOINTED = auto()  # a config and a checkpoint: --resume continues from it
    ORPHANED = auto()  # a config and a trained policy without a checkpoint: untouchable


def trained_output(run_dir: Path) -> Path | None:
    """The first of :data:`TRAINED` in ``run_dir``, if any."""
    return next((run_dir / name for name in TRAINED if (run_dir / name).exists()), None)


def run_state(run_dir: Path) -> RunState:
    """What ``run_dir`` holds; temporaries of this package's writes do not count (a run
    killed while writing its config leaves only one). Nothing is changed."""
    if not run_dir.exists():
        return RunState.NEW
    if not run_dir.is_dir():
        return RunState.FOREIGN
    if not (run_dir / "config.yaml").exists():
        others = set(run_dir.iterdir()) - set(_temporaries(run_dir))
        return RunState.FOREIGN if others else RunState.NEW
    if (run_dir / "checkpoints" / "latest.json").exists():
        return RunState.CHECKPOINTED
    return RunState.ORPHANED if trained_output(run_dir) else RunState.STARTED


def check_new_run_dir(run_dir: Path) -> None:
    """Refuse a folder a new run must not use: one holding a run (resume it instead), a
    trained run whose checkpoints are gone, anything else (the run's files could overwrite
    it), or a file. A new or empty folder is cleared of the temporaries of killed writes."""
    state = run_state(run_dir)
    if state is RunState.NEW and run_dir.is_dir():
        remove_stale_temporaries(run_dir)
    if state in (RunState.STARTED, RunState.CHECKPOINTED):
        raise CheckpointError(
            f"{run_dir} already holds a run; use --resume {run_dir} or choose another --run-dir"
        )
    if state is RunState.ORPHANED:
        raise CheckpointError(
            f"{run_dir} already holds a trained run ({trained_output(run_dir)}) whose "
            "checkpoints are gone; choose another --run-dir"
        )
    if state is RunState.FOREIGN and run_dir.is_dir():
        raise CheckpointError(
            f"{run_dir} is not empty and holds no run (its files could be overwritten); "
            "choose a new or empty --run-dir"
        )
    if state is RunState.FOREIGN:
        raise CheckpointError(f"{run_dir} is a file; choose a new or empty --run-dir")


def resume_from_checkpoint(run_dir: Path, cfg: TrainConfig) -> bool:
    """What ``--resume`` does with the run ``cfg`` (its ``config.yaml``) in ``run_dir``:
    True, continue from the latest checkpoint (which was trained with ``cfg``'s settings:
    :func:`check_trained_with`); False, start it over (it stopped before its first
    checkpoint and has trained nothing); either way the temporaries of killed writes are
    removed first. ``CheckpointError``, with nothing changed, where it may do neither: a
    trained policy is there without a checkpoint, and starting over would overwrite it."""
    state = run_state(run_dir)
    if state is RunState.CHECKPOINTED:
        check_trained_with(run_dir, cfg)
    if state in (RunState.STARTED, RunState.CHECKPOINTED):
        remove_stale_temporaries(run_dir)
        return state is RunState.CHECKPOINTED
    if state is RunState.ORPHANED:
        raise CheckpointError(
            f"{trained_output(run_dir)}: this run has trained but has no checkpoint to "
            f"resume from ({run_dir / 'checkpoints' / 'latest.json'} is missing), and starting "
            "over would overwrite it; move the run's files elsewhere first, or train into "
            "another --run-dir"
        )
    raise CheckpointError(f"{run_dir} is not a run folder (no config.yaml)")


def _flat(data: Mapping[str, Any], prefix: str = "train.") -> dict[str, str]:
    """Dotted keys of nested settings, each value as JSON text (so that NaN equals NaN)."""
    out: dict[str, str] = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = json.dumps(value, sort_keys=True, default=str)
    return out


def setting_differences(then: Mapping[str, Any], now: Mapping[str, Any]) -> list[str]:
    """``"train.KEY is NOW, was THEN"`` for every dotted setting that differs between two
    nested mappings of settings (JSON data, e.g. :meth:`TrainConfig.training_settings`)."""
    a, b = _flat(then), _flat(now)
    return [
        f"{key} is {b.get(key, 'unset')}, was {a.get(key, 'unset')}"
        for key in sorted(a.keys() | b.keys())
        if a.get(key) != b.get(key)
    ]


def check_trained_with(run_dir: Path, cfg: TrainConfig) -> None:
    """Refuse to resume ``run_dir`` with ``cfg`` where a setting that shapes training
    differs from what its latest checkpoint was trained with (``latest.json``'s
    ``trained_with``), naming each; :data:`~rcdpr_train.config.RESUME_SETTINGS` may differ.
    An index that does not parse is left to the engine's loader to report; one written
    before this record existed (without it) cannot be checked."""
    pointer = run_dir / "checkpoints" / "latest.json"
    try:
        entry = json.loads(pointer.read_text())
    except (OSError, ValueError):
        return
    if not isinstance(entry, dict) or "trained_with" not in entry:
        return
    if not isinstance(entry["trained_with"], Mapping):
        raise CheckpointError(f"{pointer}: corrupt checkpoint index (trained_with is no mapping)")
    differences = "; ".join(setting_differences(entry["trained_with"], cfg.training_settings()))
    if differences:
        raise CheckpointError(
            f"{run_dir / 'config.yaml'} differs from what checkpoint {entry.get('model')} was "
            f"trained with: {differences}; restore it, or start a new run (on --resume only "
            f"{', '.join(RESUME_SETTINGS)} may change)"
        )


def load_run_config(run_dir: Path) -> TrainConfig:
    """The resolved config saved in a run folder."""
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise CheckpointError(f"{run_dir} is not a run folder (no config.yaml)")
    try:
        return train_config_from_dict(yaml.safe_load(path.read_text()))
    except yaml.YAMLError as err:
        raise CheckpointError(f"{path}: unreadable ({err})") from None


def atomic_write_text(path: Path, text: str) -> None:
    """Atomic text file."""
    atomic_write(path, lambda p: p.write_text(text))


def save_checkpoint(
    run_dir: Path, model: Any, vecnorm: Any | None, cfg: TrainConfig, suffix: str = ".zip"
) -> Path:
    """Save model (+ VecNormalize) of the run ``cfg`` at its current step; update
    ``latest.json`` last, with what it was trained with. ``model.save(path)`` writes the
    model file, ``step_<N><suffix>``."""
    step = int(model.num_timesteps)
    folder = run_dir / "checkpoints"
    model_path = folder / f"step_{step}{suffix}"
    atomic_write(model_path, lambda p: model.save(p))
    entry: dict[str, Any] = {"step": step, "model": model_path.name, "vecnorm": None}
    if vecnorm is not None:
        norm_path = folder / f"step_{step}.vecnorm.pkl"
        atomic_write(norm_path, lambda p: vecnorm.save(str(p)))
        entry["vecnorm"] = norm_path.name
    entry["trained_with"] = cfg.training_settings()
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
