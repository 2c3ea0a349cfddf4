"""One transport core shared by the Gymnasium and PettingZoo faces: reset, step, render.

Per env step: the agents' 2-D tangent rates (one per cable, in [−1, 1]², scaled by
``max_rate``) become target cable angular velocities; ``control_ticks_per_step``
control ticks of the paper's closed loop follow, each advancing the rate filter
(:class:`rcdpr_env.sim.strategies.FilteredRates`), so the controller's feed-forward
stays exact. Then observations, reward terms and termination reasons are computed.

Action basis: for cable i with reference direction n_i expressed in the action frame
(payload frame by default, world frame with ``action_frame: world``),
``(u_i, v_i) = tangent_basis(n_i)``: u_i turns the cable counter-clockwise about the
frame's z axis (azimuth), v_i tilts it away from that axis (elevation); near the
axis u falls back to the frame's y axis projected on the tangent plane. The target
is ``ω_i = max_rate · n_i × (a_i0 u_i + a_i1 v_i)`` in the action frame.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rcdpr_env.config import ConfigError, SystemConfig, load_system_config, parse_override
from rcdpr_env.core.geometry import Array, cross, rotation_error, segment_distances, tangent_basis
from rcdpr_env.envs.observations import ObservationInputs, build_observations, observation_size
from rcdpr_env.envs.rewards import TERMS, RewardInputs, agent_rewards, info_key, reward_terms
from rcdpr_env.envs.scenes import formation_radius, make_scene
from rcdpr_env.envs.tasks import ACTION_MODES, TaskConfig, make_task_config
from rcdpr_env.envs.terminations import termination_code
from rcdpr_env.sim.loop import ClosedLoop, TickOutput, TickPlan
from rcdpr_env.sim.model import GeometryError, check_geometry
from rcdpr_env.sim.native import mj_step_function
from rcdpr_env.sim.references import (
    HoldReference,
    PayloadReference,
    ReferenceSource,
    sample_stacked,
)
from rcdpr_env.sim.simulator import Simulator
from rcdpr_env.sim.strategies import FilteredRates

ACTION_DIM = 2


def real_actions(actions: Any, what: str = "actions") -> Array:
    """``actions`` as a float array; complex, string or object entries raise ``ValueError``
    (NumPy would drop an imaginary part with only a warning)."""
    raw = np.asarray(actions)
    if raw.dtype.kind not in "biuf":
        raise ValueError(f"{what} must be real numbers, got dtype {raw.dtype}")
    return raw.astype(float, copy=False)


def agent_name(i: int) -> str:
    """PettingZoo name of drone i."""
    return f"drone_{i}"


@dataclass(frozen=True)
class StepOutcome:
    """What one env step produced, shared by both faces."""

    observations: NDArray[np.float32]  # (m, obs_dim)
    reward: float
    terminated: bool
    info: dict[str, Any]


@dataclass(frozen=True)
class StepMeasures:
    """Quantities of a step's last tick read by several of reasons, rewards and info."""

    position_error: float  # |p_d − p| (m)
    rotation_error_vector: Array  # log(R_d Rᵀ) (rad, world)
    rotation_error: float  # its norm
    drone_distances: Array  # (m, m), inf on the diagonal
    cable_distances: Array  # (m, m) between cable segments (all inf unless priced)
    formation_error: float


# Cable twists tried, largest first, when a team size makes neighbouring drones overlap.
_FALLBACK_TWISTS_DEG = (5.0, 2.5, 1.25)


def _fits(cfg: SystemConfig) -> bool:
    try:
        check_geometry(cfg)
    except GeometryError:
        return False
    return True


