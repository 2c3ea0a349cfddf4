"""Helpers shared by the Gymnasium and PettingZoo env tests."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rcdpr_env.envs.rewards import TERMS, info_key, terms_from_info
from rcdpr_env.envs.terminations import TERMINATION_REASONS as REASONS
from rcdpr_env.envs.terminations import termination_reason

TASKS = ("balance", "formation", "gap")

TERMINATION_REASONS = set(REASONS)  # the env card lists the same (test_gym_env)

SCALAR_INFO = ("payload_pos_err", "payload_rot_err", "formation_err", "formation_radius", "time")

INFO_KEYS = {
    "tension_cmd",
    "tension_meas",
    "tension_no_td",
    "tension_max",
    "td_feasible",
    "cable_dirs",
    *SCALAR_INFO,
    "agent_rewards",
    "termination_code",
    *(info_key(name) for name in TERMS),
}
"""The same keys at reset and at every step (tensor-based clients need a fixed layout)."""


def check_info(info: dict[str, Any], m: int, reward: float | None = None) -> None:
    """The documented info keys, shapes and types; reward terms sum to ``reward``.

    Every entry is a number, a bool or a fixed-shape float array (never ``None``, a
    string or a nested container): what ``torch.as_tensor`` takes.
    """
    assert set(info) - {"agent_index"} == INFO_KEYS, set(info) ^ INFO_KEYS
    assert info["tension_no_td"].shape == (m,) and info["agent_rewards"].shape == (m,)
    assert info["tension_cmd"].shape == (m,) and info["tension_max"].shape == (m,)
    assert info["tension_meas"].shape == (m,)
    assert info["cable_dirs"].shape == (m, 3)
    for key in ("tension_cmd", "tension_meas", "cable_dirs"):
        assert np.isfinite(info[key]).all(), key
    assert isinstance(info["td_feasible"], bool)
    for key in SCALAR_INFO:
        assert isinstance(info[key], float), key
        assert math.isfinite(info[key]), key
    for name in TERMS:
        assert isinstance(info[info_key(name)], float), name
    code = info["termination_code"]
    assert isinstance(code, int) and 0 <= code <= len(REASONS)
    reason = termination_reason(info)
    assert reason == (REASONS[code - 1] if code else "")
    if reward is not None:
        assert math.isclose(math.fsum(terms_from_info(info).values()), reward, rel_tol=1e-12)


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
