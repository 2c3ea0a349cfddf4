"""One transport core shared by the Gymnasium, PettingZoo and vector faces: reset, step, render.

Per env step: the agents' 2-D actions (one per cable, in [−1, 1]²) become target cable
angular velocities (:class:`~rcdpr_env.envs.actions.ActionInterface`); the task's
disturbances act (:class:`~rcdpr_env.envs.disturbances.Disturbances`); the closed loop
runs ``control_ticks_per_step`` control ticks in one call
(:meth:`rcdpr_env.sim.loop.ClosedLoop.run_ticks`, stopping at the first with a reason),
each advancing the rate filter (:class:`rcdpr_env.sim.strategies.FilteredRates`), so the
controller's feed-forward stays exact; then the observations, reward terms, termination
reason and info are read from the last tick (:class:`~rcdpr_env.envs.readout.Readout`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.actions import ActionInterface
from rcdpr_env.envs.disturbances import Disturbances
from rcdpr_env.envs.observations import observation_size
from rcdpr_env.envs.readout import Readout
from rcdpr_env.envs.rewards import TERMS
from rcdpr_env.envs.scenes import task_spec
from rcdpr_env.envs.spaces import ACTION_DIM
from rcdpr_env.envs.tasks import make_task_config, task_system
from rcdpr_env.sim.loop import ClosedLoop
from rcdpr_env.sim.references import HoldReference, ReferenceSource
from rcdpr_env.sim.simulator import Simulator
from rcdpr_env.sim.strategies import FilteredRates
from rcdpr_env.sim.ticks import TickLimits, TickOutput, TickRun


@dataclass(frozen=True)
class StepOutcome:
    """What one env step produced, shared by every face."""

    observations: NDArray[np.float32]  # (m, obs_dim)
    reward: float
    terminated: bool
    info: dict[str, Any]


class TransportCore:
    """The environment logic, independent of the Gymnasium / PettingZoo APIs."""

    def __init__(
        self, task: str | None = None, render_mode: str | None = None, **overrides: Any
    ) -> None:
        self.task = make_task_config(task, overrides)
        self.system = sys_cfg = task_system(self.task)
        self.num_agents = sys_cfg.num_drones
        self.render_mode = render_mode
        self.control_dt = sys_cfg.timing.control_dt
        self.step_dt = self.control_dt * self.task.control_ticks_per_step
        self.obs_dim = observation_size(self.task.neighbours)
        self.scene = task_spec(self.task.name).scene(
            self.task.reference, self.task.goal, sys_cfg, self.task.disturbance
        )
        start = self.scene.start
        rest_dirs = np.asarray(sys_cfg.cable_dirs, dtype=float)
        self.rates = FilteredRates(
            self.num_agents, self.task.action_frame, self.task.action_time_constant, self.control_dt
        )
        self.loop = ClosedLoop(
            sys_cfg, HoldReference(start), self.rates, Simulator(sys_cfg, self.scene.add_obstacles)
        )
        term = self.task.termination
        self.limits = TickLimits(term.slack_tension, term.slack_time, term.infeasible_time)
        """What ends a step's ticks early (besides a blow-up)."""
        self.safe_distance = term.min_drone_distance or 2 * sys_cfg.drone.radius
        compiled = sys_cfg.backend == "numba"
        self.actions = ActionInterface(self.task, rest_dirs, compiled)
        self.disturbances = Disturbances(self.task, sys_cfg, self.scene, self.step_dt)
        self.readout = Readout(self.task, sys_cfg, self.scene, self.safe_distance, compiled)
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

    @property
    def compiled_readout(self) -> bool:
        """Whether the Python around the ticks runs compiled (the action modes and the
        readout, :mod:`rcdpr_env.envs.step_kernels`); set it False for the numpy reference
        of both (the ticks: ``loop.compiled_ticks``)."""
        return self.actions.compiled and self.readout.compiled

    @compiled_readout.setter
    def compiled_readout(self, value: bool) -> None:
        self.actions.compiled = self.readout.compiled = bool(value)

    def _reset_episode_state(self) -> None:
        self.previous_action = np.zeros((self.num_agents, ACTION_DIM))
        self.actions.reset()
        self.disturbances.reset()
        self.last: TickOutput | None = None
        self.last_obs = np.zeros((self.num_agents, self.obs_dim), dtype=np.float32)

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
        if self.disturbances.randomizes:
            physics = self.disturbances.physics(rng)
            self.loop.sim = Simulator(physics, self.scene.add_obstacles)
            # The cables are measured: the controller plans with their true lengths. The
            # payload's mass, centre of mass and inertia stay the nominal ones it knows.
            self.loop.set_cable_lengths(np.asarray(physics.cable_lengths))
            self.close()  # the renderer and viewer show the old model: they reopen on the new
        self.scene.place_obstacles(self.model)  # this episode's walls (gap)
        self._reset_episode_state()
        self.loop.reset()
        self.last = out = self.loop.readout()
        bounds = self.loop.tension_bounds
        reading = self.readout.read(
            out, self.previous_action, self.previous_action, self.rates.rate, bounds
        )
        self.last_obs = self.readout.add_noise(reading.observations, rng)
        info = self.readout.info(out, dict.fromkeys(TERMS, 0.0), None, reading.measures, bounds)
        return self.last_obs, info

    # ------------------------------------------------------------------ step
    def validate(self, actions: Any) -> Array:
        """``(m, 2)`` float actions clipped to [−1, 1]; NaN, inf or a wrong shape raise."""
        return self.actions.validate(actions)

    def step(self, actions: Any) -> StepOutcome:
        """Advance one env step with ``(m, 2)`` actions."""
        applied = self.begin_step(actions)
        return self.finish_step(
            self.loop.run_ticks(self.task.control_ticks_per_step, self.limits), applied
        )

    def begin_step(self, actions: Any) -> Array:
        """Validate ``(m, 2)`` actions, command their rates and blow the wind; the validated
        actions. The step's ticks follow (:meth:`rcdpr_env.sim.loop.ClosedLoop.run_ticks`
        with :attr:`limits`), then :meth:`finish_step`: :meth:`step` in three parts, so
        that a batched env can tick many cores together."""
        a = self.actions.validate(actions)
        self.rates.set_target(self.actions.command(a, self.frame_directions()))
        self.disturbances.weaken(self.loop)
        self.disturbances.blow(self._rng, self.loop.sim)
        return a

    def frame_directions(self) -> Array:
        """The reference cable directions ``(m, 3)`` now, in the action frame."""
        loop = self.loop
        return self.actions.frame_directions(loop.n_ref, loop.reference_now().rotation)

    def finish_step(self, run: TickRun, actions: Array) -> StepOutcome:
        """Observations, rewards and the termination reason after the step's ticks."""
        out, reason = run.last, run.reason
        bounds = self.loop.tension_bounds
        reading = self.readout.read(out, actions, self.previous_action, self.rates.rate, bounds)
        if reason == "unstable":
            obs = self.last_obs.copy()
        else:
            obs = self.readout.add_noise(reading.observations, self._rng)
            reason = reason or self.readout.state_reason(out, reading.measures)
        terms, reward, per_agent = self.readout.rewards(
            out, reading, actions, self.previous_action, reason is not None, bounds
        )
        self.previous_action = actions
        self.last, self.last_obs = out, obs
        info = self.readout.info(out, terms, reason, reading.measures, bounds)
        info["agent_rewards"] = per_agent
        return StepOutcome(obs, reward, reason is not None, info)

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

    def close(self) -> None:
        """Release rendering resources (a later ``render`` opens them again)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
