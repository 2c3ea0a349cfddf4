"""``unknown_load``: ``balance``'s trajectories with a payload the controller does not know.

Every episode draws the payload's mass, centre of mass and inertia (``randomize`` in
``configs/tasks/unknown_load.yaml``: relative spreads of the mass and the inertia, metres
for the centre of mass); the controller plans with the nominal payload, as a team that
has not weighed its load would (the cable lengths it measures). What the agents observe
is what a real team measures: each drone its own cable's direction and commanded and
measured tension, the payload's pose, error and twist, and its neighbours' positions (what
they would broadcast); never the true parameters.

The task's controller setting (``system_overrides`` in its YAML) stiffens the payload's
attitude gains (256 and 32 on the rotation error, 4 and 2 times the paper's): with the
paper's gains an offset centre of mass tilted the payload within a second into a tension
distribution no later motion could save, a controller transient rather than a task for
internal motions. With them, what ends episodes is cable slack on the light side of the
load, for the whole episode: the resting team (eq. 29) keeps about two thirds of the
episodes, the shape oracle (a constant shape chosen knowing the payload) every study
episode (``docs/learning.md``, robust transport: the figures and why the ranges are what
they are).
"""

from __future__ import annotations

from types import MappingProxyType

from rcdpr_env.envs.scenes.balance import BalanceScene


class UnknownLoadScene(BalanceScene):
    """``balance``'s reference and goal; the payload is drawn per episode (``randomize``)."""

    task = "unknown_load"
    summary = (
        "``balance``'s trajectories with the payload's mass, centre of mass and inertia "
        "drawn per episode and unknown to the controller, which plans with the nominal "
        "payload; the agents observe only what a real team measures."
    )
    measured_randomize = MappingProxyType(
        {"payload_mass": 0.2, "payload_com": 0.065, "payload_inertia": 0.3}
    )
