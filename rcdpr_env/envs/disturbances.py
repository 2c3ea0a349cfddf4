"""What a task does to the team beyond its reference: physics, wind, gusts, drone faults.

At every reset :meth:`Disturbances.physics` draws the episode's physical system from the
nominal one (``randomize``: payload mass, centre of mass, inertia, cable lengths); the
controller keeps the nominal payload and learns the true cable lengths (they are
measured). During the episode :meth:`Disturbances.blow` applies wind: an
Ornstein-Uhlenbeck force per body (payload and each drone) with stationary standard
deviation ``wind_force_std`` N and correlation time ``wind_time_constant`` s, integrated
exactly over each env step (``w ← a w + σ √(1 − a²) ξ``, ``a = exp(−Δt/τ)``), so any
time constant is stable; to it are added the forces the task's scene schedules
(:meth:`rcdpr_env.envs.scenes.Scene.external_forces`, e.g. ``gusts``), held over the step.
A drone fault the scene schedules (:meth:`~rcdpr_env.envs.scenes.Scene.thrust_shares`,
``drone_fault``) lowers the drone's largest thrust in the simulator and its cable's upper
bound in the tension distribution, from the step it happens at (:meth:`Disturbances.weaken`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from rcdpr_env.config import SystemConfig
from rcdpr_env.envs.scenes import Scene
from rcdpr_env.envs.tasks import TaskConfig
from rcdpr_env.sim.loop import ClosedLoop
from rcdpr_env.sim.simulator import Simulator


class Disturbances:
    """The task's physics randomisation and wind, for one team."""

    def __init__(
        self, task: TaskConfig, nominal: SystemConfig, scene: Scene, step_dt: float
    ) -> None:
        self.spreads = dict(task.randomize)
        self.nominal = nominal
        self.scene = scene
        self.randomizes = any(self.spreads.values())
        """Whether every reset draws a new physical system (and so a new simulator)."""
        self.wind_std = task.wind_force_std
        self.wind_decay = math.exp(-step_dt / task.wind_time_constant)
        self.wind = np.zeros((nominal.num_drones + 1, 3))
        """The current wind force (N) on the payload (row 0) and each drone."""
        self.shares = np.ones(nominal.num_drones)
        """Each drone's share of its thrust above hover (1: whole)."""

    def reset(self) -> None:
        """Calm air, whole drones (the loop's reset restores the bounds and thrusts)."""
        self.wind = np.zeros_like(self.wind)
        self.shares = np.ones_like(self.shares)

    def weaken(self, loop: ClosedLoop) -> None:
        """Apply the scene's drone fault when it comes: the drones' largest thrusts and
        the cables' upper tension bounds follow their shares."""
        shares = self.scene.thrust_shares(loop.sim.time, self.nominal.num_drones)
        if shares is None or np.array_equal(shares, self.shares):
            return
        self.shares = np.asarray(shares, dtype=float).copy()
        drone, tension = self.nominal.drone, self.nominal.tension
        hover = drone.mass * self.nominal.gravity
        loop.sim.set_max_thrust(hover + self.shares * (drone.max_thrust - hover))
        loop.set_upper_bounds(np.maximum(self.shares * tension.t_max, 2.0 * tension.t_min))

    def physics(self, rng: np.random.Generator) -> SystemConfig:
        """This episode's physical system: the nominal one perturbed by ``randomize``."""
        r, cfg = self.spreads, self.nominal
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

    def blow(self, rng: np.random.Generator, sim: Simulator) -> None:
        """Advance the wind by one env step and apply it with the scene's forces of the
        step (no draw without wind, no call without either)."""
        scheduled = self.scene.external_forces(sim.time, self.nominal.num_drones)
        if self.wind_std == 0.0 and scheduled is None:
            return
        if self.wind_std > 0.0:
            a = self.wind_decay
            noise = rng.normal(size=self.wind.shape)
            self.wind = a * self.wind + self.wind_std * math.sqrt(1.0 - a * a) * noise
        payload, drones = self.wind[0], self.wind[1:]
        if scheduled is not None:
            payload, drones = payload + scheduled[0], drones + scheduled[1]
        sim.apply_forces(payload, drones)
