"""``unknown_load``: ``balance``'s trajectories with a payload the controller does not know.

Every episode draws the payload's mass, centre of mass and inertia (``randomize`` in
``configs/tasks/unknown_load.yaml``: relative spreads of the mass and the inertia, metres
for the centre of mass); the controller plans with the nominal payload, as a team that
has not weighed its load would (the cable lengths it measures). What the agents observe
is what a real team measures: each drone its own cable's direction and commanded and
measured tension, the payload's pose, error and twist, and its neighbours' positions (what
they would broadcast); never the true parameters.

An offset centre of mass tilts the payload before the controller's feedback catches it
and, within a second or two of motion, makes the tension distribution infeasible for the
resting team (eq. 29). A shape chosen before that transient keeps the load (the shape
oracle keeps every study episode whole); one chosen after it, from the tensions and the
tilt, has so far not (``docs/learning.md``, robust transport: the figures and why the
ranges are what they are).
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
        {"payload_mass": 0.2, "payload_com": 0.0125, "payload_inertia": 0.3}
    )
