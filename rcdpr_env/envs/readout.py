"""From a step's last control tick to what the agents get: observations, rewards, info.

:class:`Readout` computes the step's measures (payload errors, drone and cable
distances, formation error), the observation rows, the reward terms (team and per
agent), the state reasons that end an episode at the end of a step, and the info dict.
With the compiled readout the measures, observations and unweighted reward values are
one call (:func:`rcdpr_env.envs.step_kernels.step_readout`), tested against the numpy
functions (:mod:`~rcdpr_env.envs.observations`, :mod:`~rcdpr_env.envs.rewards`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rcdpr_env.config import SystemConfig
from rcdpr_env.core.geometry import Array, rotation_error, segment_distances
from rcdpr_env.envs.observations import ObservationInputs, build_observations
from rcdpr_env.envs.rewards import TERMS, RewardInputs, agent_rewards, info_key, reward_terms
from rcdpr_env.envs.scenes import Scene, formation_radius
from rcdpr_env.envs.tasks import TaskConfig
from rcdpr_env.envs.terminations import termination_code
from rcdpr_env.sim.ticks import TickOutput

Bounds = tuple[Array, Array]
"""Each cable's tension bounds ``(lower, upper)`` (m,) now (N)."""


@dataclass(frozen=True)
class StepMeasures:
    """Quantities of a step's last tick read by several of reasons, rewards and info."""

    position_error: float  # |p_d − p| (m)
    rotation_error_vector: Array  # log(R_d Rᵀ) (rad, world)
    rotation_error: float  # its norm
    drone_distances: Array  # (m, m), inf on the diagonal
    cable_distances: Array  # (m, m) between cable segments (all inf unless priced)
    formation_error: float


@dataclass(frozen=True)
class Reading:
    """What :meth:`Readout.read` gives: the measures, the noise-free observations and
    the reward values computed with them (unweighted, team and per agent; empty on the
    numpy path, where the reward functions compute them)."""

    measures: StepMeasures
    observations: NDArray[np.float32]  # (m, obs_dim)
    values: dict[str, float]
    own: dict[str, Array]


def _finite(x: Array) -> Array:
    """A copy of ``x`` with NaN and inf replaced by 0 (a blown-up state's info)."""
    x = np.asarray(x, dtype=float)
    if np.isfinite(x).all():
        return x.copy()
    return np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)


