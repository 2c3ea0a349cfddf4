"""MuJoCo model of the team, generated with ``MjSpec`` from the same config the controller reads.

Elements (all named, Menagerie style):

* body ``payload`` (free joint ``payload_root``, geom ``payload_box``, sites ``attach_i``);
* bodies ``drone_i`` (free joints ``drone_i_root``, site ``drone_i_anchor`` at the centre of
  mass, where thrust and body torques act);
* tendons ``cable_i`` from ``drone_i_anchor`` to ``attach_i``: ``limited`` with range
  ``[0, ρ_i]`` by default, so a cable can go slack and cannot push; with
  ``cable_model: rigid`` an equality ``cable_i_rigid`` holds the length (the paper's links);
* actuators ``drone_i_thrust`` (body z force) and ``drone_i_torque_{x,y,z}``;
* sensors ``cable_i_tension`` (``tendonlimitfrc``; slack model only) and the payload pose;
* keyframe ``hover``: payload at ``initial_position``, drones on their cables, level.

:func:`check_geometry` refuses configurations that cannot work before any physics runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from rcdpr_env.config import SystemConfig
from rcdpr_env.core.geometry import Array

CABLE_SOLREF = (0.004, 1.0)
"""Limit stiffness of the cables: about 0.02 mm stretch under load (docs/model.md §7)."""


class GeometryError(ValueError):
    """A configuration whose geometry cannot work (cable through payload, overlap, ...)."""


@dataclass(frozen=True)
class ModelIndex:
    """Addresses of the named elements, resolved once so the hot path reads arrays directly."""

    payload_body: int
    payload_qpos: int
    payload_qvel: int
    drone_bodies: Array  # (m,) int
    drone_qpos: Array  # (m,) int
    drone_qvel: Array  # (m,) int
    cables: Array  # (m,) tendon ids
    cable_equalities: Array  # (m,) equality ids (rigid model) or empty
    thrust_actuators: Array  # (m,)
    torque_actuators: Array  # (m, 3)
    tension_sensors: Array  # (m,) sensordata addresses (slack model) or empty


def anchor_positions(cfg: SystemConfig) -> Array:
    """World positions of the drones at the keyframe: ``p + b_i + ρ_i n_i`` with ``R = I``."""
    return cfg.initial_position + cfg.attach_points + cfg.cable_lengths[:, None] * cfg.cable_dirs


def check_geometry(cfg: SystemConfig) -> None:
    """Raise :class:`GeometryError` for a cable through the payload or drones that overlap.

    Hover feasibility of the tensions is checked by the closed loop, which owns
    the tension solver (``rcdpr_env.sim.loop``).
    """
    half = np.asarray(cfg.payload.box_size) / 2.0
    s = np.linspace(1e-3, 1.0, 200)[:, None, None]
    points = cfg.attach_points + s * cfg.cable_lengths[:, None] * cfg.cable_dirs  # (200, m, 3)
    inside = np.all(np.abs(points) < half - 1e-9, axis=-1)
    if inside.any():
        cable = int(np.nonzero(inside.any(axis=0))[0][0])
        raise GeometryError(f"system.team: cable {cable} passes through the payload box")
    anchors = anchor_positions(cfg) - cfg.initial_position
    r = cfg.drone.radius
    gap = np.linalg.norm(anchors[:, None] - anchors[None], axis=-1) + np.eye(len(anchors)) * 1e9
    i, j = np.unravel_index(int(np.argmin(gap)), gap.shape)
    if gap[i, j] < 2.0 * r:
        raise GeometryError(
            f"system.team: drones {i} and {j} overlap: centres {gap[i, j]:.3f} m apart, "
            f"need >= 2 * drone.radius = {2 * r:.3f} m"
        )
    outside = np.maximum(np.abs(anchors) - half, 0.0)
    if np.any(np.linalg.norm(outside, axis=-1) < r):
        k = int(np.argmin(np.linalg.norm(outside, axis=-1)))
        raise GeometryError(f"system.team: drone {k} overlaps the payload box")


def _fullinertia(J: Array) -> list[float]:
    return [J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]]


COLLISION_GROUP = 3
"""Geom group of the drones' collision discs: hidden in renders (MuJoCo shows groups 0–2),
where the arms and rotors of :func:`_add_quadrotor_look` stand for them."""

VISUAL_ONLY = {"contype": 0, "conaffinity": 0, "density": 0.0, "group": 2}
"""Geom settings of the scenery and decoration: no contacts, no mass (the bodies' inertias
are explicit), so the physics is that of the model without them."""


def _add_surroundings(spec: mujoco.MjSpec) -> None:
    """Sky, a grid floor, a sun that casts shadows and a fill light."""
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.55, 0.7, 0.9],
        rgb2=[0.08, 0.12, 0.22],
        width=256,
        height=1536,
    )
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.32, 0.34, 0.37],
        rgb2=[0.27, 0.29, 0.32],
        width=256,
        height=256,
        mark=mujoco.mjtMark.mjMARK_EDGE,
        markrgb=[0.6, 0.62, 0.65],
    )
    floor = spec.add_material(name="grid", texrepeat=[10, 10])  # no reflection: a second pass
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.visual.quality.shadowsize = 1024  # MuJoCo's 4096 doubles a software-rendered frame
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    world = spec.worldbody
    world.add_light(
        name="sun",
        pos=[2, -2, 8],
        dir=[-0.25, 0.25, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        castshadow=True,
        diffuse=[0.7, 0.7, 0.68],
    )
    world.add_light(name="fill", pos=[-3, 3, 5], dir=[0.5, -0.5, -1], diffuse=[0.25, 0.25, 0.3])
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10, 10, 0.1], material="grid"
    )


def _add_quadrotor_look(body: mujoco.MjsBody, radius: float) -> None:
    """A hub, four arms and four rotor discs inside the drone's collision radius (visual)."""
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.22 * radius, 0.22 * radius, 0.06 * radius],
        rgba=[0.15, 0.16, 0.18, 1],
        **VISUAL_ONLY,
    )
    reach = 0.7 * radius
    for k in range(4):
        angle = np.pi / 4 + k * np.pi / 2
        tip = [reach * np.cos(angle), reach * np.sin(angle), 0.0]
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0.0, 0.0, 0.0, *tip],
            size=[0.05 * radius, 0, 0],
            rgba=[0.2, 0.22, 0.25, 1],
            **VISUAL_ONLY,
        )
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            pos=[tip[0], tip[1], 0.08 * radius],
            size=[0.28 * radius, 0.01 * radius, 0],
            rgba=[0.85, 0.3, 0.2, 0.55] if k < 2 else [0.25, 0.5, 0.9, 0.55],  # front red
            **VISUAL_ONLY,
        )


