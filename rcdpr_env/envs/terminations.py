"""Why an episode ends early: the reasons, and the integer code the info carries.

The info dict holds only numbers and arrays (tensor-based clients such as TorchRL's
PettingZoo wrapper turn every entry into a tensor, which a string defeats), so a
reason travels as ``info["termination_code"]`` and :func:`termination_reason` names it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rcdpr_env.sim.ticks import TICK_REASONS

TERMINATION_REASONS = (
    *TICK_REASONS.values(),  # unstable, cable_slack, td_infeasible: checked after every tick
    "drone_collision",
    "wall_collision",
    "ground_contact",
    "payload_error",
)
"""Every reason, in the order of its code (1 for ``unstable`` ... 7; 0 means none)."""

REASON_DOCS = {
    "unstable": "the simulation blew up (non-finite or runaway state)",
    "cable_slack": "a measured tension below ``slack_tension`` for ``slack_time`` s",
    "td_infeasible": "the tension distribution infeasible for ``infeasible_time`` s",
    "drone_collision": "two drones closer than ``min_drone_distance`` (0: 2 drone radii)",
    "wall_collision": "a drone touches a wall of the window (``gap``)",
    "ground_contact": "a drone below its radius or the payload below 0.1 m",
    "payload_error": "payload position error > ``max_position_error`` or rotation error "
    "> ``max_rotation_error``",
}
"""When each reason ends an episode: the env card's termination table is built from
these (:mod:`rcdpr_env.envs.card`)."""


def termination_code(reason: str | None) -> int:
    """Integer code of a reason: 0 for none, else its place in the tuple plus 1."""
    return 0 if reason is None else TERMINATION_REASONS.index(reason) + 1


def termination_reason(info: Mapping[str, Any]) -> str:
    """The reason named by a step's ``info["termination_code"]``; ``""`` while running."""
    code = int(info["termination_code"])
    if not 0 <= code <= len(TERMINATION_REASONS):
        raise ValueError(f"termination_code must be in 0..{len(TERMINATION_REASONS)}, got {code}")
    return TERMINATION_REASONS[code - 1] if code else ""
