"""Tests of rcdpr_env.config: validation errors name their field, shipped YAMLs load, and the
ring/corners geometry, selection matrix, overrides and dict round trip behave as documented."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from rcdpr_env.config import (
    DOF_NAMES,
    GainsConfig,
    PayloadConfig,
    SystemConfig,
    TensionConfig,
    TimingConfig,
    config_dir,
    load_system_config,
    solid_box_inertia,
    system_config_from_dict,
    system_config_to_dict,
)
from rcdpr_env.validation import ConfigError

SHIPPED = ("paper_sim", "paper_experiment")


def raw(name: str = "paper_sim") -> dict[str, Any]:
    """A fresh copy of a shipped system's ``system:`` mapping, for mutation."""
    with (config_dir() / "systems" / f"{name}.yaml").open() as stream:
        return copy.deepcopy(yaml.safe_load(stream)["system"])


def explicit_team(points: list[list[float]], dirs: list[list[float]] | None = None) -> dict:
    team: dict[str, Any] = {"layout": "explicit", "attach_points": points, "cable_length": 1.0}
    if dirs is None:
        team["cable_angle_deg"] = 30.0
    else:
        team["cable_dirs"] = dirs
    return team


# Six points on the payload's top face (box 0.40 x 0.31 x 0.20): enough for the 6-DoF task.
TOP = [
    [0.2, 0.0, 0.1],
    [0.1, 0.15, 0.1],
    [-0.1, 0.15, 0.1],
    [-0.2, 0.0, 0.1],
    [-0.1, -0.15, 0.1],
    [0.1, -0.15, 0.1],
]
UP = [[0.3, 0.0, 1.0]] * 6

