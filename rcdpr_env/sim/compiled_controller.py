"""The compiled controller of one closed loop: its constants, warm starts and outputs.

:class:`CompiledController` packs a system design's constants for
:func:`rcdpr_env.sim.compiled_tick.tick_from_state` once, keeps the tension solver's
warm starts from tick to tick, builds each tick's named inputs from the simulator's state
and turns the compiled outputs into the :class:`rcdpr_env.sim.loop.TickOutput` that the
numpy path gives. Used by :class:`~rcdpr_env.sim.loop.ClosedLoop` with ``backend:
numba`` (one tick, or a run with its physics: :mod:`rcdpr_env.sim.compiled_run`) and by
:mod:`rcdpr_env.sim.batch` (K loops of one design in one call).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from rcdpr_env.config import SystemConfig
from rcdpr_env.core import control_kernels as kernels
from rcdpr_env.core.control import DroneCommand, DroneStates, PayloadState
from rcdpr_env.core.dynamics import RigidBodyParams
from rcdpr_env.core.geometry import Array
from rcdpr_env.core.kinematics import PointKinematics
from rcdpr_env.core.tension import BoundedProblem
from rcdpr_env.sim.compiled_tick import (
    PER_SYSTEM_INPUTS,
    Addresses,
    TickInputs,
    TickResult,
    tick_batch,
    tick_from_state,
)
from rcdpr_env.sim.simulator import Simulator
from rcdpr_env.sim.ticks import NOT_MEASURED, TickOutput, TickPlan


def state_addresses(sim: Simulator) -> Addresses:
    """``qpos``/``qvel`` addresses the compiled tick reads: payload, drones."""
    idx = sim.index
    payload = np.array([idx.payload_qpos, idx.payload_qvel], dtype=np.int64)
    return payload, idx.drone_qpos.astype(np.int64), idx.drone_qvel.astype(np.int64)


class CompiledController:
    """The controller of a tick as one compiled call, for one system design."""

    def __init__(
        self,
        cfg: SystemConfig,
        body: RigidBodyParams,
        attach_local: Array,
        lengths: Array,
        selection: Array,
        yaw_d: Array,
    ) -> None:
        scalars = np.zeros(kernels.NUM_SCALARS)
        scalars[kernels.S_MASS] = cfg.payload.mass
        scalars[kernels.S_GRAVITY] = cfg.gravity
        scalars[kernels.S_DRONE_KP] = cfg.gains.drone_kp
        scalars[kernels.S_DRONE_KD] = cfg.gains.drone_kd
        scalars[kernels.S_ATT_KR] = cfg.gains.att_kR
        scalars[kernels.S_ATT_KOMEGA] = cfg.gains.att_kOmega
        scalars[kernels.S_MAX_THRUST] = cfg.drone.max_thrust
        scalars[kernels.S_RELAX_WEIGHT] = cfg.td_relax_weight
        m = cfg.num_drones

        def f64(x: object) -> Array:
            return np.ascontiguousarray(x, dtype=float)

        self.constants: tuple[Array, ...] = (
            f64(attach_local),
            f64(lengths),
            f64(selection),
            f64(body.com_local),
            f64(body.inertia_com),
            f64(cfg.gains.payload_kp),
            f64(cfg.gains.payload_kd),
            f64(np.full(m, cfg.drone.mass)),
            f64(cfg.drone.inertia),
            f64(cfg.drone.max_torque),
            f64(yaw_d),
            f64(np.full(m, cfg.tension.t_min)),
            f64(np.full(m, cfg.tension.t_max)),
            scalars,
        )
        """The design constants of :func:`tick_from_state`, in its order (each cable's
        tension bounds among them: :meth:`set_upper_bounds` changes them)."""
        self.bounds = BoundedProblem(
            m, cfg.num_task_dofs, cfg.tension.t_min, cfg.tension.t_max, cfg.td_relax_weight
        )
        self.control_dt = cfg.timing.control_dt
        self._nominal_upper = self.bounds.t_hi.copy()
        self.reset()

    def same_design(self, other: CompiledController) -> bool:
        """Whether both run on the same constants (so one batched call serves both)."""
        return all(
            np.array_equal(a, b) for a, b in zip(self.constants, other.constants, strict=True)
        )

    def set_upper_bounds(self, t_hi: Array) -> None:
        """Each cable's upper tension bound from now on (checked by :attr:`bounds`)."""
        self.bounds.set_upper_bounds(t_hi)
        self.constants = (*self.constants[:-2], self.bounds.t_hi.copy(), self.constants[-1])

    def reset(self) -> None:
        """Nominal bounds, cold warm starts: the same reset gives the same trajectory,
        whatever ran before."""
        if not np.array_equal(self.bounds.t_hi, self._nominal_upper):
            self.set_upper_bounds(self._nominal_upper)
        self.lam = np.zeros(self.bounds.n)
        """The tension solver's multipliers the next tick starts from."""
        self.t_relaxed = self.bounds.t_mid.copy()
        """Its last relaxed solution, the next relaxed solve's start."""

    def inputs(
        self,
        sim: Simulator,
        addresses: Addresses,
        plan: TickPlan,
        n_ref: Array,
    ) -> TickInputs:
        """Per-tick inputs of :func:`tick_from_state` for the simulator's current state."""
        f64 = np.ascontiguousarray
        ref = plan.reference
        return TickInputs(
            sim.data.qpos,
            sim.data.qvel,
            *addresses,
            f64(ref.position, dtype=float),
            f64(ref.rotation, dtype=float),
            f64(ref.velocity, dtype=float),
            f64(ref.acceleration, dtype=float),
            f64(plan.omega_n, dtype=float),
            f64(plan.omega_n_dot, dtype=float),
            f64(n_ref, dtype=float),
            self.control_dt,
        )

    def call(self, inputs: TickInputs) -> TickResult:
        """One compiled tick; keeps its warm starts for the next."""
        result = TickResult._make(
            tick_from_state(*inputs, self.constants, self.lam, self.t_relaxed)
        )
        self.adopt(result)
        return result

    def adopt(self, result: TickResult) -> None:
        """Take a tick's warm starts (a tick computed elsewhere: a batch, a compiled run)."""
        self.lam, self.t_relaxed = result.lam, result.t_relaxed

    @staticmethod
    def call_batch(
        controllers: Sequence[CompiledController], inputs: Sequence[TickInputs]
    ) -> list[TickResult]:
        """:meth:`call` for K controllers of one design in one compiled call
        (:func:`tick_batch`); each result is exactly what :meth:`call` gives alone.
        Controllers whose constants differ (cable lengths of a randomised episode, the
        bounds after a drone fault) are called one by one."""
        first = controllers[0]
        if not all(c.same_design(first) for c in controllers[1:]):
            return [c.call(x) for c, x in zip(controllers, inputs, strict=True)]
        per_system: dict[str, Any] = {
            name: np.stack([getattr(x, name) for x in inputs]) for name in PER_SYSTEM_INPUTS
        }
        stacked = inputs[0]._replace(**per_system)  # one design: only these are stacked
        outputs = tick_batch(
            *stacked,
            first.constants,
            np.stack([c.lam for c in controllers]),
            np.stack([c.t_relaxed for c in controllers]),
        )
        results = [TickResult._make([o[k] for o in outputs]) for k in range(len(controllers))]
        for controller, result in zip(controllers, results, strict=True):
            controller.adopt(result)
        return results

    @staticmethod
    def states(result: TickResult) -> tuple[PayloadState, DroneStates]:
        """The payload and drone states the tick read."""
        payload = PayloadState(
            result.payload_position, result.payload_rotation, result.payload_twist
        )
        drones = DroneStates(
            result.drone_position,
            result.drone_velocity,
            result.drone_rotation,
            result.drone_body_rate,
        )
        return payload, drones

    def output(
        self, plan: TickPlan, result: TickResult, n_ref: Array, command: DroneCommand
    ) -> TickOutput:
        """The tick as a :class:`TickOutput`, before the physics steps (no measured
        tensions yet); ``n_ref`` is the ``N_d`` it started from."""
        payload, drones = self.states(result)
        tension = self.bounds.result(
            result.wrench_map,
            result.wrench_target,
            result.tensions,
            bool(result.feasible),
            bool(result.rank_deficient),
            int(result.iterations),
        )
        return TickOutput(
            time=plan.time,
            reference=plan.reference,
            payload=payload,
            drones=drones,
            cable_dirs_ref=n_ref,
            cable_dirs=result.cable_dirs,
            cable_dists=result.cable_dists,
            anchors_ref=PointKinematics(
                result.anchor_position, result.anchor_velocity, result.anchor_acceleration
            ),
            wrench_d=result.wrench_d,
            tension=tension,
            tension_no_td=result.tension_no_td,
            command=command,
            tension_meas=NOT_MEASURED,
            stable=True,
        )