SpecHook = Callable[[mujoco.MjSpec], None]
"""Adds task elements (e.g. obstacles) to a spec before it is compiled."""


def build_spec(cfg: SystemConfig, extra: SpecHook | None = None) -> mujoco.MjSpec:
    """The model as an editable ``MjSpec`` (compile it with :func:`build_model`)."""
    check_geometry(cfg)
    m = cfg.num_drones
    spec = mujoco.MjSpec()
    spec.modelname = f"rcdpr_{m}_drones"
    spec.option.timestep = cfg.timing.physics_dt
    spec.option.gravity = [0.0, 0.0, -cfg.gravity]
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{cfg.timing.integrator.upper()}")
    spec.visual.global_.offwidth = 960
    spec.visual.global_.offheight = 720

    world = spec.worldbody
    _add_surroundings(spec)

    payload = world.add_body(name="payload", pos=list(cfg.initial_position))
    payload.add_freejoint(name="payload_root")
    payload.explicitinertial = True
    payload.mass = cfg.payload.mass
    payload.ipos = list(cfg.payload.com)
    payload.fullinertia = _fullinertia(np.asarray(cfg.payload.inertia))
    payload.add_geom(
        name="payload_box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(np.asarray(cfg.payload.box_size) / 2),
        density=0.0,
        rgba=[0.8, 0.55, 0.25, 1],
    )
    payload.add_site(name="payload_origin", size=[0.01, 0.01, 0.01])
    for i, b in enumerate(cfg.attach_points):
        payload.add_site(
            name=f"attach_{i}", pos=list(b), size=[0.012, 0.012, 0.012], rgba=[0.1, 0.1, 0.1, 1]
        )
    # 4.5 m behind, looking 12 degrees down at the payload's start height.
    world.add_camera(
        name="track",
        pos=[0.0, -4.5, 1.9],
        xyaxes=[1, 0, 0, 0, 0.208, 0.978],
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
    )

    anchors = anchor_positions(cfg)
    d = cfg.drone
    for i in range(m):
        body = world.add_body(name=f"drone_{i}", pos=list(anchors[i]))
        body.add_freejoint(name=f"drone_{i}_root")
        body.explicitinertial = True
        body.mass = d.mass
        body.ipos = [0.0, 0.0, 0.0]  # set explicitly: MjSpec would copy ``pos`` here
        body.inertia = list(d.inertia)
        # Drones touch the floor and the payload but not each other: a drone-drone
        # overlap is detected by distance and ends an episode instead.
        body.add_geom(
            name=f"drone_{i}_frame",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[d.radius, 0.02, 0],
            density=0.0,
            contype=2,
            conaffinity=1,
            group=COLLISION_GROUP,
            rgba=[0.2, 0.3, 0.8, 0.3],
        )
        _add_quadrotor_look(body, d.radius)
        body.add_site(name=f"drone_{i}_anchor", size=[0.01, 0.01, 0.01])

    for i in range(m):
        tendon = spec.add_tendon(name=f"cable_{i}", width=0.004, rgba=[0.1, 0.1, 0.1, 1])
        tendon.wrap_site(f"drone_{i}_anchor")
        tendon.wrap_site(f"attach_{i}")
        if cfg.cable_model == "slack":
            tendon.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            tendon.range = [0.0, float(cfg.cable_lengths[i])]
            tendon.solref_limit = list(CABLE_SOLREF)
        else:
            eq = spec.add_equality(
                name=f"cable_{i}_rigid", type=mujoco.mjtEq.mjEQ_TENDON, name1=f"cable_{i}"
            )
            # polycoef a0 is the offset from the length at qpos0, which is ρ_i by
            # construction (bodies are placed at the keyframe): hold it there.
            eq.data[0] = 0.0
            eq.solref = list(CABLE_SOLREF)

    for i in range(m):
        site = f"drone_{i}_anchor"
        act = spec.add_actuator(
            name=f"drone_{i}_thrust", target=site, trntype=mujoco.mjtTrn.mjTRN_SITE
        )
        act.gear = [0, 0, 1, 0, 0, 0]
        act.ctrlrange = [0.0, d.max_thrust]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        for k, axis in enumerate("xyz"):
            act = spec.add_actuator(
                name=f"drone_{i}_torque_{axis}", target=site, trntype=mujoco.mjtTrn.mjTRN_SITE
            )
            gear = [0.0] * 6
            gear[3 + k] = 1.0
            act.gear = gear
            act.ctrlrange = [-d.max_torque[k], d.max_torque[k]]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE

    spec.add_sensor(
        name="payload_pos",
        type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="payload_origin",
    )
    spec.add_sensor(
        name="payload_quat",
        type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="payload_origin",
    )
    if cfg.cable_model == "slack":
        for i in range(m):
            spec.add_sensor(
                name=f"cable_{i}_tension",
                type=mujoco.mjtSensor.mjSENS_TENDONLIMITFRC,
                objtype=mujoco.mjtObj.mjOBJ_TENDON,
                objname=f"cable_{i}",
            )

    qpos = np.concatenate(
        [np.r_[cfg.initial_position, 1.0, 0.0, 0.0, 0.0]]
        + [np.r_[a, 1.0, 0.0, 0.0, 0.0] for a in anchors]
    )
    spec.add_key(name="hover", qpos=list(qpos))
    if extra is not None:
        extra(spec)
    return spec