# (source, overrides, dotted field that the message must name)
INVALID: list[tuple[str, dict[str, Any], str]] = [
    ("paper_experiment", {"task_dofs": list(DOF_NAMES)}, "system.team.num_drones"),  # m < n
    ("paper_sim", {"tension.t_min": 10.0}, "system.tension.t_max"),  # t_min == t_max
    ("paper_sim", {"tension.t_min": 12.0}, "system.tension.t_max"),  # t_min > t_max
    ("paper_sim", {"tension.t_min": -0.1}, "system.tension.t_min"),
    ("paper_sim", {"payload.mass": 0.0}, "system.payload.mass"),
    ("paper_sim", {"payload.mass": -1.0}, "system.payload.mass"),
    ("paper_sim", {"drone.mass": 0}, "system.drone.mass"),
    ("paper_sim", {"team.cable_length": 0.0}, "system.team.cable_length[0]"),
    ("paper_sim", {"team.cable_length": [1, 1, 1, -1, 1, 1, 1, 1]}, "system.team.cable_length[3]"),
    ("paper_sim", {"drone.inertia": [0.01, 0.0, 0.02]}, "system.drone.inertia"),
    (
        "paper_sim",
        {"payload.inertia": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, -0.01]]},
        "system.payload.inertia",
    ),
    (
        "paper_sim",
        {"payload.inertia": [[0.01, 1e-3, 0], [0, 0.01, 0], [0, 0, 0.02]]},
        "system.payload.inertia",
    ),  # not symmetric
    (
        "paper_sim",
        {"payload.inertia": [[0.01, 0.02, 0], [0.02, 0.01, 0], [0, 0, 0.02]]},
        "system.payload.inertia",
    ),  # positive diagonal, but not positive definite
    (
        "paper_sim",
        {"payload.inertia": np.diag([0.01, 0.01, 0.03]).tolist()},
        "system.payload.inertia",
    ),  # I1 + I2 < I3
    ("paper_sim", {"team": explicit_team([*TOP[:5], TOP[0]])}, "system.team.attach_points[5]"),
    (
        "paper_sim",
        {"team": explicit_team([*TOP[:5], [0.0, 0.0, 0.2]])},
        "system.team.attach_points[5]",
    ),  # above the box
    (
        "paper_sim",
        {"team": explicit_team(TOP, [*UP[:5], [0.0, 0.0, 0.0]])},
        "system.team.cable_dirs[5]",
    ),
    (
        "paper_sim",
        {"team": explicit_team(TOP, [*UP[:2], [0.5, 0.0, -0.5], *UP[3:]])},
        "system.team.cable_dirs[2]",
    ),  # downward
    (
        "paper_sim",
        {"team": explicit_team(TOP, [*UP[:2], [0.5, 0.0, 0.0], *UP[3:]])},
        "system.team.cable_dirs[2]",
    ),  # horizontal
    (
        "paper_sim",
        {"team": explicit_team(TOP, [*UP[:2], [float("nan"), 0, 1], *UP[3:]])},
        "system.team.cable_dirs",
    ),
    ("paper_sim", {"drone_controller": "pid"}, "system.drone_controller"),
    ("paper_sim", {"cable_model": "elastic"}, "system.cable_model"),
    ("paper_sim", {"timing.integrator": "euler"}, "system.timing.integrator"),
    ("paper_sim", {"team.layout": "grid"}, "system.team.layout"),
    ("paper_sim", {"drone_yaw": "free"}, "system.drone_yaw"),
    ("paper_sim", {"task_dofs": ["x", "surge"]}, "system.task_dofs[1]"),
    ("paper_sim", {"task_dofs": ["x", "x"]}, "system.task_dofs"),
    ("paper_sim", {"task_dofs": ["y", "x"]}, "system.task_dofs"),  # not canonical order
    ("paper_sim", {"task_dofs": []}, "system.task_dofs"),
    ("paper_sim", {"timing.control_dt": 0.0105}, "system.timing.control_dt"),
    ("paper_sim", {"timing.control_dt": 0.0005}, "system.timing.control_dt"),  # < physics_dt
    (
        "paper_sim",
        {"timing.physics_dt": 0.02, "timing.control_dt": 0.04},  # above the studied 10 ms
        "system.timing.physics_dt",
    ),
    ("paper_sim", {"timing.physics_dt": 0.0}, "system.timing.physics_dt"),
    ("paper_sim", {"payload.box_size": [0.4, 0.31]}, "system.payload.box_size"),
    ("paper_sim", {"drone.max_torque": [1.0, 1.0, 1.0, 1.0]}, "system.drone.max_torque"),
    ("paper_sim", {"team.cable_length": [1.0] * 7}, "system.team.cable_length"),
    ("paper_sim", {"gains.payload_kp": [1.0, 2.0]}, "system.gains.payload_kp"),
    ("paper_sim", {"gains.payload_kd": {"pos": 1.0}}, "system.gains.payload_kd.rot"),
    ("paper_sim", {"gains.drone_kp": -25.0}, "system.gains.drone_kp"),
    ("paper_sim", {"payload.com": [0.0, 0.0, 0.2]}, "system.payload.com"),
    ("paper_sim", {"drone.max_thrust": 9.0}, "system.drone.max_thrust"),  # < 1 kg * 9.81
    ("paper_sim", {"team.layout": "corners"}, "system.team.num_drones"),  # m = 8
    ("paper_sim", {"team.num_drones": 2.5}, "system.team.num_drones"),
    ("paper_sim", {"team.attach_scale": 1.5}, "system.team.attach_scale"),
    ("paper_sim", {"team.cable_angle_deg": 85.0}, "system.team.cable_angle_deg"),
    ("paper_sim", {"team.cable_angle_deg": -1.0}, "system.team.cable_angle_deg"),
    ("paper_sim", {"team.attach_points": TOP}, "system.team.attach_points"),  # ring layout
    ("paper_sim", {"gravity": 0.0}, "system.gravity"),
    ("paper_sim", {"td_relax_weight": -1.0}, "system.td_relax_weight"),
    ("paper_sim", {"initial_position": [0.0, 1.0]}, "system.initial_position"),
    ("paper_sim", {"payload.mass": "heavy"}, "system.payload.mass"),
    ("paper_sim", {"payload.mass": True}, "system.payload.mass"),
    ("paper_sim", {"drone.radius": float("inf")}, "system.drone.radius"),
]


