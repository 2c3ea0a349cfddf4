"""``drone_fault``: a random trajectory, and one drone loses part of its thrust.

``balance``'s trajectory generator and rewards (larger and faster trajectories in
``configs/tasks/drone_fault.yaml``, where a fault matters). At a time drawn per episode
(``fault_time``), a drone drawn per episode keeps only a share of its thrust above hover
(``share``, drawn per episode): its largest thrust drops to
``m g + share · (max_thrust − m g)`` and a health monitor tells the tension distribution
its cable's upper bound is now ``share · t_max``. The team's geometry is the healthy one:
with the bound lowered, the distribution of the resting team is often infeasible, and
the internal motions must re-shape the team so that the others take the load. Each drone
observes its own bounds (its margins in the observation), and the health monitor
broadcasts the fault's severity to the whole team: the goal's third entry, ``0`` while
every drone is whole and ``1 − share`` from the fault on (which drone failed is not
broadcast). The goal's other entries are ``balance``'s.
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
from rcdpr_env.sim.references import ReferenceSource
from rcdpr_env.validation import ConfigError, check_keys

KEYS = ("fault_time", "share")

FAULT_BLOOM = 0.3
"""``shrink-bloom``'s bloom ``s = ∫α dt`` once the fault is broadcast: of 0.2, 0.3, 0.35,
0.4 and 0.5 it kept the most study episodes whole (11 of 12, seeds 31000–31011)."""


@dataclass(frozen=True)
class FaultParams:
    """``task.disturbance`` of ``drone_fault``: ``[low, high]`` ranges drawn per episode."""

    fault_time: tuple[float, float]  # s
    share: tuple[float, float]  # of the thrust above hover (and of t_max) the drone keeps

    @classmethod
    def parse(cls, spec: Mapping[str, Any], path: str = "task.disturbance") -> FaultParams:
        check_keys(spec, KEYS, path, required=KEYS)
        fault_time = read_range(spec, "fault_time", path)
        share = read_range(spec, "share", path)
        if fault_time[0] < 0:
            raise ConfigError(f"{path}.fault_time", f"must be >= 0 s, got {spec['fault_time']!r}")
        if not 0.0 < share[0] <= share[1] <= 1.0:
            raise ConfigError(f"{path}.share", f"must lie in (0, 1], got {spec['share']!r}")
        return cls(fault_time, share)


class DroneFaultScene(BalanceScene):
    """``balance``'s reference generator and goal; one drone weakens at this episode's
    fault time."""

    task = "drone_fault"
    summary = (
        "Follow a random 6-DoF trajectory (larger and faster than ``balance``'s); at a "
        "random time one random drone loses part of its thrust; the tension "
        "distribution is told its cable's lowered upper bound and the team the fault's "
        "severity: the team must re-shape so that the others take the load."
    )
    baseline_options = MappingProxyType(
        {
            # Eq. (30) closed on the health monitor: bloom by s = ∫α dt at 0.4 rad/s once
            # the fault is broadcast.
            "shrink-bloom": {"fault_bloom": FAULT_BLOOM},
            "radius-feedback": {},  # balance's goal in the first two entries
            "fault-bloom": {},  # the broadcast severity, the goal's third entry
        }
    )
    measured_disturbance = MappingProxyType({"fault_time": (2.0, 8.0), "share": (0.02, 0.1)})

    def parse_disturbance(self, spec: Mapping[str, Any]) -> None:
        self.fault = FaultParams.parse(spec)
        self.fault_time, self.faulty, self.share = np.inf, 0, 1.0

    def new_episode(self, rng: np.random.Generator) -> ReferenceSource:
        """``balance``'s draws, then the fault: its time, the drone (of the 8), its share."""
        reference = super().new_episode(rng)
        self.fault_time = float(rng.uniform(*self.fault.fault_time))
        self.faulty = int(rng.integers(0, 1 << 30))  # taken modulo the team size
        self.share = float(rng.uniform(*self.fault.share))
        return reference

    def onset(self) -> float:
        """The fault time."""
        return self.fault_time

    def goal_vector(self, t: float, payload_pos: Array, drone_pos: Array) -> Array:
        """``(target radius, radius − target, severity)``: the severity ``1 − share`` the
        health monitor broadcasts from the fault time on, ``0`` before it."""
        goal = super().goal_vector(t, payload_pos, drone_pos)
        goal[2] = 1.0 - self.share if t >= self.fault_time else 0.0
        return goal

    def thrust_shares(self, t: float, num_drones: int) -> Array | None:
        """All whole before the fault time, then the faulty drone at its share."""
        if t < self.fault_time:
            return None
        shares = np.ones(num_drones)
        shares[self.faulty % num_drones] = self.share
        return shares
