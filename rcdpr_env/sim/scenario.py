"""Scenarios: a system, a payload reference and an internal motion, run in closed loop.

A scenario YAML (``configs/scenarios/NAME.yaml``) holds::

    scenario:
      system: paper_sim            # a configs/systems name or path
      system_overrides: {}         # optional dotted keys, as load_system_config takes
      duration: 30.0               # s
      reference: {kind: ...}       # rcdpr_env.sim.references.make_reference
      internal_motion: {kind: ...} # rcdpr_env.sim.strategies.make_strategy

:func:`run_scenario` returns the time series (sampled at the control rate) that
``rcdpr-reproduce`` saves as ``timeseries.npz``; :func:`scenario_metrics` reduces it to
the numbers the paper's claims are checked against.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rcdpr_env.config import SystemConfig, config_dir, load_system_config, parse_override
from rcdpr_env.core.geometry import Array, quat_to_rotation, rotation_error, rotation_to_quat
from rcdpr_env.core.tension import TensionResult
from rcdpr_env.sim.loop import ClosedLoop, TickOutput
from rcdpr_env.sim.references import make_reference
from rcdpr_env.sim.strategies import make_strategy
from rcdpr_env.validation import load_yaml

SETTLE_TIME = 1.0
"""s at the start of a run that the metrics leave out (the controller settles)."""

_SCENARIO_KEYS = {"system", "system_overrides", "duration", "reference", "internal_motion"}


@dataclass(frozen=True)
class Scenario:
    """A resolved scenario: its name, system config and the raw specs of its parts."""

    name: str
    system: SystemConfig
    duration: float
    reference: Mapping[str, Any]
    internal_motion: Mapping[str, Any]

    def build_loop(self) -> ClosedLoop:
        """A fresh closed loop for this scenario."""
        return ClosedLoop(
            self.system,
            make_reference(self.reference),
            make_strategy(self.internal_motion, self.system.num_drones),
        )


def load_scenario(
    source: str | Path, system_overrides: Sequence[str] = (), duration: float | None = None
) -> Scenario:
    """Load ``configs/scenarios/NAME.yaml`` (or a path); errors name the offending key.

    ``duration`` (s), when given, replaces the scenario's own (short test runs).
    """
    path = Path(source)
    if not path.suffix:
        path = config_dir() / "scenarios" / f"{source}.yaml"
    if not path.is_file():
        available = sorted(p.stem for p in (config_dir() / "scenarios").glob("*.yaml"))
        raise FileNotFoundError(f"scenario {str(source)!r} not found; available: {available}")
    try:
        raw = load_yaml(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: unreadable YAML ({' '.join(str(err).split())})") from None
    data = raw.get("scenario", raw) if isinstance(raw, dict) else None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping under 'scenario'")
    unknown = set(data) - _SCENARIO_KEYS
    if unknown:
        raise ValueError(
            f"scenario.{sorted(unknown)[0]}: unknown key; allowed: {sorted(_SCENARIO_KEYS)}"
        )
    for key in ("system", "duration", "reference", "internal_motion"):
        if key not in data:
            raise ValueError(f"scenario.{key}: missing")
    overrides = dict(data.get("system_overrides") or {})
    overrides.update(parse_override(text) for text in system_overrides)
    system = load_system_config(data["system"], overrides or None)
    duration = float(data["duration"] if duration is None else duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"scenario.duration: must be finite and > 0 s, got {duration}")
    return Scenario(path.stem, system, duration, data["reference"], data["internal_motion"])


def _at_lower(tension: TensionResult) -> int:
    return int(np.count_nonzero(tension.active_lower))


def run_scenario(
    scenario: Scenario, on_tick: Callable[[ClosedLoop, TickOutput], None] | None = None
) -> dict[str, Array]:
    """Run the closed loop for the scenario's duration; return the recorded time series.

    ``on_tick(loop, output)`` is called after every tick (progress, video frames).
    """
    loop = scenario.build_loop()
    cfg = scenario.system
    num_ticks = round(scenario.duration / cfg.timing.control_dt)
    ticks: list[TickOutput] = []
    for _ in range(num_ticks):
        out = loop.tick()
        ticks.append(out)
        if on_tick is not None:
            on_tick(loop, out)
        if not out.stable:
            break
    return tick_timeseries(ticks, cfg)


def tick_timeseries(ticks: Sequence[TickOutput], cfg: SystemConfig) -> dict[str, Array]:
    """The ticks as the arrays of `timeseries.npz` (time, poses, tensions, the system's
    constants), the layout the paper's plots read (`rcdpr_train.report.plots`)."""

    def stack(get: Callable[[TickOutput], Any]) -> Array:
        return np.array([get(o) for o in ticks])

    payload_pos = stack(lambda o: o.payload.position)
    drone_pos = stack(lambda o: o.drones.position)
    rotations = stack(lambda o: o.payload.rotation)
    # Measured cable directions in the payload frame: n_L = Rᵀ n.
    cable_dirs_local = np.einsum("tji,tmj->tmi", rotations, stack(lambda o: o.cable_dirs))
    horizontal = drone_pos[:, :, :2] - payload_pos[:, None, :2]
    return {
        "t": stack(lambda o: o.time),
        "payload_pos": payload_pos,
        "payload_pos_ref": stack(lambda o: o.reference.position),
        "payload_quat": stack(lambda o: rotation_to_quat(o.payload.rotation)),
        "payload_quat_ref": stack(lambda o: rotation_to_quat(o.reference.rotation)),
        "drone_pos": drone_pos,
        "drone_pos_ref": stack(lambda o: o.anchors_ref.position),
        "tension_cmd": stack(lambda o: o.tension.tensions),
        "tension_meas": stack(lambda o: o.tension_meas),
        "tension_cmd_no_td": stack(lambda o: o.tension_no_td),
        "td_feasible": stack(lambda o: o.tension.feasible),
        "cables_at_t_min": stack(lambda o: _at_lower(o.tension)),
        "cable_dirs_local": cable_dirs_local,
        "cable_dists": stack(lambda o: o.cable_dists),
        "formation_radius": np.linalg.norm(horizontal, axis=-1).mean(axis=1),
        "stable": np.array(bool(ticks[-1].stable) if ticks else True),
        "attach_points": np.asarray(cfg.attach_points),
        "cable_length": np.asarray(cfg.cable_lengths),
        "t_min": np.array(cfg.tension.t_min),
        "t_max": np.array(cfg.tension.t_max),
        "task_dofs": np.array(cfg.task_dofs),
        "control_dt": np.array(cfg.timing.control_dt),
    }