@pytest.mark.parametrize(
    ("source", "overrides", "path"),
    INVALID,
    ids=[f"{p}-{i}" for i, (_, _, p) in enumerate(INVALID)],
)
def test_invalid_value_names_its_field(source: str, overrides: dict[str, Any], path: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(path)) as info:
        load_system_config(source, overrides)
    assert info.value.path == path


@pytest.mark.parametrize(
    ("mutate", "path"),
    [
        (lambda d: d.update(colour="red"), "system.colour"),
        (lambda d: d["payload"].update(colour="red"), "system.payload.colour"),
        (lambda d: d["team"].update(spacing=1.0), "system.team.spacing"),
        (lambda d: d["gains"].update(kp=1.0), "system.gains.kp"),
        (lambda d: d["timing"].update(dt=0.001), "system.timing.dt"),
    ],
)
def test_unknown_key_is_named_with_allowed_keys(mutate: Any, path: str) -> None:
    data = raw()
    mutate(data)
    with pytest.raises(ConfigError, match=re.escape(path)) as info:
        system_config_from_dict(data)
    assert "allowed keys" in str(info.value)


def test_unknown_key_lists_allowed_keys() -> None:
    data = raw()
    data["tension"]["t_mean"] = 1.0
    with pytest.raises(ConfigError, match=r"allowed keys: solver, t_max, t_min"):
        system_config_from_dict(data)


@pytest.mark.parametrize(
    ("drop", "path"),
    [
        ("payload", "system.payload"),
        ("team", "system.team"),
    ],
)
def test_missing_required_section(drop: str, path: str) -> None:
    data = raw()
    del data[drop]
    with pytest.raises(ConfigError, match=re.escape(path)):
        system_config_from_dict(data)


def test_missing_required_key() -> None:
    data = raw()
    del data["drone"]["max_thrust"]
    with pytest.raises(ConfigError, match=re.escape("system.drone.max_thrust")):
        system_config_from_dict(data)


@pytest.mark.parametrize(
    ("overrides", "path"),
    [
        (["payload.colour=red"], "system.payload.colour"),
        ({"nosuch": 1}, "system.nosuch"),
        (["team.cable_length.first=1"], "system.team.cable_length"),
        (["payload.mass"], "system"),  # no '='
    ],
)
def test_bad_override_is_an_error(overrides: Any, path: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(path)):
        load_system_config("paper_sim", overrides)


def test_direct_construction_validates_and_replace_revalidates() -> None:
    with pytest.raises(ConfigError, match=re.escape("system.tension.t_max")):
        TensionConfig(t_min=1.0, t_max=0.5)
    timing = TimingConfig()
    with pytest.raises(ConfigError, match=re.escape("system.timing.control_dt")):
        dataclasses.replace(timing, control_dt=0.0123)
    cfg = load_system_config("paper_sim")
    with pytest.raises(ConfigError, match=re.escape("system.team.num_drones")):
        dataclasses.replace(
            cfg,
            attach_points=cfg.attach_points[:4],
            cable_lengths=np.ones(4),
            cable_dirs=cfg.cable_dirs[:4],
        )
    assert dataclasses.replace(cfg, task_dofs=("x", "y", "z")).num_task_dofs == 3


def test_config_error_is_a_value_error_and_pickles() -> None:
    error = ConfigError("system.tension.t_max", "must be > t_min = 0.1, got 0.05")
    assert isinstance(error, ValueError)
    clone = pickle.loads(pickle.dumps(error))
    assert str(clone) == "system.tension.t_max: must be > t_min = 0.1, got 0.05"
    assert clone.path == error.path


def test_enum_message_lists_the_allowed_set() -> None:
    with pytest.raises(ConfigError, match=re.escape("{'geometric', 'near_hover'}")):
        load_system_config("paper_sim", {"drone_controller": "pid"})


