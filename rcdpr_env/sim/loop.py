"""The paper's closed loop on MuJoCo, one control tick at a time (Sec. V, Fig. of the pipeline).

Per tick: payload reference → internal motion (ω_n, ω̇_n) → reference anchors
(χ_d, χ̇_d, χ̈_d; eqs. 2, 4, 5) → task-space wrench (eq. 23) → tension distribution
(eq. 26 with bounds) → each quadrotor's force and attitude law (eqs. 27–28 or SE(3))
→ actuators → ``substeps`` physics steps. Used by the scenarios and by the envs.

The reference cable directions ``N_d`` are integrated on the sphere with the chosen
ω_n (Remark 5). The wrench map uses the *measured* cable directions and payload
attitude, since those are the directions along which the cables actually pull.

``system.backend`` picks how the controller part of a tick runs: ``numpy`` (the readable
core, the reference) or ``numba`` (one compiled function,
:class:`rcdpr_env.sim.compiled_controller.CompiledController`, with the exact dual-Newton
tension solver whatever ``tension.solver`` says; outputs are the same
:class:`~rcdpr_env.sim.ticks.TickOutput`). The compiled path has only the geometric
attitude law: with ``drone_controller: near_hover`` the attitude step runs in numpy.

:meth:`ClosedLoop.run_ticks` is the one tick engine: up to ``n`` ticks, stopping at the
first with a reason (:mod:`rcdpr_env.sim.ticks`), in Python or, where the set-up allows
(:attr:`ClosedLoop.compiled_ticks`), as one compiled call with the physics
(:mod:`rcdpr_env.sim.compiled_run`); both give the same trajectory bit for bit.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rcdpr_env.config import SystemConfig
from rcdpr_env.core.control import (
    DroneCommand,
    DroneStates,
    desired_attitude,
    drone_force,
    geometric_attitude,
    near_hover_attitude,
    task_space_wrench,
)
from rcdpr_env.core.dynamics import RigidBodyParams, payload_terms
from rcdpr_env.core.geometry import Array, cross, rotation_to_quat
from rcdpr_env.core.kinematics import (
    anchor_kinematics,
    attachment_kinematics,
    cable_direction_rates,
    cable_directions,
    integrate_directions,
    wrench_matrix,
)
from rcdpr_env.core.tension import (
    BoundedProblem,
    TensionResult,
    TensionSolver,
    make_tension_solver,
    pseudo_inverse_tensions,
)
from rcdpr_env.sim.compiled_controller import CompiledController, state_addresses
from rcdpr_env.sim.compiled_run import run_compiled
from rcdpr_env.sim.compiled_tick import TickResult
from rcdpr_env.sim.model import GeometryError
from rcdpr_env.sim.native import mj_step_function
from rcdpr_env.sim.references import PayloadReference, ReferenceSource, sample_stacked
from rcdpr_env.sim.simulator import Simulator
from rcdpr_env.sim.strategies import FilteredRates, InternalMotionStrategy
from rcdpr_env.sim.ticks import (
    INFEASIBLE_TIMER,
    NOT_MEASURED,
    SLACK_TIMER,
    TICK_REASONS,
    TickLimits,
    TickOutput,
    TickPlan,
    TickRun,
    end_of_tick,
)

NextDirections = tuple[Array, Array]
"""``N_d`` and its rate for the tick after this one."""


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
        self.controller = self._new_controller()
        """The compiled controller (``backend: numba``), None on the numpy backend."""
        self.compiled_ticks = (
            self.controller is not None
            and cfg.drone_controller == "geometric"
            and cfg.cable_model == "slack"
            and isinstance(strategy, FilteredRates)
            and mj_step_function() is not None
        )
        """Whether :meth:`run_ticks` runs its ticks with their physics in one compiled call
        (:mod:`rcdpr_env.sim.compiled_run`): the compiled controller with the geometric
        attitude law, tension sensors and the envs' filtered rates. Set it False to tick in
        Python, the reference path (the same trajectory, tested)."""
        self.timers = np.zeros(2)
        """Continuous slack and infeasible time (s) that :meth:`run_ticks` has seen."""
        self._reference_cache: tuple[ReferenceSource, float, PayloadReference] | None = None
        self.addresses = state_addresses(self.sim)
        """``qpos``/``qvel`` addresses of the current simulator (refreshed at reset, since
        the simulator may be replaced)."""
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

    def _new_controller(self) -> CompiledController | None:
        if self.cfg.backend != "numba":
            return None
        return CompiledController(
            self.cfg, self.body, self.attach_local, self.lengths, self.selection, self.yaw_d
        )

    @property
    def tension_bounds(self) -> tuple[Array, Array]:
        """Each cable's tension bounds ``(lower, upper)`` (N) the distribution keeps to now."""
        solver = self.solver
        assert isinstance(solver, BoundedProblem)
        return solver.t_lo, solver.t_hi

    def set_upper_bounds(self, t_hi: Array) -> None:
        """Each cable's upper tension bound until the next reset (a health monitor telling
        the tension distribution that a drone lost thrust), on both backends."""
        solver = self.solver
        assert isinstance(solver, BoundedProblem)
        solver.set_upper_bounds(t_hi)
        if self.controller is not None:
            self.controller.set_upper_bounds(t_hi)

    def hover_tensions(self) -> TensionResult:
        """Tension distribution for the payload at rest at its keyframe pose."""
        g = self.cfg.gravity
        _, _, g_L = payload_terms(self.body, np.eye(3), np.zeros(3), g)
        J = wrench_matrix(np.asarray(self.cfg.cable_dirs), self.attach_local)
        return self.solver.solve(self.selection @ J.T, self.selection @ -g_L)

    def set_cable_lengths(self, lengths: Array) -> None:
        """The cable lengths the controller plans the anchors with (eq. 3), e.g. the true
        lengths of a physics-randomised episode; the compiled controller's constants follow."""
        lengths = np.asarray(lengths, dtype=float)
        if lengths.shape != self.lengths.shape or not np.all(lengths > 0):
            raise ValueError(f"cable lengths must be {self.lengths.shape} and > 0, got {lengths}")
        self.lengths = lengths.copy()
        self.cfg = replace(self.cfg, cable_lengths=self.lengths)
        self.controller = self._new_controller()

    def reset(self) -> None:
        """Keyframe state with drones tilted to hold their hover tensions; references restart.

        The tension solvers are rebuilt (or their warm starts cleared) so that nothing
        carries over: the same reset gives the same trajectory bit for bit, whatever ran
        before.
        """
        self.solver = self._new_solver()
        if self.controller is not None:
            self.controller.reset()
        self.addresses = state_addresses(self.sim)
        self.timers = np.zeros(2)
        self._reference_cache = None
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

    # ------------------------------------------------------------------ the tick engine
    def run_ticks(self, n: int, limits: TickLimits | None = None) -> TickRun:
        """Up to ``n`` control ticks, stopping after the first with a reason: a blow-up,
        or one of ``limits`` (none: only a blow-up stops the run)."""
        if n < 1:
            raise ValueError(f"n must be >= 1 tick, got {n}")
        watch = (limits or TickLimits()).watch(self.timers)
        if self.compiled_ticks:
            last, ticks, code = self._run_compiled(n, watch)
        else:
            last, ticks, code = self._run_python(n, watch)
        self.timers = watch[[SLACK_TIMER, INFEASIBLE_TIMER]]
        return TickRun(last, TICK_REASONS.get(code), ticks)

    def _run_python(self, n: int, watch: Array) -> tuple[TickOutput, int, int]:
        dt = self.cfg.timing.control_dt
        for k in range(n):
            out = self.tick()
            code = end_of_tick(out.stable, out.tension_meas, out.tension.feasible, watch, dt)
            if code:
                return out, k + 1, code
        return out, n, 0

    def _run_compiled(self, n: int, watch: Array) -> tuple[TickOutput, int, int]:
        sim, rates, controller = self.sim, self.strategy, self.controller
        assert isinstance(rates, FilteredRates) and controller is not None
        native = sim.native
        substeps, physics_dt = self.cfg.timing.substeps, sim.model.opt.timestep
        times, t = [], sim.time
        for _ in range(n):  # the ticks' clock, as MuJoCo sums it
            times.append(t)
            for _ in range(substeps):
                t += physics_dt
        ref_pos, ref_rot, ref_vel, ref_acc = sample_stacked(self.reference, times)
        done, code, raw, omega_n, omega_n_dot, n_used, rate, rate_dot, stable = run_compiled(
            mj_step_function(),
            native.model_address,
            native.data_address,
            native.qpos,
            native.qvel,
            native.ctrl,
            native.sensordata,
            native.warnings,
            native.badqacc,
            native.thrust_actuators,
            native.torque_actuators,
            native.tension_sensors,
            *self.addresses,
            substeps,
            ref_pos,
            ref_rot,
            ref_vel,
            ref_acc,
            rates.rate,
            rates.rate_dot,
            rates.target,
            rates.natural_freq,
            rates.frame == "payload",
            np.ascontiguousarray(self.n_ref, dtype=float),
            self.cfg.timing.control_dt,
            controller.constants,
            controller.lam,
            controller.t_relaxed,
            watch,
        )
        rates.rate, rates.rate_dot = rate, rate_dot
        result = TickResult._make(raw)
        controller.adopt(result)
        last = done - 1
        reference = PayloadReference(ref_pos[last], ref_rot[last], ref_vel[last], ref_acc[last])
        plan = TickPlan(times[last], reference, omega_n, omega_n_dot)
        out = controller.output(plan, result, n_used, DroneCommand(result.thrust, result.torque))
        self.n_ref, self.n_dot_ref = result.n_next, result.n_dot_next
        return self._measured(out, bool(stable)), int(done), int(code)

    # ------------------------------------------------------------------ one tick, in parts
    def tick(self) -> TickOutput:
        """One control period: compute, actuate, step the physics ``substeps`` times."""
        plan = self.begin_tick()
        out, next_dirs = self.control(plan)
        self.sim.apply(out.command)
        return self.finish_tick(out, next_dirs, self.sim.step(self.cfg.timing.substeps))

    def begin_tick(self) -> TickPlan:
        """The reference and the internal-motion rates for the tick about to run."""
        t = self.sim.time
        ref = self.reference_now()
        omega_n, omega_n_dot = self.strategy.rates(t, self.n_ref, self.n_dot_ref, ref)
        return TickPlan(t, ref, omega_n, omega_n_dot)

    def control(self, plan: TickPlan) -> tuple[TickOutput, NextDirections]:
        """References, wrench, tensions and drone commands for the current state (no
        measurement yet), and ``N_d`` for the next tick (Remark 5)."""
        if self.controller is not None:
            inputs = self.controller.inputs(self.sim, self.addresses, plan, self.n_ref)
            return self.compiled_output(plan, self.controller.call(inputs))
        return self._control_numpy(plan)

    def compiled_output(
        self, plan: TickPlan, result: TickResult
    ) -> tuple[TickOutput, NextDirections]:
        """:meth:`control` from the compiled controller's result for this loop's state."""
        assert self.controller is not None
        if self.cfg.drone_controller == "geometric":
            command = DroneCommand(result.thrust, result.torque)
        else:  # near-hover law: not compiled, numpy on the compiled forces
            _, drones = self.controller.states(result)
            command = self._attitude(result.force, drones)
        out = self.controller.output(plan, result, self.n_ref, command)
        return out, (result.n_next, result.n_dot_next)

    def finish_tick(self, out: TickOutput, next_dirs: NextDirections, stable: bool) -> TickOutput:
        """After the physics steps: advance ``N_d``, attach the measurements."""
        self.n_ref, self.n_dot_ref = next_dirs
        return self._measured(out, stable)

    def _measured(self, out: TickOutput, stable: bool) -> TickOutput:
        return replace(out, tension_meas=self.sim.measured_tensions(), stable=stable)

    def readout(self) -> TickOutput:
        """What a tick would compute now with no internal motion, without acting.

        Used for the first observation after a reset (references start at rest, so
        ω_n = 0 is then exact); nothing is integrated or stepped.
        """
        zeros = np.zeros_like(self.n_ref)
        out, _ = self.control(TickPlan(self.sim.time, self.reference_now(), zeros, zeros))
        return self._measured(out, self.sim.is_stable())

    def _control_numpy(self, plan: TickPlan) -> tuple[TickOutput, NextDirections]:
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
        out = TickOutput(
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
            tension_meas=NOT_MEASURED,
            stable=True,
        )
        n_next = integrate_directions(self.n_ref, omega_n, cfg.timing.control_dt)
        return out, (n_next, cross(omega_n, n_next))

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
