"""Why an episode ends early: the reasons, and the integer code the info carries.

The info dict holds only numbers and arrays (tensor-based clients such as TorchRL's
PettingZoo wrapper turn every entry into a tensor, which a string defeats), so a
reason travels as ``info["termination_code"]`` and :func:`termination_reason` names it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

TERMINATION_REASONS = (
    "unstable",
    "cable_slack",
    "td_infeasible",
    "drone_collision",
    "wall_collision",
    "ground_contact",
    "payload_error",
)
"""Every reason, in the order of its code (1 for ``unstable`` ... 7; 0 means none)."""


def termination_code(reason: str | None) -> int:
    """Integer code of a reason: 0 for none, else its place in the tuple plus 1."""
    return 0 if reason is None else TERMINATION_REASONS.index(reason) + 1


def termination_reason(info: Mapping[str, Any]) -> str:
    """The reason named by a step's ``info["termination_code"]``; ``""`` while running."""
    code = int(info["termination_code"])
    if not 0 <= code <= len(TERMINATION_REASONS):
        raise ValueError(f"termination_code must be in 0..{len(TERMINATION_REASONS)}, got {code}")
    return TERMINATION_REASONS[code - 1] if code else ""