def build_model(
    cfg: SystemConfig, extra: SpecHook | None = None
) -> tuple[mujoco.MjModel, ModelIndex]:
    """Compile the model and resolve the addresses of its named elements."""
    model = build_spec(cfg, extra).compile()
    m = cfg.num_drones

    def body_id(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    def joint_of(body: int) -> int:
        return int(model.body_jntadr[body])

    def act_id(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

    payload = body_id("payload")
    drones = np.array([body_id(f"drone_{i}") for i in range(m)])
    if cfg.cable_model == "slack":
        sensors = np.array(
            [
                model.sensor_adr[
                    mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"cable_{i}_tension")
                ]
                for i in range(m)
            ]
        )
        equalities = np.zeros(0, dtype=int)
    else:
        sensors = np.zeros(0, dtype=int)
        equalities = np.array(
            [
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"cable_{i}_rigid")
                for i in range(m)
            ]
        )
    index = ModelIndex(
        payload_body=payload,
        payload_qpos=int(model.jnt_qposadr[joint_of(payload)]),
        payload_qvel=int(model.jnt_dofadr[joint_of(payload)]),
        drone_bodies=drones,
        drone_qpos=np.array([model.jnt_qposadr[joint_of(b)] for b in drones]),
        drone_qvel=np.array([model.jnt_dofadr[joint_of(b)] for b in drones]),
        cables=np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"cable_{i}") for i in range(m)]
        ),
        cable_equalities=equalities,
        thrust_actuators=np.array([act_id(f"drone_{i}_thrust") for i in range(m)]),
        torque_actuators=np.array(
            [[act_id(f"drone_{i}_torque_{a}") for a in "xyz"] for i in range(m)]
        ),
        tension_sensors=sensors,
    )
    return model, index
