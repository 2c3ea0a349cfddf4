"""Stepping and readout of the MuJoCo model: the physics side of the closed loop.

States are read from ``qpos``/``qvel`` (exact for the current instant). Measured
tensions come from the ``tendonlimitfrc`` sensors (or the rigid-link equality
forces), which MuJoCo computes inside ``mj_step`` for the state *before* that step's
integration: they lag the state by one physics step (docs/model.md §7).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from rcdpr_env.config import SystemConfig
from rcdpr_env.core.control import DroneCommand, DroneStates, PayloadState
from rcdpr_env.core.geometry import Array, quat_to_rotation
from rcdpr_env.sim.model import ModelIndex, SpecHook, build_model
from rcdpr_env.sim.ticks import is_stable


class NativeHandles(NamedTuple):
    """What compiled code needs to step this simulator and read it
    (:mod:`rcdpr_env.sim.compiled_run`): the C addresses of ``mjModel``/``mjData``, views of
    its arrays, the warning counters and the actuator and sensor addresses."""

    model_address: int
    data_address: int
    qpos: Array
    qvel: Array
    ctrl: Array
    sensordata: Array
    warnings: NDArray[np.int32]  # per mjtWarning: how often it was raised since the reset
    badqacc: int  # index of mjWARN_BADQACC in warnings
    thrust_actuators: NDArray[np.int64]  # (m,) int64
    torque_actuators: NDArray[np.int64]  # (m, 3) int64
    tension_sensors: NDArray[np.int64]  # (m,) int64, sensordata addresses (slack model)


class Simulator:
    """Owns ``MjModel``/``MjData`` built from a :class:`SystemConfig`; named getters on top."""

    def __init__(self, cfg: SystemConfig, extra: SpecHook | None = None) -> None:
        self.cfg = cfg
        self.model, self.index = build_model(cfg, extra)
        self.data = mujoco.MjData(self.model)
        idx: ModelIndex = self.index
        self._payload_q = slice(idx.payload_qpos, idx.payload_qpos + 7)
        self._payload_v = slice(idx.payload_qvel, idx.payload_qvel + 6)
        self._drone_q = idx.drone_qpos[:, None] + np.arange(7)
        self._drone_v = idx.drone_qvel[:, None] + np.arange(6)
        self._attach_local = np.asarray(cfg.attach_points)
        self._eq_to_cable = {int(e): i for i, e in enumerate(self.index.cable_equalities)}
        self._native: NativeHandles | None = None
        self._thrust_range = self.model.actuator_ctrlrange[idx.thrust_actuators].copy()
        self.reset()

    def __getstate__(self) -> dict[str, object]:
        """Pickle / deep-copy state: without the native handles (a copy has its own
        ``MjData``; its handles are made on first use)."""
        return {**self.__dict__, "_native": None}

    @property
    def native(self) -> NativeHandles:
        """Handles for compiled stepping; valid while this simulator lives (MuJoCo never
        moves the arrays of an ``MjData``)."""
        if self._native is None:
            self._native = self._native_handles()
        return self._native

    def _native_handles(self) -> NativeHandles:
        d, idx = self.data, self.index
        return NativeHandles(
            self.model._address,
            d._address,
            d.qpos,
            d.qvel,
            d.ctrl,
            d.sensordata,
            d.warning.number,
            int(mujoco.mjtWarning.mjWARN_BADQACC),
            idx.thrust_actuators.astype(np.int64),
            idx.torque_actuators.astype(np.int64),
            idx.tension_sensors.astype(np.int64),
        )

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return float(self.data.time)

    def reset(self, drone_quats: Array | None = None) -> None:
        """Return to the ``hover`` keyframe, optionally with given drone attitudes (m, 4),
        every drone's full thrust restored."""
        self.model.actuator_ctrlrange[self.index.thrust_actuators] = self._thrust_range
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        if drone_quats is not None:
            self.data.qpos[self._drone_q[:, 3:]] = drone_quats
        mujoco.mj_forward(self.model, self.data)

    def payload_state(self) -> PayloadState:
        """Pose of O_L and its world-frame twist ``(ṗ, ω)``."""
        q = self.data.qpos[self._payload_q]
        v = self.data.qvel[self._payload_v]
        R = quat_to_rotation(q[3:], renormalize=False)
        return PayloadState(q[:3].copy(), R, np.concatenate([v[:3], R @ v[3:]]))

    def payload_quat(self) -> Array:
        """Payload orientation quaternion (w, x, y, z)."""
        return self.data.qpos[self._payload_q][3:].copy()

    def drone_states(self) -> DroneStates:
        """Positions, velocities, rotations and body rates of the m drones."""
        q = self.data.qpos[self._drone_q]
        v = self.data.qvel[self._drone_v]
        return DroneStates(
            q[:, :3].copy(),
            v[:, :3].copy(),
            quat_to_rotation(q[:, 3:], renormalize=False),
            v[:, 3:].copy(),
        )

    def attachment_points(self, payload: PayloadState) -> Array:
        """World positions of the attachment points B_i for a payload pose."""
        return payload.position + self._attach_local @ payload.rotation.T

    def measured_tensions(self) -> Array:
        """Cable tensions (N, >= 0) from the last physics step."""
        if self.cfg.cable_model == "slack":
            return self.data.sensordata[self.index.tension_sensors].copy()
        return self._rigid_tensions()

    def _rigid_tensions(self) -> Array:
        d = self.data
        rows = np.nonzero(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)[0]
        tensions = np.zeros(self.cfg.num_drones)
        for r in rows:
            i = self._eq_to_cable.get(int(d.efc_id[r]))
            if i is not None:
                # Equality force acts to shorten a stretched tendon: tension = -efc_force.
                tensions[i] = -d.efc_force[r]
        return tensions

    def set_max_thrust(self, max_thrust: Array) -> None:
        """Each drone's largest thrust (N) until the next reset: MuJoCo clamps the
        commanded thrust to it (a drone that lost part of its thrust)."""
        self.model.actuator_ctrlrange[self.index.thrust_actuators, 1] = max_thrust

    def apply_forces(self, payload_force: Array, drone_forces: Array) -> None:
        """External world-frame forces (N) at the centres of mass, e.g. wind; kept until reset."""
        self.data.xfrc_applied[self.index.payload_body, :3] = payload_force
        self.data.xfrc_applied[self.index.drone_bodies, :3] = drone_forces

    def apply(self, command: DroneCommand) -> None:
        """Write thrusts and body torques into ``ctrl``."""
        self.data.ctrl[self.index.thrust_actuators] = command.thrust
        self.data.ctrl[self.index.torque_actuators] = command.torque

    def step(self, substeps: int) -> bool:
        """Advance ``substeps`` physics steps; False (and state untouched after) on blow-up."""
        self.advance(substeps)
        return self.is_stable()

    def advance(self, substeps: int) -> None:
        """``substeps`` raw ``mj_step`` calls, nothing else (safe in a worker thread:
        MuJoCo releases the GIL while it steps)."""
        model, data = self.model, self.data
        for _ in range(substeps):
            mujoco.mj_step(model, data)

    def is_stable(self) -> bool:
        """True while the state is finite, speeds are bounded and MuJoCo raised no bad-acc
        (:func:`rcdpr_env.sim.ticks.is_stable`, the check every tick path runs)."""
        h = self.native
        return bool(is_stable(h.qpos, h.qvel, h.warnings, h.badqacc))