# ----------------------------------------------------------------------------- valid configs


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_configs_load(name: str) -> None:
    cfg = load_system_config(name)
    assert isinstance(cfg, SystemConfig)
    assert cfg == load_system_config(config_dir() / "systems" / f"{name}.yaml")


def test_paper_sim_values() -> None:
    cfg = load_system_config("paper_sim")
    assert (cfg.num_drones, cfg.num_task_dofs) == (8, 6)
    assert cfg.task_dofs == DOF_NAMES
    assert cfg.payload.mass == 1.0 and cfg.drone.mass == 1.0
    np.testing.assert_array_equal(cfg.payload.box_size, [0.40, 0.31, 0.20])
    np.testing.assert_array_equal(cfg.cable_lengths, np.ones(8))
    assert (cfg.tension.t_min, cfg.tension.t_max, cfg.tension.t_mid) == (0.1, 10.0, 5.05)
    assert (cfg.timing.physics_dt, cfg.timing.control_dt, cfg.timing.substeps) == (0.001, 0.01, 10)
    assert cfg.drone_controller == "geometric" and cfg.cable_model == "slack"
    assert cfg.drone_radius == cfg.drone.radius == 0.12


def test_paper_experiment_values() -> None:
    cfg = load_system_config("paper_experiment")
    assert (cfg.num_drones, cfg.task_dofs) == (4, ("x", "y"))
    assert (cfg.payload.mass, cfg.drone.mass, cfg.drone.max_thrust) == (0.5, 0.5, 20.0)
    assert (cfg.tension.t_min, cfg.tension.t_max) == (0.1, 5.0)
    assert (cfg.timing.control_dt, cfg.timing.substeps) == (0.05, 50)
    half = np.array([0.20, 0.155, 0.10])
    corners = half * np.array([[1, 1, 1], [-1, 1, 1], [-1, -1, 1], [1, -1, 1]])
    np.testing.assert_allclose(cfg.attach_points, corners, atol=1e-15)
    # twist 0: each cable leans radially outward through its corner, 45 deg from vertical
    np.testing.assert_allclose(
        cfg.cable_dirs[0],
        [
            math.cos(math.atan2(0.155, 0.2)) * 0.5**0.5,
            math.sin(math.atan2(0.155, 0.2)) * 0.5**0.5,
            0.5**0.5,
        ],
    )


def test_ring_layout_geometry() -> None:
    cfg = load_system_config("paper_sim", ["team.attach_scale=0.5"])
    a, b, c = 0.5 * 0.40 / 2, 0.5 * 0.31 / 2, 0.20 / 2
    twist = math.radians(10.0)
    for k in (0, 3):  # k = 3: theta = 135 deg, odd index so the twist is negative
        theta = 2 * math.pi * k / 8
        point = np.array([a * math.cos(theta), b * math.sin(theta), c])
        np.testing.assert_allclose(cfg.attach_points[k], point, atol=1e-15)
        azimuth = math.atan2(point[1], point[0]) + (twist if k % 2 == 0 else -twist)
        assert math.atan2(cfg.cable_dirs[k, 1], cfg.cable_dirs[k, 0]) == pytest.approx(azimuth)
    np.testing.assert_allclose(np.linalg.norm(cfg.cable_dirs, axis=1), 1.0, atol=1e-15)
    polar = np.degrees(np.arccos(cfg.cable_dirs[:, 2]))
    np.testing.assert_allclose(polar, 60.0, atol=1e-12)
    assert np.all(cfg.attach_points[:, 2] == c)  # all on the top face


def test_explicit_layout_normalises_dirs_and_derives_missing_ones() -> None:
    cfg = load_system_config("paper_sim", {"team": explicit_team(TOP, UP)})
    np.testing.assert_allclose(cfg.cable_dirs, np.array(UP) / np.linalg.norm(UP[0]))
    derived = load_system_config("paper_sim", {"team": explicit_team(TOP)})
    np.testing.assert_allclose(np.degrees(np.arccos(derived.cable_dirs[:, 2])), 30.0)
    assert derived.num_drones == 6


