"""The static radius check of ``formation``'s goal generator against a linear programme.

``RadiusFeasibility.holds`` says whether the bounded tension distribution is feasible with
every tension ``tension_margin`` inside its bounds. The oracle is scipy's LP for the
largest such margin, ``max s`` subject to ``S J_Rᵀ t = S w`` and ``t_min + s <= t <=
t_max − s``: the check must hold exactly when that margin reaches the one asked for. The
cable directions are written out from the check's documented geometry (a uniform shrink of
every polar angle) and, for a level payload at rest and accelerated, the wrench from
Newton's law: the force ``M (a + g e_z)`` through the centre of mass.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.optimize import linprog

from rcdpr_env.config import SystemConfig, load_system_config
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.scenes.feasibility import RadiusFeasibility
from rcdpr_env.sim.references import PayloadReference
from rcdpr_env.validation import ConfigError

SYSTEM = load_system_config("paper_sim")
NARROW = load_system_config("paper_sim", ["tension.t_max=3.0", "payload.com=[0.005, -0.003, 0]"])
"""A tension range the upper bound can bind in, and a centre of mass off the axis."""
BORDERLINE = 1e-4  # N: margins this close to the one asked are left to round-off


class Accelerating:
    """The payload level at the origin, at rest, accelerated by ``linear`` (m/s²)."""

    def __init__(self, linear: np.ndarray) -> None:
        self.acceleration = np.concatenate([linear, np.zeros(3)])

    def sample(self, t: float) -> PayloadReference:
        return PayloadReference(np.zeros(3), np.eye(3), np.zeros(6), self.acceleration)


def _largest_margin(
    system: SystemConfig, directions: np.ndarray, wrench: np.ndarray, upper: bool = True
) -> float:
    """The LP's largest tension margin for cables along ``directions`` (payload level);
    with ``upper`` False the margin is asked of the lower bound alone."""
    attach = np.asarray(system.attach_points, dtype=float)
    columns = np.concatenate([directions, np.cross(attach, directions)], axis=1).T  # 6 × m
    selection = np.asarray(system.selection, dtype=float)
    m = directions.shape[0]
    t_min, t_max = system.tension.t_min, system.tension.t_max
    # variables [t_1..t_m, s]: maximise s
    cost = np.zeros(m + 1)
    cost[-1] = -1.0
    a_eq = np.hstack([selection @ columns, np.zeros((selection.shape[0], 1))])
    a_ub = np.vstack(
        [
            np.hstack([-np.eye(m), np.ones((m, 1))]),
            np.hstack([np.eye(m), np.full((m, 1), 1.0 if upper else 0.0)]),
        ]
    )
    b_ub = np.concatenate([np.full(m, -t_min), np.full(m, t_max)])
    lp = linprog(
        cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=selection @ wrench,
        bounds=[(None, None)] * m + [(None, 0.5 * (t_max - t_min))], method="highs",
    )  # fmt: skip
    return float(lp.x[-1]) if lp.status == 0 else -np.inf


def _shrunk_directions(system: SystemConfig, shrink: float) -> np.ndarray:
    """Every cable's polar angle from the payload's z axis moved by ``shrink`` (rad)."""
    rest = np.asarray(system.cable_dirs, dtype=float)
    polar = np.arccos(np.clip(rest[:, 2], -1.0, 1.0)) + shrink
    azimuth = np.arctan2(rest[:, 1], rest[:, 0])
    return np.stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)], 1
    )


ACCELERATIONS = ([0.0, 0.0, 0.0], [1.5, 0.0, 0.0], [0.0, 3.0, 0.0], [2.0, -2.0, 1.0], [0, 0, 6.0])
"""m/s²: at rest, sideways (the lower bounds bind), upwards (the upper ones)."""


@pytest.mark.parametrize("system", [SYSTEM, NARROW], ids=["paper_sim", "narrow_offset_com"])
def test_the_check_holds_exactly_when_the_lp_margin_reaches_the_one_asked(
    system: SystemConfig,
) -> None:
    com = np.asarray(system.payload.com, dtype=float)
    outcomes, upper_decides = set(), False
    for linear in ACCELERATIONS:
        force = system.payload.mass * (np.asarray(linear) + np.array([0.0, 0.0, system.gravity]))
        wrench = np.concatenate([force, np.cross(com, force)])
        for margin in (0.0, 0.3, 1.0):
            check = RadiusFeasibility(system, margin)
            for radius in np.linspace(0.2, 1.04, 22):
                directions = _shrunk_directions(system, check.shrink_for(radius))
                largest = _largest_margin(system, directions, wrench)
                if abs(largest - margin) < BORDERLINE:
                    continue
                holds = check.holds(Accelerating(np.asarray(linear)), float(radius), np.zeros(1))
                assert holds == (largest >= margin), (linear, margin, radius, largest)
                outcomes.add(holds)
                lower_only = _largest_margin(system, directions, wrench, upper=False)
                upper_decides |= lower_only >= margin + BORDERLINE and not holds
    assert outcomes == {True, False}  # the grid reaches both sides of the edge
    if system is NARROW:
        assert upper_decides  # some verdict turns on the margin below the upper bound


def test_the_margin_narrows_the_check() -> None:
    """A margin only removes radii: what holds with it holds without it, never the reverse."""
    reference = TransportCore("formation").scene.new_episode(np.random.default_rng(20000))
    times = np.linspace(0.0, 5.0, 6)
    plain, narrow = RadiusFeasibility(SYSTEM, 0.0), RadiusFeasibility(SYSTEM, 0.3)
    verdicts = [
        (plain.holds(reference, r, times), narrow.holds(reference, r, times))
        for r in np.linspace(0.3, 1.0, 15)
    ]
    assert all(p or not n for p, n in verdicts)
    assert any(p and not n for p, n in verdicts)  # some radius needs the margin's room


def test_targets_are_raised_from_the_same_draws_until_they_pass_with_the_margin() -> None:
    seed = 20000  # a diagnosis seed whose targets the margin raises (docs/learning.md)
    targets = {}
    for margin in (0.0, 0.3):
        core = TransportCore("formation", goal={"target_tension_margin": margin})
        core.reset(np.random.default_rng(seed))
        scene = core.scene
        targets[margin] = scene.targets.copy()
        every = scene.goal.change_every
        for k, radius in enumerate(scene.targets):
            times = np.linspace(k * every, (k + 1) * every, 21)
            at_rest = radius >= scene.rest_radius
            assert at_rest or scene.feasibility.holds(core.loop.reference, radius, times)
    drawn = TransportCore("formation", goal={"feasible_targets": False})
    drawn.reset(np.random.default_rng(seed))
    assert np.all(drawn.scene.targets <= targets[0.0] + 1e-12)
    assert np.all(targets[0.0] <= targets[0.3] + 1e-12)
    assert np.any(targets[0.0] < targets[0.3])


@pytest.mark.parametrize(
    ("goal", "message"),
    [
        ({"target_tension_margin": 0.6}, r"must be in \[0, 0.5\] N \(the range measured\)"),
        (
            {"target_tension_margin": -0.1},
            r"must be in \[0, 0.5\] N \(the range measured\), got -0.1",
        ),
        ({"target_tension_margin": "big"}, "must be a number"),
        (
            {"target_tension_margin": 0.2, "feasible_targets": False},
            "needs feasible_targets: true",
        ),
    ],
)
def test_a_bad_margin_names_its_field_and_range(goal: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match="task.goal.target_tension_margin: " + message):
        TransportCore("formation", goal=goal)


def test_a_margin_beyond_half_a_narrowed_tension_range_names_its_field() -> None:
    with pytest.raises(ConfigError, match=r"target_tension_margin: must be below half .* 0.4 N"):
        TransportCore(
            "formation",
            goal={"target_tension_margin": 0.5},
            system_overrides=["tension.t_max=0.9"],
        )


def test_the_check_refuses_a_margin_that_leaves_no_tension_range() -> None:
    half = 0.5 * (SYSTEM.tension.t_max - SYSTEM.tension.t_min)
    with pytest.raises(ValueError, match=r"tension_margin must be in \[0, 4.95\) N"):
        RadiusFeasibility(SYSTEM, half)