def _system_for(task: TaskConfig) -> SystemConfig:
    # Parsed once, keys without the optional "system." prefix, so that what the user set
    # is recognised however it was spelled.
    overrides: dict[str, object] = {}
    for text in task.system_overrides:
        key, value = parse_override(text)
        overrides[key.removeprefix("system.")] = value
    if task.num_drones is None:
        return load_system_config(task.system, overrides)
    given = set(overrides)
    overrides["team.num_drones"] = int(task.num_drones)
    if int(task.num_drones) < 6 and "task_dofs" not in given:
        overrides["task_dofs"] = ["x", "y", "z"]  # 6 DoF need at least 6 cables
    cfg = load_system_config(task.system, overrides)
    if "team.cable_twist_deg" in given or _fits(cfg):
        return cfg
    # The ring layout alternates the cable azimuths by ±twist, so with more drones than
    # the system was drawn for (default: 8 at 10°; overlap from m = 10 on) neighbours
    # collide: use the largest smaller twist that keeps them apart (some twist is kept
    # for the yaw moment). If none does, building the model raises the original error.
    for twist in _FALLBACK_TWISTS_DEG:
        try:
            candidate = load_system_config(
                task.system, {**overrides, "team.cable_twist_deg": twist}
            )
        except ConfigError:  # e.g. an explicit layout, which has no twist
            break
        if _fits(candidate):
            return candidate
    return cfg


