"""The paper's closed loop on MuJoCo, one control tick at a time (Sec. V, Fig. of the pipeline).

Per tick: payload reference → internal motion (ω_n, ω̇_n) → reference anchors
(χ_d, χ̇_d, χ̈_d; eqs. 2, 4, 5) → task-space wrench (eq. 23) → tension distribution
(eq. 26 with bounds) → each quadrotor's force and attitude law (eqs. 27–28 or SE(3))
→ actuators → ``substeps`` physics steps. Used by the scenarios and by the envs.

The reference cable directions ``N_d`` are integrated on the sphere with the chosen
ω_n (Remark 5). The wrench map uses the *measured* cable directions and payload
attitude, since those are the directions along which the cables actually pull.

``system.backend`` picks how the controller part of a tick runs: ``numpy`` (the readable
core, the reference) or ``numba`` (one compiled function, :mod:`rcdpr_env.sim.compiled_tick`,
with the exact dual-Newton tension solver whatever ``tension.solver`` says; outputs are
wrapped into the same :class:`TickOutput`). The compiled path has only the geometric
attitude law: with ``drone_controller: near_hover`` the attitude step runs in numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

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


_NOT_MEASURED = np.zeros(0)  # placeholder until end_tick reads the sensors


@dataclass(frozen=True)
class TickPlan:
    """What a tick starts from: its time, the payload reference and the rates ω_n, ω̇_n."""

    time: float
    reference: PayloadReference
    omega_n: Array  # (m, 3)
    omega_n_dot: Array  # (m, 3)


@dataclass(frozen=True)
class FastTick:
    """The compiled tick (one system, and K stacked), its design constants, its bounds."""

    tick: Any  # compiled_tick.tick_from_state
    batch: Any  # compiled_tick.tick_batch
    constants: tuple[Array, ...]
    bounds: _BoundedProblem
    inputs: Any  # compiled_tick.TickInputs: what tick takes before the constants, by name
    result: Any  # compiled_tick.TickResult: what it returns, by name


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
        self._fast: FastTick | None = None  # compiled tick and its constants, built on demand
        self._next_dirs: tuple[Array, Array] | None = None
        self._reference_cache: tuple[ReferenceSource, float, PayloadReference] | None = None
        self.addresses = self.state_index()
        """:meth:`state_index` of the current simulator (refreshed at reset, since the
        simulator may be replaced)."""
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

    def set_cable_lengths(self, lengths: Array) -> None:
        """The cable lengths the controller plans the anchors with (eq. 3), e.g. the true
        lengths of a physics-randomised episode; the compiled tick's constants follow."""
        lengths = np.asarray(lengths, dtype=float)
        if lengths.shape != self.lengths.shape or not np.all(lengths > 0):
            raise ValueError(f"cable lengths must be {self.lengths.shape} and > 0, got {lengths}")
        self.lengths = lengths.copy()
        self.cfg = replace(self.cfg, cable_lengths=self.lengths)
        if self._fast is not None:
            self._fast = None
            self._fast_setup()

    def reset(self) -> None:
        """Keyframe state with drones tilted to hold their hover tensions; references restart.

        The tension solver is rebuilt so that no warm start carries over: the same
        reset gives the same trajectory bit for bit, whatever ran before.
        """
        self.solver = self._new_solver()
        self.addresses = self.state_index()
        self._next_dirs = None
        self._reference_cache = None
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

    def reference_now(self) -> PayloadReference:
        """The payload reference at the current time (sampled once per instant)."""
        t = self.sim.time
        cached = self._reference_cache
        if cached is None or cached[0] is not self.reference or cached[1] != t:
            cached = (self.reference, t, self.reference.sample(t))
            self._reference_cache = cached
        return cached[2]

    def begin_tick(self) -> TickPlan:
        """The reference and the internal-motion rates for the tick about to run."""
        t = self.sim.time
        ref = self.reference_now()
        omega_n, omega_n_dot = self.strategy.rates(t, self.n_ref, self.n_dot_ref, ref)
        return TickPlan(t, ref, omega_n, omega_n_dot)

    def end_tick(self, plan: TickPlan, out: TickOutput, stable: bool) -> TickOutput:
        """After the physics steps: advance ``N_d`` (Remark 5), attach the measurements."""
        if self._next_dirs is not None:  # integrated by the compiled tick
            self.n_ref, self.n_dot_ref = self._next_dirs
            self._next_dirs = None
        else:
            omega_n = plan.omega_n
            self.n_ref = integrate_directions(self.n_ref, omega_n, self.cfg.timing.control_dt)
            self.n_dot_ref = cross(omega_n, self.n_ref)
        return replace(out, tension_meas=self.sim.measured_tensions(), stable=stable)

    def adopt_tick(self, plan: TickPlan, result: Any, n_ref: Array, stable: bool) -> TickOutput:
        """Take over a tick that compiled code ran whole (controller and physics steps,
        ``rcdpr_env.envs.compiled_step``): ``result`` is its ``compiled_tick.TickResult``,
        ``n_ref`` the ``N_d`` it started from. Leaves the loop as :meth:`tick` would."""
        self.n_ref = n_ref
        return self.end_tick(plan, self.wrap_fast(plan, result, measure=False), stable)

    def tick(self) -> TickOutput:
        """One control period: compute, actuate, step the physics ``substeps`` times."""
        plan = self.begin_tick()
        out = self.control(plan, measure=False)
        self.sim.apply(out.command)
        return self.end_tick(plan, out, self.sim.step(self.cfg.timing.substeps))

    def readout(self) -> TickOutput:
        """What a tick would compute now with no internal motion, without acting.

        Used for the first observation after a reset (references start at rest, so
        ω_n = 0 is then exact); nothing is integrated or stepped.
        """
        zeros = np.zeros_like(self.n_ref)
        out = self.control(TickPlan(self.sim.time, self.reference_now(), zeros, zeros))
        self._next_dirs = None
        return out

    def control(self, plan: TickPlan, measure: bool = True) -> TickOutput:
        """References, wrench, tensions and drone commands for the current state.

        With ``measure=False`` the measured tensions and the stability flag are left for
        :meth:`end_tick` (they are read after the physics steps).
        """
        if self.cfg.backend == "numba":
            return self.wrap_fast(plan, self._fast_call(plan), measure)
        return self._control_numpy(plan, measure)

    def _fast_setup(self) -> None:
        """Import the compiled tick (on first use: the numpy backend never loads it) and
        pack the constant inputs."""
        from rcdpr_env.core import control_kernels as kernels
        from rcdpr_env.sim import compiled_tick as compiled

        cfg = self.cfg
        scalars = np.zeros(kernels.NUM_SCALARS)
        scalars[kernels.S_MASS] = cfg.payload.mass
        scalars[kernels.S_GRAVITY] = cfg.gravity
        scalars[kernels.S_DRONE_KP] = cfg.gains.drone_kp
        scalars[kernels.S_DRONE_KD] = cfg.gains.drone_kd
        scalars[kernels.S_ATT_KR] = cfg.gains.att_kR
        scalars[kernels.S_ATT_KOMEGA] = cfg.gains.att_kOmega
        scalars[kernels.S_MAX_THRUST] = cfg.drone.max_thrust
        scalars[kernels.S_T_MIN] = cfg.tension.t_min
        scalars[kernels.S_T_MAX] = cfg.tension.t_max
        scalars[kernels.S_RELAX_WEIGHT] = cfg.td_relax_weight
        f64 = np.ascontiguousarray
        self._fast = FastTick(
            compiled.tick_from_state,
            compiled.tick_batch,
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
            compiled.TickInputs,
            compiled.TickResult,
        )

    @property
    def fast(self) -> FastTick:
        """The compiled tick and its constants (``backend: numba``), built on first use."""
        if self._fast is None:
            self._fast_setup()
        assert self._fast is not None
        return self._fast

    def state_index(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """``qpos``/``qvel`` addresses read by the compiled tick: payload, drones."""
        idx = self.sim.index
        payload = np.array([idx.payload_qpos, idx.payload_qvel], dtype=np.int64)
        return payload, idx.drone_qpos.astype(np.int64), idx.drone_qvel.astype(np.int64)

    def fast_inputs(self, plan: TickPlan) -> Any:
        """Per-tick inputs of the compiled tick (``compiled_tick.TickInputs``)."""
        f64 = np.ascontiguousarray
        ref = plan.reference
        return self.fast.inputs(
            self.sim.data.qpos,
            self.sim.data.qvel,
            *self.addresses,
            f64(ref.position, dtype=float),
            f64(ref.rotation, dtype=float),
            f64(ref.velocity, dtype=float),
            f64(ref.acceleration, dtype=float),
            f64(plan.omega_n, dtype=float),
            f64(plan.omega_n_dot, dtype=float),
            f64(self.n_ref, dtype=float),
            self.cfg.timing.control_dt,
        )

    @property
    def td_warm_start(self) -> tuple[Array, Array]:
        """``(λ, t_relaxed)`` the compiled tension solver starts the next tick from."""
        return self._fast_lam, self._fast_t_relaxed

    @td_warm_start.setter
    def td_warm_start(self, value: tuple[Array, Array]) -> None:
        lam, t_relaxed = value
        self._fast_lam, self._fast_t_relaxed = np.array(lam, float), np.array(t_relaxed, float)

    def _fast_call(self, plan: TickPlan) -> Any:
        """One compiled tick from the current state: a ``compiled_tick.TickResult``."""
        fast = self.fast
        raw = fast.tick(
            *self.fast_inputs(plan), fast.constants, self._fast_lam, self._fast_t_relaxed
        )
        return fast.result._make(raw)

    def wrap_fast(self, plan: TickPlan, o: Any, measure: bool = True) -> TickOutput:
        """The compiled tick's outputs ``o`` (a ``compiled_tick.TickResult``) as a
        :class:`TickOutput`; keeps its warm starts and its ``N_d`` for the next tick
        (taken by :meth:`end_tick`)."""
        self._fast_lam, self._fast_t_relaxed = o.lam, o.t_relaxed
        self._next_dirs = (o.n_next, o.n_dot_next)
        payload = PayloadState(o.payload_position, o.payload_rotation, o.payload_twist)
        drones = DroneStates(
            o.drone_position, o.drone_velocity, o.drone_rotation, o.drone_body_rate
        )
        tension = self.fast.bounds._result(
            o.wrench_map,
            o.wrench_target,
            o.tensions,
            bool(o.feasible),
            bool(o.rank_deficient),
            int(o.iterations),
        )
        if self.cfg.drone_controller == "geometric":
            command = DroneCommand(o.thrust, o.torque)
        else:  # near-hover law: not compiled, numpy on the compiled forces
            command = self._attitude(o.force, drones)
        return TickOutput(
            time=plan.time,
            reference=plan.reference,
            payload=payload,
            drones=drones,
            cable_dirs_ref=self.n_ref,
            cable_dirs=o.cable_dirs,
            cable_dists=o.cable_dists,
            anchors_ref=PointKinematics(
                o.anchor_position, o.anchor_velocity, o.anchor_acceleration
            ),
            wrench_d=o.wrench_d,
            tension=tension,
            tension_no_td=o.tension_no_td,
            command=command,
            tension_meas=self.sim.measured_tensions() if measure else _NOT_MEASURED,
            stable=self.sim.is_stable() if measure else True,
        )

    def _control_numpy(self, plan: TickPlan, measure: bool) -> TickOutput:
        """The numpy reference of :meth:`control`."""
        cfg, sim = self.cfg, self.sim
        t, ref, omega_n, omega_n_dot = plan.time, plan.reference, plan.omega_n, plan.omega_n_dot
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
            tension_meas=sim.measured_tensions() if measure else _NOT_MEASURED,
            stable=sim.is_stable() if measure else True,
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
