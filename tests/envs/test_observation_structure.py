"""``observation_structure`` (Gymnasium v5 style) names the parts of an agent's
observation where :func:`build_observations` puts them, and the env card's table agrees."""

from __future__ import annotations

import numpy as np

import rcdpr_env
from rcdpr_env.envs import CableTransportEnv
from rcdpr_env.envs.observations import (
    ObservationInputs,
    build_observations,
    observation_size,
    observation_structure,
)


def _slices(structure: dict[str, int]) -> dict[str, slice]:
    out, start = {}, 0
    for name, size in structure.items():
        out[name] = slice(start, start + size)
        start += size
    return out


def test_each_part_is_where_the_structure_says() -> None:
    m, k = 3, 2
    R = np.eye(3)
    x = ObservationInputs(
        payload_pos_err=np.array([0.01, 0.02, 0.03]),
        payload_rot=R,
        payload_rot_err=np.array([0.02, 0.04, 0.06]),
        payload_twist=np.arange(6) * 0.1,
        cable_dirs=np.tile([0.0, 0.6, 0.8], (m, 1)),
        attach_local=np.tile([0.02, 0.04, 0.06], (m, 1)),
        tension_cmd=np.full(m, 6.0),
        tension_meas=np.full(m, 4.0),
        t_min=0.0,
        t_max=10.0,
        goal=np.array([0.7, -0.1, 0.0]),
        rates=np.tile([0.25, 0.0, -0.25], (m, 1)),
        max_rate=0.5,
        drone_pos=np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]),
        drone_distances=np.array(
            [[np.inf, 1.0, 2.0], [1.0, np.inf, 5**0.5], [2.0, 5**0.5, np.inf]]
        ),
        last_action=np.tile([0.3, -0.4], (m, 1)),
    )
    structure = observation_structure(k)
    assert sum(structure.values()) == observation_size(k)
    row = build_observations(x, k)[0].astype(float)
    at = {name: row[s] for name, s in _slices(structure).items()}
    np.testing.assert_allclose(at["payload_pos_err"], [0.1, 0.2, 0.3], rtol=1e-6)
    np.testing.assert_allclose(at["payload_rot_err"], [0.1, 0.2, 0.3], rtol=1e-6)
    np.testing.assert_allclose(at["payload_twist"], np.arange(6) * 0.1, rtol=1e-6)
    np.testing.assert_allclose(at["cable_dir"], [0.0, 0.6, 0.8], rtol=1e-6)
    np.testing.assert_allclose(at["attach_point"], [0.1, 0.2, 0.3], rtol=1e-6)
    np.testing.assert_allclose(at["tension"], [0.2, -0.2, 1.2, 0.8], rtol=1e-6)
    np.testing.assert_allclose(at["goal"], [0.7, -0.1, 0.0], rtol=1e-6)
    np.testing.assert_allclose(at["rate"], [0.5, 0.0, -0.5], rtol=1e-6)
    np.testing.assert_allclose(at["last_action"], [0.3, -0.4], rtol=1e-6)
    np.testing.assert_allclose(at["neighbours"], [1.0, 0.0, 0.0, 0.0, 2.0, 0.0], rtol=1e-6)


def test_both_faces_expose_it_and_the_env_card_table_agrees() -> None:
    env = CableTransportEnv("balance", neighbours=3)
    assert env.observation_structure == observation_structure(3)
    assert rcdpr_env.parallel_env(neighbours=3).observation_structure == observation_structure(3)
    card = CableTransportEnv.__doc__ or ""
    table = card.split("## Observation Space", 1)[1].split("Goal entries", 1)[0]
    rows = [line.split("|")[1:3] for line in table.splitlines() if line.strip().startswith("|")]
    sizes = [int(size) for cells in rows[2:] if (size := cells[1].strip()).isdigit()]
    fixed = list(observation_structure(0).values())[:-1]
    assert sizes == fixed  # the card's rows are the fixed parts, then "3k" neighbours
