"""Helpers shared by the Gymnasium and PettingZoo env tests."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

TASKS = ("balance", "formation", "gap")

TERMINATION_REASONS = {
    "unstable",
    "cable_slack",
    "td_infeasible",
    "drone_collision",
    "wall_collision",
    "ground_contact",
    "payload_error",
}

SCALAR_INFO = ("payload_pos_err", "payload_rot_err", "formation_err")


def check_info(info: dict[str, Any], m: int, reward: float | None = None) -> None:
    """The documented info keys, shapes and types; reward terms sum to ``reward``."""
    assert info["tension_cmd"].shape == (m,)
    assert info["tension_meas"].shape == (m,)
    assert info["cable_dirs"].shape == (m, 3)
    for key in ("tension_cmd", "tension_meas", "cable_dirs"):
        assert np.isfinite(info[key]).all(), key
    assert isinstance(info["td_feasible"], bool)
    for key in SCALAR_INFO:
        assert isinstance(info[key], float), key
        assert math.isfinite(info[key]), key
    assert isinstance(info["reward_terms"], dict)
    reason = info["termination_reason"]
    assert reason is None or (isinstance(reason, str) and reason in TERMINATION_REASONS)
    if reward is not None:
        assert all(isinstance(v, float) for v in info["reward_terms"].values())
        assert math.isclose(math.fsum(info["reward_terms"].values()), reward, rel_tol=1e-12)


def assert_same(a: Any, b: Any, path: str = "") -> None:
    """Bit-for-bit equality of nested dicts / lists / arrays / scalars."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for key in a:
            assert_same(a[key], b[key], f"{path}.{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{k}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, path
        assert np.array_equal(a, b), path
    else:
        assert type(a) is type(b) and (a == b or (a != a and b != b)), f"{path}: {a!r} != {b!r}"


def action_sequence(m: int, steps: int, seed: int = 7) -> np.ndarray:
    """A fixed sequence of moderate random actions ``(steps, m, 2)`` in [-1, 1]."""
    return np.random.default_rng(seed).uniform(-0.5, 0.5, (steps, m, 2)).astype(np.float32)