def test_selection_matrix() -> None:
    full = load_system_config("paper_sim").selection
    np.testing.assert_array_equal(full, np.eye(6))
    cfg = load_system_config("paper_sim", {"task_dofs": ["y", "z", "yaw"]})
    assert cfg.selection.shape == (3, 6)
    np.testing.assert_array_equal(cfg.selection, np.eye(6)[[1, 2, 5]])
    planar = load_system_config("paper_experiment").selection
    np.testing.assert_array_equal(planar, [[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0]])


def test_overrides_as_strings_and_mapping() -> None:
    cfg = load_system_config(
        "paper_sim",
        [
            "tension.t_max=12",
            "system.timing.physics_dt=5e-4",
            "task_dofs=[x, y, z]",
            "drone_controller=near_hover",
        ],
    )
    assert cfg.tension.t_max == 12.0
    assert cfg.timing.physics_dt == 5e-4 and cfg.timing.substeps == 20
    assert cfg.task_dofs == ("x", "y", "z")
    assert cfg.drone_controller == "near_hover"
    cfg = load_system_config("paper_sim", {"payload.mass": 2.0, "team.cable_length": 1.5})
    assert cfg.payload.mass == 2.0
    np.testing.assert_array_equal(cfg.cable_lengths, np.full(8, 1.5))
    # the default inertia follows the overridden mass
    np.testing.assert_allclose(cfg.payload.inertia, solid_box_inertia(2.0, [0.40, 0.31, 0.20]))


def test_override_creates_an_absent_optional_section() -> None:
    data = raw()
    del data["gains"]
    cfg = load_system_config(data, {"gains.payload_kp": {"pos": 4.0, "rot": 9.0}})
    np.testing.assert_array_equal(cfg.gains.payload_kp, [4, 4, 4, 9, 9, 9])
    np.testing.assert_array_equal(cfg.gains.payload_kd, np.full(6, 8.0))
    assert "gains" not in data  # the caller's dict is not modified


def test_gain_forms_expand_to_six() -> None:
    assert GainsConfig(payload_kp=3.0).payload_kp.tolist() == [3.0] * 6
    listed = GainsConfig(payload_kd=[1, 2, 3, 4, 5, 6]).payload_kd
    assert listed.tolist() == [1, 2, 3, 4, 5, 6]
    defaults = GainsConfig()
    assert (defaults.drone_kp, defaults.drone_kd, defaults.att_kR, defaults.att_kOmega) == (
        25.0,
        10.0,
        2.0,
        0.25,
    )
    assert (defaults.hover_kp, defaults.hover_kd) == (100.0, 20.0)


def test_optional_sections_and_keys_take_defaults() -> None:
    data = raw()
    for key in (
        "gains",
        "timing",
        "drone_controller",
        "cable_model",
        "gravity",
        "initial_position",
        "td_relax_weight",
        "drone_yaw",
    ):
        del data[key]
    cfg = system_config_from_dict({"system": data})
    assert cfg.gains == GainsConfig() and cfg.timing == TimingConfig()
    assert cfg.timing.integrator == "implicitfast"
    assert (cfg.gravity, cfg.td_relax_weight, cfg.drone_yaw) == (9.81, 1e4, "fixed")
    np.testing.assert_array_equal(cfg.initial_position, [0.0, 0.0, 1.0])


@pytest.mark.parametrize("name", ["paper_sim", "paper_experiment"])
def test_to_dict_round_trips_through_yaml(name: str) -> None:
    cfg = load_system_config(name, {"payload.com": [0.01, -0.02, 0.0]})
    text = yaml.safe_dump(system_config_to_dict(cfg))
    again = load_system_config(yaml.safe_load(text))
    for f in dataclasses.fields(SystemConfig):
        value, other = getattr(cfg, f.name), getattr(again, f.name)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(value, other)
        else:
            assert value == other, f.name
    assert again == cfg


def test_load_from_file_path(tmp_path: Path) -> None:
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(raw("paper_experiment")))  # without the system: key
    assert load_system_config(path) == load_system_config("paper_experiment")
    assert load_system_config(str(path)) == load_system_config("paper_experiment")


