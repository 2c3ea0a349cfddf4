"""``formation``: a gentle smooth trajectory (``balance``'s) and a target formation radius
that jumps to a new random value every ``change_every`` seconds, observed as the goal.

``configs/tasks/formation.yaml`` gives the reference (as ``balance``) and the goal
(:class:`FormationGoalParams`). The observed goal is ``balance``'s, ``(target radius,
radius − target, 0)``; with ``fine_error_scale`` set its third entry is the radius error
again, ``(radius − target) / fine_error_scale`` (clipped, as every entry, to ±10): a
millimetre-scale view of the error, an observation option for policies that must hold a
radius precisely (``docs/learning.md`` reports what it did to the MAPPO recipe: no gain).

With ``feasible_targets`` (on in the shipped YAML) a drawn target the team cannot hold
along its interval of the episode's reference, by the static check of
:mod:`rcdpr_env.envs.scenes.feasibility`, is raised in 1 cm steps to the smallest radius
it can (at most the resting one); the draws themselves are unchanged, so an episode whose
targets all pass is the same as without the check. Those targets were what ended
episodes early (``docs/learning.md``, robust transport). ``target_tension_margin`` (N)
asks the check for every tension that far inside its bounds: with none, a target can sit
at the edge where only the uniform shrink of the check survives, and a policy whose shape
is not uniform (or overshoots the radius) loses the episode there.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.scenes.balance import BalanceScene
from rcdpr_env.envs.scenes.base import read_vector, required
from rcdpr_env.envs.scenes.feasibility import RadiusFeasibility
from rcdpr_env.sim.references import ReferenceSource
from rcdpr_env.validation import ConfigError, boolean, check_keys, integer, number, positive

TARGET_STEP = 0.01
"""m: how far at a time an infeasible target is raised."""

SAMPLES_PER_INTERVAL = 21
"""Instants of an interval at which the static check runs (every 0.25 s of 5 s)."""

MAX_TARGET_TENSION_MARGIN = 0.5
"""N: the largest ``target_tension_margin`` measured (``docs/learning.md``); beyond it the
task has not been looked at."""


@dataclass(frozen=True)
class FormationGoalParams:
    """The target radii (``task.goal``): ``changes`` targets drawn from ``radius_range``,
    each held ``change_every`` s (the last one to the end of the episode)."""

    radius_range: Array  # m, [low, high]
    changes: int
    change_every: float  # s
    fine_error_scale: float | None  # m per unit of the goal's third entry; None: 0
    feasible_targets: bool  # raise targets the team cannot hold along the reference
    target_tension_margin: float  # N: how far inside its bounds the check keeps every tension

    @classmethod
    def parse(cls, spec: Mapping[str, Any], path: str = "task.goal") -> FormationGoalParams:
        keys = (
            "radius_range",
            "changes",
            "change_every",
            "fine_error_scale",
            "feasible_targets",
            "target_tension_margin",
        )
        check_keys(spec, keys, path)
        scale = spec.get("fine_error_scale")
        feasible = boolean(required(spec, "feasible_targets", path), f"{path}.feasible_targets")
        where = f"{path}.target_tension_margin"
        margin = number(required(spec, "target_tension_margin", path), where)
        if not 0.0 <= margin <= MAX_TARGET_TENSION_MARGIN:
            raise ConfigError(
                where,
                f"must be in [0, {MAX_TARGET_TENSION_MARGIN:g}] N (the range measured), "
                f"got {margin:g}",
            )
        if margin > 0.0 and not feasible:
            raise ConfigError(where, "needs feasible_targets: true (the check it narrows)")
        return cls(
            radius_range=read_vector(spec, "radius_range", 2, path, low=1e-3, ordered=True),
            changes=integer(required(spec, "changes", path), f"{path}.changes", 1),
            change_every=positive(required(spec, "change_every", path), f"{path}.change_every"),
            fine_error_scale=None if scale is None else positive(scale, f"{path}.fine_error_scale"),
            feasible_targets=feasible,
            target_tension_margin=margin,
        )


class FormationScene(BalanceScene):
    """``formation``: ``balance``'s trajectory with a schedule of target radii."""

    task = "formation"
    summary = (
        "follow a gentle trajectory and reach a commanded formation radius (mean horizontal "
        "drone distance from the payload) that jumps every 5 s."
    )
    cost_term = "formation"
    baseline_options = MappingProxyType(
        {
            # Eq. (30) with the closed-loop α = k (r − r_target); k = 4 1/s with the default
            # max_alpha 0.4 rad/s has the highest episode reward of k in {2, 4, 6, 8} and
            # max_alpha in {0.4, 0.7, 1.0} on the tuning seeds 10000–10009 (docs/learning.md).
            "shrink-bloom": {"radius_gain": 4.0},
            "radius-feedback": {},  # balance's goal
        }
    )

    def parse(self, reference: Mapping[str, Any], goal: Mapping[str, Any]) -> None:
        super().parse(reference, {})
        self.goal = FormationGoalParams.parse(goal)
        margin = self.goal.target_tension_margin
        half_range = 0.5 * (self.system.tension.t_max - self.system.tension.t_min)
        if margin >= half_range:
            raise ConfigError(
                "task.goal.target_tension_margin",
                f"must be below half the system's tension range, {half_range:g} N, got {margin:g}",
            )
        self.feasibility = (
            RadiusFeasibility(self.system, margin) if self.goal.feasible_targets else None
        )

    def draw_goal(self, rng: np.random.Generator) -> None:
        low, high = self.goal.radius_range
        self.targets = rng.uniform(low, high, self.goal.changes)

    def new_episode(self, rng: np.random.Generator) -> ReferenceSource:
        """``balance``'s draws (the targets among them), then the targets the team cannot
        hold along the reference raised (module docstring; no further draws)."""
        reference = super().new_episode(rng)
        if self.feasibility is not None:
            every = self.goal.change_every
            for k, target in enumerate(self.targets):
                times = np.linspace(k * every, (k + 1) * every, SAMPLES_PER_INTERVAL)
                radius = float(target)
                while radius < self.rest_radius and not self.feasibility.holds(
                    reference, radius, times
                ):
                    radius = min(radius + TARGET_STEP, self.rest_radius)
                self.targets[k] = radius
        return reference

    def target_radius(self, t: float) -> float:
        """The target of the current ``change_every`` interval."""
        index = min(int(t // self.goal.change_every), len(self.targets) - 1)
        return float(self.targets[index])

    def goal_vector(self, t: float, payload_pos: Array, drone_pos: Array) -> Array:
        """``balance``'s goal; the third entry is the scaled radius error when
        ``fine_error_scale`` is set."""
        goal = super().goal_vector(t, payload_pos, drone_pos)
        if self.goal.fine_error_scale is not None:
            goal[2] = goal[1] / self.goal.fine_error_scale
        return goal
