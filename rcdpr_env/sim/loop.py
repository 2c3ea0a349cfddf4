"""The paper's closed loop on MuJoCo, one control tick at a time (Sec. V, Fig. of the pipeline).

Per tick: payload reference → internal motion (ω_n, ω̇_n) → reference anchors
(χ_d, χ̇_d, χ̈_d; eqs. 2, 4, 5) → task-space wrench (eq. 23) → tension distribution
(eq. 26 with bounds) → each quadrotor's force and attitude law (eqs. 27–28 or SE(3))
→ actuators → ``substeps`` physics steps. Used by the scenarios and by the envs.

The reference cable directions ``N_d`` are integrated on the sphere with the chosen
ω_n (Remark 5). The wrench map uses the *measured* cable directions and payload
attitude, since those are the directions along which the cables actually pull.

``system.backend`` picks how the controller part of a tick runs: ``numpy`` (the readable
core, the reference) or ``numba`` (one compiled function, :mod:`rcdpr_env.core.fast_tick`,
with the exact dual-Newton tension solver whatever ``tension.solver`` says; outputs are
wrapped into the same :class:`TickOutput`). The compiled path has only the geometric
attitude law: with ``drone_controller: near_hover`` the attitude step runs in numpy.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rcdpr_env.config import SystemConfig
from rcdpr_env.core.control import (
    DroneCommand,
    DroneStates,
    PayloadState,
    desired_attitude,
    drone_force,
    geometric_attitude,
    near_hover_attitude,
    task_space_wrench,
)
from rcdpr_env.core.dynamics import RigidBodyParams, payload_terms
from rcdpr_env.core.geometry import Array, cross, rotation_to_quat
from rcdpr_env.core.kinematics import (
    PointKinematics,
    anchor_kinematics,
    attachment_kinematics,
    cable_direction_rates,
    cable_directions,
    integrate_directions,
    wrench_matrix,
)
from rcdpr_env.core.tension import (
    TensionResult,
    TensionSolver,
    _BoundedProblem,
    make_tension_solver,
    pseudo_inverse_tensions,
)
from rcdpr_env.sim.model import GeometryError
from rcdpr_env.sim.references import PayloadReference, ReferenceSource
from rcdpr_env.sim.simulator import Simulator
from rcdpr_env.sim.strategies import InternalMotionStrategy


@dataclass(frozen=True)
class TickOutput:
    """Everything one control tick computed and measured (inputs to logs, obs and rewards)."""

    time: float
    reference: PayloadReference
    payload: PayloadState
    drones: DroneStates
    cable_dirs_ref: Array  # (m, 3) N_d used for the anchor references
    cable_dirs: Array  # (m, 3) measured, from B_i to the drone
    cable_dists: Array  # (m,) measured |A_i − B_i|
    anchors_ref: PointKinematics
    wrench_d: Array  # (6,)
    tension: TensionResult
    tension_no_td: Array  # (m,) the λ = 0 solution for the same state
    command: DroneCommand
    tension_meas: Array  # (m,) after the physics steps
    stable: bool


def drone_attitude_for_force(force: Array, yaw: float = 0.0) -> Array:
    """Quaternions (m, 4) whose body z axis is along each force, heading ``yaw``."""
    R = desired_attitude(force, np.full(force.shape[0], yaw))
    return np.array([rotation_to_quat(r) for r in R])


class ClosedLoop:
    """Runs the dual-space controller of the paper on a :class:`Simulator`."""

    def __init__(
        self,
        cfg: SystemConfig,
        reference: ReferenceSource,
        strategy: InternalMotionStrategy,
        sim: Simulator | None = None,
    ) -> None:
        self.cfg = cfg
        self.reference = reference
        self.strategy = strategy
        self.sim = sim if sim is not None else Simulator(cfg)
        m = cfg.num_drones
        self.body = RigidBodyParams(
            cfg.payload.mass, np.asarray(cfg.payload.com), np.asarray(cfg.payload.inertia)
        )
        self.solver = self._new_solver()
        self.selection = np.asarray(cfg.selection)
        self.attach_local = np.asarray(cfg.attach_points)
        self.lengths = np.asarray(cfg.cable_lengths)
        self.drone_mass = np.full(m, cfg.drone.mass)
        self.drone_inertia = np.asarray(cfg.drone.inertia)
        self.max_torque = np.asarray(cfg.drone.max_torque)
        self.yaw_d = np.zeros(m)
        self.n_ref = np.zeros((m, 3))
        self.n_dot_ref = np.zeros((m, 3))
        self._fast: Any = None  # the compiled tick and its constant inputs, built on demand
        if cfg.backend == "numba":
            self._fast_setup()
        self.hover = self.hover_tensions()
        if not self.hover.feasible:
            raise GeometryError(
                f"system.tension: hovering needs tensions outside [{cfg.tension.t_min:g}, "
                f"{cfg.tension.t_max:g}] N (wrench residual {self.hover.wrench_residual:.3g} N)"
            )
        self.reset()

    def _new_solver(self) -> TensionSolver:
        cfg = self.cfg
        return make_tension_solver(
            cfg.tension.solver,
            cfg.num_drones,
            cfg.num_task_dofs,
            cfg.tension.t_min,
            cfg.tension.t_max,
            cfg.td_relax_weight,
        )

    def hover_tensions(self) -> TensionResult:
        """Tension distribution for the payload at rest at its keyframe pose."""
        g = self.cfg.gravity
        _, _, g_L = payload_terms(self.body, np.eye(3), np.zeros(3), g)
        J = wrench_matrix(np.asarray(self.cfg.cable_dirs), self.attach_local)
        return self.solver.solve(self.selection @ J.T, self.selection @ -g_L)

    def reset(self) -> None:
        """Keyframe state with drones tilted to hold their hover tensions; references restart.

        The tension solver is rebuilt so that no warm start carries over: the same
        reset gives the same trajectory bit for bit, whatever ran before.
        """
        self.solver = self._new_solver()
        self._fast_lam = np.zeros(self.cfg.num_task_dofs)
        self._fast_t_relaxed = np.full(self.cfg.num_drones, self.cfg.tension.t_mid)
        self.reference.reset()
        self.strategy.reset()
        n0 = np.asarray(self.cfg.cable_dirs)
        force = self.drone_mass[:, None] * self.cfg.gravity * np.array([0.0, 0.0, 1.0])
        force = force + self.hover.tensions[:, None] * n0
        self.sim.reset(drone_attitude_for_force(force))
        ref = self.reference.sample(self.sim.time)
        self.n_ref = n0 @ ref.rotation.T
        self.n_dot_ref = np.zeros_like(self.n_ref)

    def tick(self) -> TickOutput:
        """One control period: compute, actuate, step the physics ``substeps`` times."""
        t = self.sim.time
        ref = self.reference.sample(t)
        omega_n, omega_n_dot = self.strategy.rates(t, self.n_ref, self.n_dot_ref, ref)
        out = self._control(t, ref, omega_n, omega_n_dot)
        self.sim.apply(out.command)
        stable = self.sim.step(self.cfg.timing.substeps)
        self.n_ref = integrate_directions(self.n_ref, omega_n, self.cfg.timing.control_dt)
        self.n_dot_ref = cross(omega_n, self.n_ref)
        return replace(out, tension_meas=self.sim.measured_tensions(), stable=stable)

    def readout(self) -> TickOutput:
        """What a tick would compute now with no internal motion, without acting.

        Used for the first observation after a reset (references start at rest, so
        ω_n = 0 is then exact); nothing is integrated or stepped.
        """
        t = self.sim.time
        zeros = np.zeros_like(self.n_ref)
        return self._control(t, self.reference.sample(t), zeros, zeros)

    def _control(
        self, t: float, ref: PayloadReference, omega_n: Array, omega_n_dot: Array
    ) -> TickOutput:
        """References, wrench, tensions and drone commands for the current state."""
        if self.cfg.backend == "numba":
            return self._control_numba(t, ref, omega_n, omega_n_dot)
        return self._control_numpy(t, ref, omega_n, omega_n_dot)

    def _fast_setup(self) -> None:
        """Import the compiled tick and pack the constant inputs (clear error without numba)."""
        try:
            fast_tick = importlib.import_module("rcdpr_env.core.fast_tick")
        except ImportError as exc:  # numba missing or broken
            raise ImportError(
                f"system.backend = 'numba' needs the numba package, which failed to import "
                f"({exc}); install numba or set system.backend: numpy"
            ) from exc
        cfg = self.cfg
        scalars = np.zeros(fast_tick.NUM_SCALARS)
        scalars[fast_tick.S_MASS] = cfg.payload.mass
        scalars[fast_tick.S_GRAVITY] = cfg.gravity
        scalars[fast_tick.S_DRONE_KP] = cfg.gains.drone_kp
        scalars[fast_tick.S_DRONE_KD] = cfg.gains.drone_kd
        scalars[fast_tick.S_ATT_KR] = cfg.gains.att_kR
        scalars[fast_tick.S_ATT_KOMEGA] = cfg.gains.att_kOmega
        scalars[fast_tick.S_MAX_THRUST] = cfg.drone.max_thrust
        scalars[fast_tick.S_T_MIN] = cfg.tension.t_min
        scalars[fast_tick.S_T_MAX] = cfg.tension.t_max
        scalars[fast_tick.S_RELAX_WEIGHT] = cfg.td_relax_weight
        f64 = np.ascontiguousarray
        self._fast = (
            fast_tick.control_tick,
            (
                f64(self.attach_local, dtype=float),
                f64(self.lengths, dtype=float),
                f64(self.selection, dtype=float),
                f64(self.body.com_local, dtype=float),
                f64(self.body.inertia_com, dtype=float),
                f64(cfg.gains.payload_kp, dtype=float),
                f64(cfg.gains.payload_kd, dtype=float),
                f64(self.drone_mass, dtype=float),
                f64(self.drone_inertia, dtype=float),
                f64(self.max_torque, dtype=float),
                f64(self.yaw_d, dtype=float),
                scalars,
            ),
            _BoundedProblem(
                cfg.num_drones,
                cfg.num_task_dofs,
                cfg.tension.t_min,
                cfg.tension.t_max,
                cfg.td_relax_weight,
            ),
        )

    def _control_numba(
        self, t: float, ref: PayloadReference, omega_n: Array, omega_n_dot: Array
    ) -> TickOutput:
        """:meth:`_control_numpy` as one compiled call, wrapped into the same TickOutput."""
        if self._fast is None:
            self._fast_setup()
        tick, constants, bounds = self._fast
        sim = self.sim
        payload = sim.payload_state()
        drones = sim.drone_states()
        f64 = np.ascontiguousarray
        (
            anchor_pos,
            anchor_vel,
            anchor_acc,
            n_meas,
            dists,
            wrench_d,
            A,
            f,
            tensions,
            feasible,
            rank_deficient,
            iterations,
            t_no_td,
            force,
            thrust,
            torque,
            self._fast_lam,
            self._fast_t_relaxed,
        ) = tick(
            ref.position,
            ref.rotation,
            ref.velocity,
            ref.acceleration,
            f64(omega_n, dtype=float),
            f64(omega_n_dot, dtype=float),
            f64(self.n_ref, dtype=float),
            payload.position,
            payload.rotation,
            payload.twist,
            drones.position,
            drones.velocity,
            drones.rotation,
            drones.body_rate,
            *constants,
            self._fast_lam,
            self._fast_t_relaxed,
        )
        tension = bounds._result(
            A, f, tensions, bool(feasible), bool(rank_deficient), int(iterations)
        )
        if self.cfg.drone_controller == "geometric":
            command = DroneCommand(thrust, torque)
        else:  # near-hover law: not compiled, numpy on the compiled forces
            command = self._attitude(force, drones)
        return TickOutput(
            time=t,
            reference=ref,
            payload=payload,
            drones=drones,
            cable_dirs_ref=self.n_ref,
            cable_dirs=n_meas,
            cable_dists=dists,
            anchors_ref=PointKinematics(anchor_pos, anchor_vel, anchor_acc),
            wrench_d=wrench_d,
            tension=tension,
            tension_no_td=t_no_td,
            command=command,
            tension_meas=sim.measured_tensions(),
            stable=sim.is_stable(),
        )

    def _control_numpy(
        self, t: float, ref: PayloadReference, omega_n: Array, omega_n_dot: Array
    ) -> TickOutput:
        """The numpy reference of :meth:`_control`."""
        cfg, sim = self.cfg, self.sim
        n_dot, n_ddot = cable_direction_rates(self.n_ref, omega_n, omega_n_dot)
        attach_d = attachment_kinematics(
            ref.position, ref.rotation, ref.velocity, ref.acceleration, self.attach_local
        )
        anchors_d = anchor_kinematics(attach_d, self.n_ref, n_dot, n_ddot, self.lengths)
        payload = sim.payload_state()
        drones = sim.drone_states()
        attach = sim.attachment_points(payload)
        n_meas, dists = cable_directions(drones.position, attach)
        wrench_d = task_space_wrench(
            self.body,
            payload,
            ref.position,
            ref.rotation,
            ref.velocity,
            ref.acceleration,
            np.asarray(cfg.gains.payload_kp),
            np.asarray(cfg.gains.payload_kd),
            cfg.gravity,
        )
        J = wrench_matrix(n_meas, attach - payload.position)
        A = self.selection @ J.T
        f = self.selection @ wrench_d
        tension = self.solver.solve(A, f)
        force = drone_force(
            self.drone_mass,
            anchors_d.position,
            anchors_d.velocity,
            anchors_d.acceleration,
            drones,
            tension.tensions,
            n_meas,
            cfg.gains.drone_kp,
            cfg.gains.drone_kd,
            cfg.gravity,
        )
        return TickOutput(
            time=t,
            reference=ref,
            payload=payload,
            drones=drones,
            cable_dirs_ref=self.n_ref,
            cable_dirs=n_meas,
            cable_dists=dists,
            anchors_ref=anchors_d,
            wrench_d=wrench_d,
            tension=tension,
            tension_no_td=pseudo_inverse_tensions(A, f),
            command=self._attitude(force, drones),
            tension_meas=sim.measured_tensions(),
            stable=sim.is_stable(),
        )

    def _attitude(self, force: Array, drones: DroneStates) -> DroneCommand:
        cfg, g = self.cfg, self.cfg.gains
        if cfg.drone_controller == "geometric":
            return geometric_attitude(
                force,
                drones,
                self.yaw_d,
                self.drone_inertia,
                g.att_kR,
                g.att_kOmega,
                cfg.drone.max_thrust,
                self.max_torque,
            )
        return near_hover_attitude(
            force,
            drones,
            self.yaw_d,
            self.drone_inertia,
            g.hover_kp,
            g.hover_kd,
            cfg.drone.max_thrust,
            self.max_torque,
        )