def _angle_between(a: Array, b: Array) -> Array:
    return np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))


def scenario_metrics(ts: Mapping[str, Array], settle_time: float = SETTLE_TIME) -> dict[str, float]:
    """Summary numbers of a run; ``settle_time`` seconds at the start are excluded."""
    keep = ts["t"] >= ts["t"][0] + settle_time
    if not keep.any():
        run = float(ts["t"][-1] + ts["control_dt"]) if len(ts["t"]) else 0.0
        raise ValueError(
            f"a run of {run:g} s is too short for the metrics, which leave out the first "
            f"{settle_time:g} s: run longer than that"
        )
    pos_diff = (ts["payload_pos"] - ts["payload_pos_ref"])[keep]
    pos_err = np.linalg.norm(pos_diff, axis=1)
    controlled = [k for k, dof in enumerate("xyz") if dof in set(ts["task_dofs"].tolist())]
    task_err = np.linalg.norm(pos_diff[:, controlled], axis=1)
    q, q_ref = ts["payload_quat"][keep], ts["payload_quat_ref"][keep]
    rot_err = np.array(
        [
            np.linalg.norm(rotation_error(quat_to_rotation(b), quat_to_rotation(a)))
            for a, b in zip(q, q_ref, strict=True)
        ]
    )
    dirs = ts["cable_dirs_local"][keep]
    drift = _angle_between(dirs, dirs[0][None])
    cmd, meas = ts["tension_cmd"][keep], ts["tension_meas"][keep]
    length_dev = np.abs(ts["cable_dists"][keep] / ts["cable_length"] - 1.0)
    radius = ts["formation_radius"]
    return {
        "duration_s": float(ts["t"][-1] + ts["control_dt"]),
        "stable": float(bool(ts["stable"])),
        "payload_pos_rms_cm": float(100 * np.sqrt(np.mean(pos_err**2))),
        "payload_pos_max_cm": float(100 * pos_err.max()),
        "payload_task_pos_rms_cm": float(100 * np.sqrt(np.mean(task_err**2))),
        "payload_task_pos_max_cm": float(100 * task_err.max()),
        "payload_rot_rms_deg": float(np.degrees(np.sqrt(np.mean(rot_err**2)))),
        "payload_rot_max_deg": float(np.degrees(rot_err.max())),
        "payload_drift_cm": float(
            100 * np.linalg.norm(ts["payload_pos"][keep] - ts["payload_pos"][keep][0], axis=1).max()
        ),
        "tension_cmd_min": float(cmd.min()),
        "tension_cmd_max": float(cmd.max()),
        "tension_no_td_min": float(ts["tension_cmd_no_td"][keep].min()),
        "tension_meas_min": float(meas.min()),
        "tension_meas_cmd_rms": float(np.sqrt(np.mean((meas - cmd) ** 2))),
        "td_feasible_fraction": float(np.mean(ts["td_feasible"][keep])),
        "max_cables_at_t_min": float(ts["cables_at_t_min"][keep].max()),
        "cable_dir_drift_max_deg": float(np.degrees(drift.max())),
        "cable_length_dev_max_rel": float(length_dev.max()),
        "formation_radius_start": float(radius[0]),
        "formation_radius_min": float(radius.min()),
        "formation_radius_max": float(radius.max()),
        "formation_radius_end": float(radius[-1]),
    }