class TransportCore:
    """The environment logic, independent of the Gymnasium / PettingZoo APIs."""

    def __init__(
        self, task: str = "balance", render_mode: str | None = None, **overrides: Any
    ) -> None:
        self.task = make_task_config(task, overrides)
        self.system = _system_for(self.task)
        self.num_agents = self.system.num_drones
        if self.task.neighbours > self.num_agents - 1:
            raise ConfigError(
                "task.neighbours",
                f"must be <= num_drones - 1 = {self.num_agents - 1}, got {self.task.neighbours}",
            )
        self.render_mode = render_mode
        sys_cfg = self.system
        self.control_dt = sys_cfg.timing.control_dt
        self.step_dt = self.control_dt * self.task.control_ticks_per_step
        self.obs_dim = observation_size(self.task.neighbours)
        attach = np.asarray(sys_cfg.attach_points)
        start = np.asarray(sys_cfg.initial_position)
        rest_anchor = attach + np.asarray(sys_cfg.cable_lengths)[:, None] * sys_cfg.cable_dirs
        self.scene = make_scene(
            self.task.name,
            self.task.reference,
            self.task.goal,
            start,
            formation_radius(np.zeros(3), rest_anchor),
            sys_cfg.drone.radius,
        )
        # Rest cable directions in the action frame (payload frame: the system's; world
        # frame: the same, since every episode starts with the payload level).
        self.rest_dirs = np.asarray(sys_cfg.cable_dirs, dtype=float)
        self.rest_polar = np.arccos(np.clip(self.rest_dirs[:, 2], -1.0, 1.0))  # from the z axis
        self.rest_azimuth = np.arctan2(self.rest_dirs[:, 1], self.rest_dirs[:, 0])
        self.rates = FilteredRates(
            self.num_agents, self.task.action_frame, self.task.action_time_constant, self.control_dt
        )
        self.loop = ClosedLoop(
            sys_cfg, HoldReference(start), self.rates, Simulator(sys_cfg, self.scene.add_obstacles)
        )
        self.compiled_ticks = (
            sys_cfg.backend == "numba"
            and sys_cfg.drone_controller == "geometric"
            and sys_cfg.cable_model == "slack"
            and mj_step_function() is not None
        )
        """Whether a step's ticks run in one compiled call (:meth:`step_ticks`); set it
        False to tick in Python, the reference path (the same trajectory, tested)."""
        self.compiled_readout = sys_cfg.backend == "numba"
        """Whether the Python around the ticks runs compiled (:mod:`rcdpr_env.envs.step_kernels`:
        :meth:`target_rates` and :meth:`finish_step`'s readout); False for the numpy
        reference."""
        self.attach_local = np.asarray(sys_cfg.attach_points, dtype=float)
        self.weights = dict(self.task.reward_weights)
        self.safe_distance = self.task.termination.min_drone_distance or 2 * sys_cfg.drone.radius
        self._rng = np.random.default_rng()
        self._renderer: Any = None
        self._viewer: Any = None
        self._reset_episode_state()

    # ------------------------------------------------------------------ copies
    def __getstate__(self) -> dict[str, Any]:
        """Pickle / deep-copy state: everything but the open renderer and viewer
        (a copy opens its own on its first ``render``)."""
        return {**self.__dict__, "_renderer": None, "_viewer": None}

    # ------------------------------------------------------------------ handles
    @property
    def model(self) -> Any:
        """The MuJoCo ``MjModel`` of the current episode."""
        return self.loop.sim.model

    @property
    def data(self) -> Any:
        """The MuJoCo ``MjData`` of the current episode."""
        return self.loop.sim.data

    def _reset_episode_state(self) -> None:
        m = self.num_agents
        self.previous_action = np.zeros((m, ACTION_DIM))
        self.pending: deque[Array] = deque(
            [np.zeros((m, ACTION_DIM))] * self.task.action_delay_steps
        )
        self.slack_time = 0.0
        self.infeasible_time = 0.0
        self.wind = np.zeros((m + 1, 3))
        self.last: TickOutput | None = None
        self.last_obs = np.zeros((m, self.obs_dim), dtype=np.float32)

    # ------------------------------------------------------------------ reset
    def reset(
        self, rng: np.random.Generator, reference: ReferenceSource | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode with everything random drawn from ``rng``. ``reference`` (e.g.
        a pilot's :class:`~rcdpr_env.sim.references.JoypadReference`, starting at rest at
        the scene's start) replaces the scene's payload reference for the episode."""
        self._rng = rng
        self.loop.reference = self.scene.new_episode(rng)
        if reference is not None:
            self.loop.reference = reference
        if any(self.task.randomize.values()):
            physics = self._randomized_system(rng)
            self.loop.sim = Simulator(physics, self.scene.add_obstacles)
            # The cables are measured: the controller plans with their true lengths. The
            # payload's mass, centre of mass and inertia stay the nominal ones it knows.
            self.loop.set_cable_lengths(np.asarray(physics.cable_lengths))
            self._close_renderer()  # both show the old model: they reopen on the new one
            self._close_viewer()
        self.scene.place_obstacles(self.model)  # this episode's walls (gap)
        self._reset_episode_state()
        self.loop.reset()
        self.rates.reset()
        self.last = self.loop.readout()
        measures, obs, _, _ = self._readout(self.last, self.previous_action)
        obs = self._add_noise(obs)
        self.last_obs = obs
        return obs, self._info(self.last, dict.fromkeys(TERMS, 0.0), None, measures)

    def _randomized_system(self, rng: np.random.Generator) -> SystemConfig:
        """Physics perturbation of the nominal system (the controller keeps the nominal
        payload, and learns the true cable lengths: :meth:`reset`)."""
        r, cfg = self.task.randomize, self.system
        p = cfg.payload
        half = np.asarray(p.box_size) / 2
        payload = replace(
            p,
            mass=p.mass * rng.uniform(1 - r.get("payload_mass", 0), 1 + r.get("payload_mass", 0)),
            com=np.clip(
                np.asarray(p.com) + rng.uniform(-1, 1, 3) * r.get("payload_com", 0),
                -0.9 * half,
                0.9 * half,
            ),
            inertia=np.asarray(p.inertia)
            * rng.uniform(1 - r.get("payload_inertia", 0), 1 + r.get("payload_inertia", 0)),
        )
        spread = r.get("cable_length", 0)
        lengths = np.asarray(cfg.cable_lengths) * rng.uniform(
            1 - spread, 1 + spread, cfg.num_drones
        )
        return replace(cfg, payload=payload, cable_lengths=lengths)

    # ------------------------------------------------------------------ step
    def validate(self, actions: Any) -> Array:
        """``(m, 2)`` float actions clipped to [−1, 1]; NaN, inf or a wrong shape raise."""
        a = real_actions(actions)
        if a.shape != (self.num_agents, ACTION_DIM):
            raise ValueError(
                f"actions must have shape {(self.num_agents, ACTION_DIM)}, got {a.shape}"
            )
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"action for {agent_name(i)} is not finite: {a[i].tolist()}")
        return np.clip(a, -1.0, 1.0)

    def action_frame_directions(self) -> Array:
        """The reference cable directions ``(m, 3)`` in the action frame (module doc)."""
        n = self.loop.n_ref
        if self.task.action_frame == "payload":
            return n @ self.loop.reference_now().rotation
        return n

    def target_rates(self, actions: Array) -> Array:
        """Target ω (m, 3) in the action frame for validated actions (see module doc)."""
        n = self.action_frame_directions()
        if self.compiled_readout:
            from rcdpr_env.envs.step_kernels import target_rates

            task = self.task
            return target_rates(
                np.ascontiguousarray(n),
                actions,
                ACTION_MODES.index(task.action_mode),
                self.rest_polar,
                self.rest_azimuth,
                task.max_offset,
                task.offset_gain,
                task.max_rate,
            )
        if self.task.action_mode == "offset":
            return self._offset_rates(n, actions)
        u, v = tangent_basis(n)
        if self.task.action_mode == "polar_rate":
            return self._polar_rate_rates(n, u, v, actions)
        tangent = actions[:, :1] * u + actions[:, 1:] * v
        return self.task.max_rate * cross(n, tangent)

    def _offset_rates(self, n: Array, actions: Array) -> Array:
        """Offset mode: ω turning each cable towards its target direction (action frame).

        The target is the rest direction with its polar angle from the frame's z axis
        moved by ``max_offset · a_i1`` and its azimuth by ``max_offset · a_i0`` of arc;
        ``ω = offset_gain · n × n*`` (norm capped at ``max_rate``) is ⊥ n, an internal
        motion, and zero once the cable is on target: the zero action holds the rest
        direction, i.e. eq. (29) from the rest formation of every reset.
        """
        polar, azimuth = self.rest_polar, self.rest_azimuth
        reach = self.task.max_offset
        polar_t = np.clip(polar + reach * actions[:, 1], 0.0, np.pi)
        azimuth_t = azimuth + reach * actions[:, 0] / np.maximum(np.sin(polar), 0.1)
        target = np.stack(
            [
                np.sin(polar_t) * np.cos(azimuth_t),
                np.sin(polar_t) * np.sin(azimuth_t),
                np.cos(polar_t),
            ],
            axis=1,
        )
        omega = self.task.offset_gain * cross(n, target)
        norm = np.linalg.norm(omega, axis=1, keepdims=True)
        return omega * np.minimum(1.0, self.task.max_rate / np.maximum(norm, 1e-12))

    def _polar_rate_rates(self, n: Array, u: Array, v: Array, actions: Array) -> Array:
        """Polar-rate mode: ω tilting each cable at ``max_rate · a_i1`` rad/s of polar
        angle (along v, as the rate mode does) while steering its azimuth towards the
        rest azimuth moved by ``max_offset · a_i0`` of arc (at the rest polar angle).

        The azimuth part turns the cable about the frame's z axis at ``offset_gain`` ×
        the wrapped azimuth error (its speed along u capped at ``max_rate``), so both
        parts are internal motions ⊥ n. The zero action holds the current polar angle
        and the rest azimuth: eq. (29) from the rest formation of every reset.
        """
        task = self.task
        sin_polar = np.sqrt(n[:, 0] * n[:, 0] + n[:, 1] * n[:, 1])
        target = self.rest_azimuth + task.max_offset * actions[:, 0] / np.maximum(
            np.sin(self.rest_polar), 0.1
        )
        error = target - np.arctan2(n[:, 1], n[:, 0])
        error = error - 2.0 * np.pi * np.floor((error + np.pi) / (2.0 * np.pi))
        speed = np.clip(task.offset_gain * error * sin_polar, -task.max_rate, task.max_rate)
        tangent = speed[:, None] * u + (task.max_rate * actions[:, 1])[:, None] * v
        return cross(n, tangent)

    def step(self, actions: Any) -> StepOutcome:
        """Advance one env step with ``(m, 2)`` actions."""
        applied = self.begin_step(actions)
        return self.finish_step(*self.step_ticks(), applied)

    def step_ticks(self) -> tuple[TickOutput, str | None]:
        """The step's control ticks, up to the first with a :meth:`tick_reason`: the last
        tick's output and the reason. In one compiled call where :attr:`compiled_ticks`
        allows (no GIL held: the batched vector env runs several cores' on threads)."""
        if self.compiled_ticks:
            return self._compiled_ticks()
        out, reason = self.last, None
        for _ in range(self.task.control_ticks_per_step):
            out = self.loop.tick()
            reason = self.tick_reason(out)
            if reason is not None:
                break
        assert out is not None
        return out, reason

    def _compiled_ticks(self) -> tuple[TickOutput, str | None]:
        """:meth:`step_ticks` by :func:`rcdpr_env.envs.compiled_step.run_ticks`."""
        from rcdpr_env.envs.compiled_step import TICK_REASONS, run_ticks

        loop, rates, term = self.loop, self.rates, self.task.termination
        sim, fast = loop.sim, loop.fast
        native = sim.native
        substeps, physics_dt = self.system.timing.substeps, sim.model.opt.timestep
        times, t = [], sim.time
        for _ in range(self.task.control_ticks_per_step):  # the ticks' clock, as MuJoCo sums it
            times.append(t)
            for _ in range(substeps):
                t += physics_dt
        ref_pos, ref_rot, ref_vel, ref_acc = sample_stacked(loop.reference, times)
        lam, t_relax = loop.td_warm_start
        watch = np.array(
            [
                term.slack_tension,
                term.slack_time,
                term.infeasible_time,
                self.slack_time,
                self.infeasible_time,
            ]
        )
        payload_qv, drone_q, drone_v = loop.addresses
        done, code, raw, omega_n, omega_n_dot, n_used, rate, rate_dot, stable = run_ticks(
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
            payload_qv,
            drone_q,
            drone_v,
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
            np.ascontiguousarray(loop.n_ref, dtype=float),
            self.control_dt,
            fast.constants,
            lam,
            t_relax,
            watch,
        )
        rates.rate, rates.rate_dot = rate, rate_dot
        self.slack_time, self.infeasible_time = float(watch[3]), float(watch[4])
        last = done - 1
        reference = PayloadReference(ref_pos[last], ref_rot[last], ref_vel[last], ref_acc[last])
        plan = TickPlan(times[last], reference, omega_n, omega_n_dot)
        out = loop.adopt_tick(plan, fast.result._make(raw), n_used, bool(stable))
        return out, TICK_REASONS.get(int(code))

    def begin_step(self, actions: Any) -> Array:
        """Validate ``(m, 2)`` actions and command the rates; the validated actions.

        The control ticks follow (:meth:`tick_reason` after each, stopping at the
        first reason), then :meth:`finish_step`: :meth:`step` in three parts, so that
        a batched env can tick many cores together.
        """
        a = self.validate(actions)
        self.pending.append(a)
        self.rates.set_target(self.target_rates(self.pending.popleft()))
        self._blow_wind()
        return a

    def finish_step(self, out: TickOutput, reason: str | None, actions: Array) -> StepOutcome:
        """Observations, rewards and the termination reason after the step's last tick."""
        measures, obs, values, own = self._readout(out, actions)
        if reason == "unstable":
            obs = self.last_obs.copy()
        else:
            obs = self._add_noise(obs)
            reason = reason or self._state_reason(out, measures)
        inputs = self._reward_inputs(out, actions, measures, reason is not None)
        terms = reward_terms(inputs, self.weights, values)
        reward = float(sum(terms.values()))
        if self.task.agent_reward == "local":
            per_agent = agent_rewards(inputs, self.weights, terms, own)
        else:
            per_agent = np.full(self.num_agents, reward)
        self.previous_action = actions
        self.last, self.last_obs = out, obs
        info = self._info(out, terms, reason, measures)
        info["agent_rewards"] = per_agent
        return StepOutcome(obs, reward, reason is not None, info)

    def _readout(
        self, out: TickOutput, actions: Array
    ) -> tuple[StepMeasures, NDArray[np.float32], dict[str, float], dict[str, Array]]:
        """Measures, noise-free observations and the reward values precomputed with them
        (unweighted, team and per agent; none on the numpy path, where the reward
        functions compute them)."""
        if self.compiled_readout:
            return self._compiled_readout(out, actions)
        measures = self._measures(out)
        return measures, self._observe(out, actions, measures), {}, {}

    def _compiled_readout(
        self, out: TickOutput, actions: Array
    ) -> tuple[StepMeasures, NDArray[np.float32], dict[str, float], dict[str, Array]]:
        """Measures, observations (noise-free), unweighted team and per-agent reward
        values in one :func:`rcdpr_env.envs.step_kernels.step_readout` call."""
        from rcdpr_env.envs.step_kernels import OWN_VALUES, READ_VALUES, step_readout

        payload, drones, tension = out.payload, out.drones, self.system.tension
        cables = self._cable_distances(out)
        obs, pos_err, rot_err, rot_norm, distances, values, *own_values = step_readout(
            out.reference.position,
            out.reference.rotation,
            payload.position,
            payload.rotation,
            payload.twist,
            out.cable_dirs,
            self.attach_local,
            out.tension.tensions,
            out.tension_meas,
            tension.t_min,
            tension.t_max,
            self.scene.goal_vector(out.time, payload.position, drones.position),
            self.rates.rate,
            self.task.max_rate,
            drones.position,
            actions,
            self.previous_action,
            self.task.neighbours,
            self.safe_distance,
            cables,
        )
        measures = StepMeasures(
            position_error=float(pos_err),
            rotation_error_vector=rot_err,
            rotation_error=float(rot_norm),
            drone_distances=distances,
            cable_distances=cables,
            formation_error=self.scene.formation_error(out.time, payload.position, drones.position),
        )
        own = dict(zip(OWN_VALUES, own_values, strict=True))
        team = dict(zip(READ_VALUES, values.tolist(), strict=True))
        return measures, obs.astype(np.float32), team, own

    def _measures(self, out: TickOutput) -> StepMeasures:
        pos = out.drones.position
        rot_err = rotation_error(out.reference.rotation, out.payload.rotation)
        return StepMeasures(
            position_error=float(np.linalg.norm(out.reference.position - out.payload.position)),
            rotation_error_vector=rot_err,
            rotation_error=float(np.linalg.norm(rot_err)),
            drone_distances=self._drone_distances(pos),
            cable_distances=self._cable_distances(out),
            formation_error=self.scene.formation_error(out.time, out.payload.position, pos),
        )

    def _blow_wind(self) -> None:
        sigma, tau = self.task.wind_force_std, self.task.wind_time_constant
        if sigma == 0.0:
            return
        dt = self.step_dt
        noise = self._rng.normal(size=self.wind.shape)
        self.wind += -self.wind * dt / tau + sigma * np.sqrt(2 * dt / tau) * noise
        self.loop.sim.apply_forces(self.wind[0], self.wind[1:])

    def tick_reason(self, out: TickOutput) -> str | None:
        """Reasons checked after every control tick (they can end a step early)."""
        term = self.task.termination
        if not out.stable or not np.isfinite(out.tension_meas).all():
            return "unstable"
        slack = out.tension_meas.min() < term.slack_tension
        self.slack_time = self.slack_time + self.control_dt if slack else 0.0
        if self.slack_time >= term.slack_time - 1e-9:
            return "cable_slack"
        infeasible = not out.tension.feasible
        self.infeasible_time = self.infeasible_time + self.control_dt if infeasible else 0.0
        if self.infeasible_time >= term.infeasible_time - 1e-9:
            return "td_infeasible"
        return None

    def _state_reason(self, out: TickOutput, measures: StepMeasures) -> str | None:
        """Reasons checked on the state at the end of a step."""
        term = self.task.termination
        pos = out.drones.position
        if measures.drone_distances.min() < self.safe_distance:
            return "drone_collision"
        if self.scene.wall_collision(pos):
            return "wall_collision"
        if pos[:, 2].min() < self.system.drone.radius or out.payload.position[2] < 0.1:
            return "ground_contact"
        if measures.position_error > term.max_position_error:
            return "payload_error"
        if measures.rotation_error > term.max_rotation_error:
            return "payload_error"
        return None

    # ------------------------------------------------------------------ readouts
    @staticmethod
    def _drone_distances(pos: Array) -> Array:
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        return d

    def _cable_distances(self, out: TickOutput) -> Array:
        """Distances between the cable segments where ``cable_clearance`` prices them
        (all inf otherwise: the term is then 0 and not worth the cost)."""
        if not self.weights.get("cable_clearance", 0.0) > 0:
            return np.full((self.num_agents,) * 2, np.inf)
        attach = out.drones.position - out.cable_dists[:, None] * out.cable_dirs
        return segment_distances(attach, out.drones.position)

    def _observe(
        self, out: TickOutput, last_action: Array, measures: StepMeasures
    ) -> NDArray[np.float32]:
        t = out.time
        x = ObservationInputs(
            payload_pos_err=out.reference.position - out.payload.position,
            payload_rot=out.payload.rotation,
            payload_rot_err=measures.rotation_error_vector,
            payload_twist=out.payload.twist,
            cable_dirs=out.cable_dirs,
            attach_local=self.attach_local,
            tension_cmd=out.tension.tensions,
            tension_meas=out.tension_meas,
            t_min=self.system.tension.t_min,
            t_max=self.system.tension.t_max,
            goal=self.scene.goal_vector(t, out.payload.position, out.drones.position),
            rates=self.rates.rate,
            max_rate=self.task.max_rate,
            drone_pos=out.drones.position,
            drone_distances=measures.drone_distances,
            last_action=last_action,
        )
        return build_observations(x, self.task.neighbours)

    def _add_noise(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Observation noise (``observation_noise_std``), clipped to the Box."""
        if self.task.observation_noise_std > 0:
            noise = self._rng.normal(0.0, self.task.observation_noise_std, obs.shape)
            obs = np.clip(obs + noise, -10.0, 10.0).astype(np.float32)
        return obs

    def _reward_inputs(
        self, out: TickOutput, action: Array, measures: StepMeasures, terminated: bool
    ) -> RewardInputs:
        return RewardInputs(
            tension_cmd=out.tension.tensions,
            t_min=self.system.tension.t_min,
            t_max=self.system.tension.t_max,
            formation_error=measures.formation_error,
            drone_distances=measures.drone_distances,
            safe_distance=self.safe_distance,
            cable_distances=measures.cable_distances,
            position_error=measures.position_error,
            rotation_error=measures.rotation_error,
            action=action,
            previous_action=self.previous_action,
            terminated=terminated,
        )

    def _info(
        self, out: TickOutput, terms: dict[str, float], reason: str | None, measures: StepMeasures
    ) -> dict[str, Any]:
        def finite(x: Array) -> Array:
            x = np.asarray(x, dtype=float)
            if np.isfinite(x).all():
                return x.copy()
            return np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)

        pos_err = measures.position_error
        if not math.isfinite(pos_err):  # a blown-up state: report its finite part
            pos_err = float(np.linalg.norm(finite(out.reference.position - out.payload.position)))

        info: dict[str, Any] = {
            "tension_cmd": finite(out.tension.tensions),
            "tension_meas": finite(out.tension_meas),
            "tension_no_td": finite(out.tension_no_td),
            "td_feasible": bool(out.tension.feasible),
            "cable_dirs": finite(out.cable_dirs),
            "payload_pos_err": pos_err,
            "payload_rot_err": measures.rotation_error,
            "formation_err": measures.formation_error,
            "formation_radius": formation_radius(out.payload.position, out.drones.position),
            "agent_rewards": np.zeros(self.num_agents),
            "termination_code": termination_code(reason),
            "time": out.time,
        }
        for name in TERMS:
            info[info_key(name)] = float(terms[name])
        return info

    # ------------------------------------------------------------------ render
    def render(self) -> NDArray[np.uint8] | None:
        """An RGB frame (``rgb_array``) or a viewer sync (``human``); cables coloured by tension."""
        tension = self.system.tension
        meas = self.last.tension_meas if self.last is not None else None
        if self.render_mode == "rgb_array":
            from rcdpr_env.sim.render import FrameRenderer

            if self._renderer is None:
                self._renderer = FrameRenderer(self.model)
            return self._renderer.render(self.data, meas, tension.t_min, tension.t_max)
        if self.render_mode == "human":
            import mujoco.viewer

            if self._viewer is None:
                self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
        return None

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _close_viewer(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def close(self) -> None:
        """Release rendering resources."""
        self._close_renderer()
        self._close_viewer()