def test_unknown_bare_name_lists_shipped_configs() -> None:
    with pytest.raises(ConfigError, match="paper_experiment, paper_sim"):
        load_system_config("paper_simulation")


def test_arrays_are_read_only_float64_copies() -> None:
    box = np.array([0.4, 0.31, 0.2])
    payload = PayloadConfig(mass=1.0, box_size=box, inertia=solid_box_inertia(1.0, box))
    box[0] = 9.0  # the caller's array stays writeable and is not shared
    assert payload.box_size[0] == 0.4
    cfg = load_system_config("paper_sim")
    arrays = [
        cfg.attach_points,
        cfg.cable_lengths,
        cfg.cable_dirs,
        cfg.initial_position,
        cfg.selection,
        cfg.payload.box_size,
        cfg.payload.com,
        cfg.payload.inertia,
        cfg.drone.inertia,
        cfg.drone.max_torque,
        cfg.gains.payload_kp,
        cfg.gains.payload_kd,
    ]
    for array in arrays:
        assert array.dtype == np.float64
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.gravity = 1.0  # type: ignore[misc]


def test_default_inertia_is_the_solid_box() -> None:
    cfg = load_system_config("paper_sim")
    m, (a, b, c) = 1.0, (0.40, 0.31, 0.20)
    expected = np.diag([m / 12 * (b**2 + c**2), m / 12 * (a**2 + c**2), m / 12 * (a**2 + b**2)])
    np.testing.assert_allclose(cfg.payload.inertia, expected, rtol=1e-15)


def test_explicit_inertia_is_kept() -> None:
    inertia = [[0.02, 0.001, 0.0], [0.001, 0.03, 0.0], [0.0, 0.0, 0.04]]
    cfg = load_system_config("paper_sim", {"payload.inertia": inertia})
    np.testing.assert_array_equal(cfg.payload.inertia, inertia)


@given(
    mass=st.floats(min_value=1e-3, max_value=1e3),
    box=st.tuples(*[st.floats(min_value=1e-3, max_value=10.0)] * 3),
)
def test_solid_box_inertia_is_always_valid(mass: float, box: tuple[float, float, float]) -> None:
    payload = PayloadConfig(mass=mass, box_size=box, inertia=solid_box_inertia(mass, box))
    moments = np.linalg.eigvalsh(payload.inertia)
    assert np.all(moments > 0)
    assert moments[0] + moments[1] >= moments[2] * (1 - 1e-12)


def test_unknown_tension_solver_names_field_and_choices() -> None:
    data = raw()
    data["tension"]["solver"] = "cvxpy"
    with pytest.raises(ConfigError, match=r"system\.tension\.solver.*'osqp', 'dual_newton'"):
        system_config_from_dict(data)


def test_backend_defaults_to_numba_and_is_a_validated_choice(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("RCDPR_BACKEND", raising=False)  # make test also runs with numpy
    assert system_config_from_dict(raw()).backend == "numba"
    data = raw()
    data["backend"] = "numpy"
    assert system_config_from_dict(data).backend == "numpy"
    data["backend"] = "jax"
    with pytest.raises(ConfigError, match=r"system\.backend.*'numpy', 'numba'.*'jax'"):
        system_config_from_dict(data)


def test_backend_default_comes_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """``$RCDPR_BACKEND`` sets the backend of configs that leave it out (how the suite runs
    on both backends); an explicit ``system.backend`` wins; a bad value names the variable."""
    monkeypatch.delenv("RCDPR_BACKEND", raising=False)
    assert load_system_config("paper_sim").backend == "numba"
    monkeypatch.setenv("RCDPR_BACKEND", "numpy")
    assert load_system_config("paper_sim").backend == "numpy"
    assert load_system_config("paper_sim", ["backend=numba"]).backend == "numba"
    monkeypatch.setenv("RCDPR_BACKEND", "fortran")
    with pytest.raises(ConfigError, match=r"RCDPR_BACKEND.*'fortran'"):
        load_system_config("paper_sim")