class Readout:
    """Observations, reward terms, state reasons and info of one task's team."""

    def __init__(
        self,
        task: TaskConfig,
        system: SystemConfig,
        scene: Scene,
        safe_distance: float,
        compiled: bool,
    ) -> None:
        self.task = task
        self.system = system
        self.scene = scene
        self.num_agents = system.num_drones
        self.safe_distance = safe_distance
        self.weights = dict(task.reward_weights)
        self.attach_local = np.asarray(system.attach_points, dtype=float)
        self.compiled = compiled
        """Whether :meth:`read` runs compiled (False: the numpy reference)."""

    # ------------------------------------------------------------------ measures, obs
    def read(
        self, out: TickOutput, actions: Array, previous: Array, rates: Array, bounds: Bounds
    ) -> Reading:
        """Measures, noise-free observations and reward values of the tick ``out``,
        after ``actions`` (observed as the last action), ``previous`` the step before's,
        ``rates`` the filtered cable rates, ``bounds`` each cable's tension bounds now."""
        if self.compiled:
            return self._read_compiled(out, actions, previous, rates, bounds)
        measures = self._measures(out)
        return Reading(measures, self._observe(out, actions, measures, rates, bounds), {}, {})

    def _read_compiled(
        self, out: TickOutput, actions: Array, previous: Array, rates: Array, bounds: Bounds
    ) -> Reading:
        from rcdpr_env.envs.step_kernels import OWN_VALUES, READ_VALUES, step_readout

        payload, drones = out.payload, out.drones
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
            *bounds,
            self.scene.goal_vector(out.time, payload.position, drones.position),
            rates,
            self.task.max_rate,
            drones.position,
            actions,
            previous,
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
        return Reading(measures, obs.astype(np.float32), team, own)

    def _measures(self, out: TickOutput) -> StepMeasures:
        pos = out.drones.position
        rot_err = rotation_error(out.reference.rotation, out.payload.rotation)
        distances = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
        np.fill_diagonal(distances, np.inf)
        return StepMeasures(
            position_error=float(np.linalg.norm(out.reference.position - out.payload.position)),
            rotation_error_vector=rot_err,
            rotation_error=float(np.linalg.norm(rot_err)),
            drone_distances=distances,
            cable_distances=self._cable_distances(out),
            formation_error=self.scene.formation_error(out.time, out.payload.position, pos),
        )

    def _cable_distances(self, out: TickOutput) -> Array:
        """Distances between the cable segments where ``cable_clearance`` prices them
        (all inf otherwise: the term is then 0 and not worth the cost)."""
        if not self.weights.get("cable_clearance", 0.0) > 0:
            return np.full((self.num_agents,) * 2, np.inf)
        attach = out.drones.position - out.cable_dists[:, None] * out.cable_dirs
        return segment_distances(attach, out.drones.position)

    def _observe(
        self,
        out: TickOutput,
        last_action: Array,
        measures: StepMeasures,
        rates: Array,
        bounds: Bounds,
    ) -> NDArray[np.float32]:
        x = ObservationInputs(
            payload_pos_err=out.reference.position - out.payload.position,
            payload_rot=out.payload.rotation,
            payload_rot_err=measures.rotation_error_vector,
            payload_twist=out.payload.twist,
            cable_dirs=out.cable_dirs,
            attach_local=self.attach_local,
            tension_cmd=out.tension.tensions,
            tension_meas=out.tension_meas,
            t_min=bounds[0],
            t_max=bounds[1],
            goal=self.scene.goal_vector(out.time, out.payload.position, out.drones.position),
            rates=rates,
            max_rate=self.task.max_rate,
            drone_pos=out.drones.position,
            drone_distances=measures.drone_distances,
            last_action=last_action,
        )
        return build_observations(x, self.task.neighbours)

    def add_noise(self, obs: NDArray[np.float32], rng: np.random.Generator) -> NDArray[np.float32]:
        """Observation noise (``observation_noise_std``), clipped to the Box."""
        if self.task.observation_noise_std > 0:
            noise = rng.normal(0.0, self.task.observation_noise_std, obs.shape)
            obs = np.clip(obs + noise, -10.0, 10.0).astype(np.float32)
        return obs

    # ------------------------------------------------------------------ reasons, rewards
    def state_reason(self, out: TickOutput, measures: StepMeasures) -> str | None:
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

    def rewards(
        self,
        out: TickOutput,
        reading: Reading,
        actions: Array,
        previous: Array,
        terminated: bool,
        bounds: Bounds,
    ) -> tuple[dict[str, float], float, Array]:
        """The weighted reward terms, their sum and each agent's reward."""
        m = reading.measures
        inputs = RewardInputs(
            tension_cmd=out.tension.tensions,
            t_min=bounds[0],
            t_max=bounds[1],
            formation_error=m.formation_error,
            drone_distances=m.drone_distances,
            safe_distance=self.safe_distance,
            cable_distances=m.cable_distances,
            position_error=m.position_error,
            rotation_error=m.rotation_error,
            action=actions,
            previous_action=previous,
            terminated=terminated,
        )
        terms = reward_terms(inputs, self.weights, reading.values)
        reward = float(sum(terms.values()))
        if self.task.agent_reward == "local":
            per_agent = agent_rewards(inputs, self.weights, terms, reading.own)
        else:
            per_agent = np.full(self.num_agents, reward)
        return terms, reward, per_agent

    # ------------------------------------------------------------------ info
    def info(
        self,
        out: TickOutput,
        terms: dict[str, float],
        reason: str | None,
        measures: StepMeasures,
        bounds: Bounds,
    ) -> dict[str, Any]:
        """The step's info: the same keys at reset and at every step, all finite."""
        pos_err = measures.position_error
        if not math.isfinite(pos_err):  # a blown-up state: report its finite part
            pos_err = float(np.linalg.norm(_finite(out.reference.position - out.payload.position)))
        info: dict[str, Any] = {
            "tension_cmd": _finite(out.tension.tensions),
            "tension_meas": _finite(out.tension_meas),
            "tension_no_td": _finite(out.tension_no_td),
            "tension_max": bounds[1].copy(),
            "td_feasible": bool(out.tension.feasible),
            "cable_dirs": _finite(out.cable_dirs),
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
