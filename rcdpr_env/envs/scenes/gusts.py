"""``gusts``: a gentle random trajectory under strong, bounded gusts on the payload and drones.

``balance``'s trajectory generator and rewards, with ``formation``'s gentle amplitudes
(the wind is the task). Every episode draws a steady wind (``steady``: its force on the
payload, N, horizontal, of a heading drawn per episode, faded in over the reference's
ramp) and ``count`` discrete gusts (``configs/tasks/gusts.yaml``, ``task.disturbance``),
each a "1-cosine" pulse, the discrete-gust shape of aircraft certification: over its
duration ``T`` from its onset ``t0`` the force is
``F(t) = (F_peak / 2) (1 − cos(2π (t − t0) / T))`` along a direction drawn per gust
(horizontal azimuth uniform, a vertical share in ``vertical``), on the payload and,
times ``drone_fraction``, on every drone. Gusts may overlap. On top blows the task's
Ornstein-Uhlenbeck turbulence (``wind_force_std``, ``wind_time_constant``). The agents
observe neither: they feel the gusts through the payload's error and their tensions.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.scenes.balance import BalanceScene
from rcdpr_env.envs.scenes.base import read_range
from rcdpr_env.sim.references import ReferenceSource, quintic_smoothstep
from rcdpr_env.validation import ConfigError, check_keys

KEYS = ("steady", "count", "peak_force", "duration", "vertical", "drone_fraction", "window")


@dataclass(frozen=True)
class GustParams:
    """``task.disturbance`` of ``gusts``: each a ``[low, high]`` range drawn from (a
    number: fixed)."""

    steady: tuple[float, float]  # N on the payload, horizontal, for the whole episode
    count: tuple[float, float]  # gusts per episode (integers)
    peak_force: tuple[float, float]  # N on the payload
    duration: tuple[float, float]  # s
    vertical: tuple[float, float]  # vertical share of the unit direction, in [-1, 1]
    drone_fraction: tuple[float, float]  # force on each drone / the payload's
    window: tuple[float, float]  # s, when gusts may start

    @classmethod
    def parse(cls, spec: Mapping[str, Any], path: str = "task.disturbance") -> GustParams:
        check_keys(spec, KEYS, path, required=KEYS)
        ranges = {key: read_range(spec, key, path) for key in KEYS}
        low, high = ranges["count"]
        if low < 0 or low != int(low) or high != int(high):
            raise ConfigError(f"{path}.count", f"must be integers >= 0, got {spec['count']!r}")
        for key in ("steady", "peak_force", "drone_fraction", "window"):
            if ranges[key][0] < 0:
                raise ConfigError(f"{path}.{key}", f"must be >= 0, got {spec[key]!r}")
        if ranges["duration"][0] <= 0:
            raise ConfigError(f"{path}.duration", f"must be > 0 s, got {spec['duration']!r}")
        if not -1.0 <= ranges["vertical"][0] <= ranges["vertical"][1] <= 1.0:
            raise ConfigError(f"{path}.vertical", f"must lie in [-1, 1], got {spec['vertical']!r}")
        return cls(**ranges)


class GustsScene(BalanceScene):
    """``balance``'s reference and goal, with this episode's gusts (module docstring)."""

    task = "gusts"
    summary = (
        "A gentle random trajectory under a steady wind and strong, bounded discrete gusts "
        "(1-cosine pulses of random direction, strength and length) plus turbulence, on "
        "the payload and the drones; the agents do not observe the wind."
    )
    oracle_motions = ("greedy",)  # no constant shape rides out a gust; a following motion can
    measured_disturbance = MappingProxyType(
        {
            "steady": (2.0, 4.0),
            "count": (2.0, 4.0),
            "peak_force": (2.0, 4.0),
            "duration": (1.0, 3.0),
            "vertical": (-0.3, 0.3),
            "drone_fraction": (0.3, 0.5),
            "window": (2.0, 17.0),
        }
    )

    def parse_disturbance(self, spec: Mapping[str, Any]) -> None:
        self.gusts = GustParams.parse(spec)
        self.onsets = self.durations = np.zeros(0)
        self.forces = self.drone_shares = np.zeros((0, 3))
        self.steady = self.steady_drone = np.zeros(3)

    def new_episode(self, rng: np.random.Generator) -> ReferenceSource:
        """``balance``'s draws, then the steady wind (force, heading, drone share) and the
        gusts (count, onsets, durations, peaks, directions, drone shares)."""
        reference = super().new_episode(rng)
        g = self.gusts
        heading = rng.uniform(0.0, 2 * np.pi)
        self.steady = rng.uniform(*g.steady) * np.array([np.cos(heading), np.sin(heading), 0.0])
        self.steady_drone = rng.uniform(*g.drone_fraction) * self.steady
        count = int(rng.integers(int(g.count[0]), int(g.count[1]) + 1))
        self.onsets = rng.uniform(*g.window, count)
        self.durations = rng.uniform(*g.duration, count)
        azimuth = rng.uniform(0.0, 2 * np.pi, count)
        up = rng.uniform(*g.vertical, count)
        flat = np.sqrt(1.0 - up * up)
        direction = np.stack([flat * np.cos(azimuth), flat * np.sin(azimuth), up], axis=1)
        self.forces = rng.uniform(*g.peak_force, count)[:, None] * direction
        self.drone_shares = rng.uniform(*g.drone_fraction, count)[:, None] * self.forces
        return reference

    def _pulses(self, t: float) -> Array:
        """Each gust's share of its peak at time t, in [0, 1]."""
        phase = (t - self.onsets) / self.durations
        inside = (phase >= 0.0) & (phase <= 1.0)
        return np.where(inside, 0.5 * (1.0 - np.cos(2 * np.pi * phase)), 0.0)

    def external_forces(self, t: float, num_drones: int) -> tuple[Array, Array] | None:
        """The steady wind and the gusts' force on the payload and on each drone at t."""
        pulses = self._pulses(t)
        fade = quintic_smoothstep(min(t / self.reference.ramp_time, 1.0))[0]
        payload = fade * self.steady + pulses @ self.forces
        drone = fade * self.steady_drone + pulses @ self.drone_shares
        return payload, np.tile(drone, (num_drones, 1))
