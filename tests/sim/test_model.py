"""The generated MuJoCo model: named elements, parameters from the config, refused geometry,
and measured tensions checked against force balance in the physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rcdpr_env.config import load_system_config
from rcdpr_env.core.control import DroneCommand
from rcdpr_env.core.geometry import quat_to_rotation
from rcdpr_env.sim.loop import ClosedLoop
from rcdpr_env.sim.model import GeometryError, build_model
from rcdpr_env.sim.references import HoldReference
from rcdpr_env.sim.simulator import Simulator
from rcdpr_env.sim.strategies import FixedInPayloadFrame


@pytest.fixture(scope="module")
def cfg():
    return load_system_config("paper_sim")


def test_every_element_is_named_and_parameters_come_from_the_config(cfg) -> None:
    """Bodies, tendons, sensors, actuators and the keyframe exist by name with config values."""
    model, index = build_model(cfg)
    m = cfg.num_drones
    for i in range(m):
        assert model.body(f"drone_{i}").mass[0] == pytest.approx(cfg.drone.mass)
        np.testing.assert_allclose(model.body(f"drone_{i}").inertia, cfg.drone.inertia)
        assert model.tendon_range[model.tendon(f"cable_{i}").id, 1] == cfg.cable_lengths[i]
        assert model.actuator(f"drone_{i}_thrust").ctrlrange[1] == cfg.drone.max_thrust
        model.sensor(f"cable_{i}_tension")
        np.testing.assert_allclose(model.site(f"attach_{i}").pos, cfg.attach_points[i])
    payload = model.body("payload")
    assert payload.mass[0] == pytest.approx(cfg.payload.mass)
    # MuJoCo stores principal moments and their frame; rebuild the full inertia about the COM.
    R = quat_to_rotation(payload.iquat)
    np.testing.assert_allclose(R @ np.diag(payload.inertia) @ R.T, cfg.payload.inertia, atol=1e-12)
    np.testing.assert_allclose(payload.ipos, cfg.payload.com)
    assert model.key("hover").qpos.shape == (7 * (m + 1),)
    assert model.opt.timestep == cfg.timing.physics_dt
    assert len(index.cables) == m


def test_keyframe_puts_each_drone_at_its_cable_length(cfg) -> None:
    """Drones start exactly ρ_i from their attachment, along n_i."""
    sim = Simulator(cfg)
    payload = sim.payload_state()
    gap = sim.drone_states().position - sim.attachment_points(payload)
    np.testing.assert_allclose(np.linalg.norm(gap, axis=1), cfg.cable_lengths, rtol=1e-12)
    np.testing.assert_allclose(gap / cfg.cable_lengths[:, None], cfg.cable_dirs, atol=1e-12)


@pytest.mark.parametrize("cable_model", ["slack", "rigid"])
def test_measured_tensions_balance_the_payload_weight(cfg, cable_model: str) -> None:
    """At rest under the closed loop, Σ t_i n_i = m_L g e3 and Σ b_i × t_i n_i = 0.

    The oracle is Newton–Euler on the payload with the *measured* tensions; 2 % of the
    weight covers the residual motion after 3 s of settling.
    """
    c = load_system_config("paper_sim", [f"cable_model={cable_model}"])
    loop = ClosedLoop(c, HoldReference(np.asarray(c.initial_position)), FixedInPayloadFrame())
    for _ in range(300):
        out = loop.tick()
    force = out.tension_meas @ out.cable_dirs
    weight = c.payload.mass * c.gravity
    np.testing.assert_allclose(force, [0.0, 0.0, weight], atol=0.02 * weight)
    b = loop.sim.attachment_points(out.payload) - out.payload.position
    torque = np.sum(np.cross(b, out.tension_meas[:, None] * out.cable_dirs), axis=0)
    np.testing.assert_allclose(torque, 0.0, atol=0.02 * weight * 0.2)


def test_random_controls_raise_no_mujoco_warning(cfg) -> None:
    """Menagerie-style: 500 steps with noisy controls stay finite and warning-free."""
    sim = Simulator(cfg)
    rng = np.random.default_rng(0)
    m = cfg.num_drones
    hover = cfg.drone.mass * cfg.gravity * 1.2
    for _ in range(50):
        sim.apply(DroneCommand(hover + rng.normal(0, 0.5, m), rng.normal(0, 0.01, (m, 3))))
        assert sim.step(10)
    assert all(w.number == 0 for w in sim.data.warning)


def _explicit(**team) -> dict:
    base = load_system_config("paper_sim")
    return {
        "payload": {"mass": 1.0, "box_size": list(base.payload.box_size)},
        "drone": {
            "mass": 1.0,
            "inertia": [0.01, 0.01, 0.02],
            "radius": 0.12,
            "max_thrust": 40.0,
            "max_torque": [2, 2, 1],
        },
        "tension": {"t_min": 0.1, "t_max": 10.0},
        "team": team,
        "task_dofs": ["x", "y", "z"],
    }


def test_cable_through_the_payload_is_refused() -> None:
    """A cable from a side attachment pointing back over the box crosses the box."""
    from rcdpr_env.config import system_config_from_dict

    points = [[0.2, 0.0, -0.05], [-0.2, 0.0, 0.1], [0.0, 0.155, 0.1], [0.0, -0.155, 0.1]]
    dirs = [[-0.9, 0.0, 0.2], [-0.5, 0, 0.8], [0, 0.5, 0.8], [0, -0.5, 0.8]]
    cfg = system_config_from_dict(
        _explicit(layout="explicit", attach_points=points, cable_dirs=dirs, cable_length=1.0)
    )
    with pytest.raises(GeometryError, match="cable 0 passes through the payload"):
        build_model(cfg)


def test_overlapping_drones_are_refused() -> None:
    """Short cables on a small ring put the drones closer than two radii."""
    cfg = load_system_config("paper_sim", ["team.cable_length=0.1", "team.attach_scale=0.2"])
    with pytest.raises(GeometryError, match=r"drones \d+ and \d+ overlap"):
        build_model(cfg)


def test_hover_outside_the_tension_bounds_is_refused() -> None:
    """8 cables cannot hold 1 kg below 0.5 N each: the hover tensions are infeasible."""
    cfg = load_system_config("paper_sim", ["tension.t_max=0.5"])
    with pytest.raises(GeometryError, match="hovering needs tensions outside"):
        ClosedLoop(cfg, HoldReference(np.asarray(cfg.initial_position)), FixedInPayloadFrame())


def test_blow_up_is_detected_not_propagated(cfg) -> None:
    """A NaN in the state makes ``is_stable`` false instead of propagating silently."""
    sim = Simulator(cfg)
    sim.data.qvel[0] = np.nan
    assert not sim.is_stable()
    sim.reset()
    sim.data.qvel[0] = 1e3
    assert not sim.is_stable()
    mujoco.mj_resetDataKeyframe(sim.model, sim.data, 0)
    assert sim.is_stable()
