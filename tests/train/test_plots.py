"""Tests for rcdpr_train.report.plots.

The figures are checked as files (existence, PNG signature, non-trivial size), not pixel by
pixel; quat_to_rpy is checked against scipy's intrinsic ZYX Euler angles, which for
``R = Rz(yaw) Ry(pitch) Rx(roll)`` return ``[yaw, pitch, roll]``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rcdpr_train.report.plots import (
    EPISODE_KEYS,
    PAPER_KEYS,
    plot_episode,
    plot_paper_figures,
    quat_to_rpy,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
T, M = 200, 4

BASE_FILES = {
    "payload_position.png",
    "payload_orientation.png",
    "tracking_error.png",
    "tensions_td.png",
    "tensions_no_td.png",
    "drone_paths.png",
    "drone_tracking_error.png",
}


def _rpy_to_quat_wxyz(rpy: np.ndarray) -> np.ndarray:
    xyzw = Rotation.from_euler("ZYX", rpy[:, ::-1]).as_quat()
    return xyzw[:, [3, 0, 1, 2]]


def synthetic_timeseries(
    seed: int = 0, with_radius: bool = True, task_dofs: tuple[str, ...] | None = None
) -> dict[str, np.ndarray]:
    """A plausible T = 200, m = 4 log: a circling, wobbling payload with tilted cables."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 10.0, T)
    w = 2.0 * np.pi / 10.0
    p_ref = np.stack(
        [0.5 * np.sin(w * t), 0.5 * np.cos(w * t) - 0.5, 1.0 + 0.2 * np.sin(2 * w * t)], 1
    )
    p = p_ref + 0.01 * np.sin(3 * w * t)[:, None] + 0.002 * rng.standard_normal((T, 3))
    rpy_ref = np.stack(
        [0.3 * np.sin(w * t), 0.2 * np.sin(1.5 * w * t), 1.5 * np.sin(0.5 * w * t)], 1
    )
    rpy = rpy_ref + 0.01 * rng.standard_normal((T, 3))
    q_ref, q = _rpy_to_quat_wxyz(rpy_ref), _rpy_to_quat_wxyz(rpy)

    angles = np.arange(M) * 2.0 * np.pi / M + np.pi / 4
    attach = np.stack([0.2 * np.cos(angles), 0.15 * np.sin(angles), np.full(M, 0.1)], 1)
    length = np.full(M, 1.0)
    tilt = 0.5 + 0.2 * np.sin(w * t)  # shrinking/blooming cable elevation
    n = np.stack(
        [
            np.sin(tilt)[:, None] * np.cos(angles)[None, :],
            np.sin(tilt)[:, None] * np.sin(angles)[None, :],
            np.broadcast_to(np.cos(tilt)[:, None], (T, M)),
        ],
        -1,
    )
    R = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    d_ref = p_ref[:, None] + np.einsum("tij,mj->tmi", R, attach) + length[None, :, None] * n
    d = d_ref + 0.02 * np.sin(2 * w * t)[:, None, None] + 0.003 * rng.standard_normal((T, M, 3))

    phase = np.arange(M)[None, :] * np.pi / 2
    t_cmd = np.clip(3.0 + 2.5 * np.sin(w * t[:, None] + phase), 0.1, 10.0)
    ts: dict[str, np.ndarray] = {
        "t": t,
        "payload_pos": p,
        "payload_pos_ref": p_ref,
        "payload_quat": q,
        "payload_quat_ref": q_ref,
        "drone_pos": d,
        "drone_pos_ref": d_ref,
        "tension_cmd": t_cmd,
        "tension_meas": t_cmd + 0.1 * rng.standard_normal((T, M)),
        "tension_cmd_no_td": 3.0 + 5.0 * np.sin(w * t[:, None] + phase),
        "attach_points": attach,
        "cable_length": length,
        "t_min": np.array(0.1),
        "t_max": np.array(10.0),
    }
    if with_radius:
        ts["formation_radius"] = np.mean(np.linalg.norm(d[:, :, :2] - p[:, None, :2], axis=-1), 1)
    if task_dofs is not None:
        ts["task_dofs"] = np.array(task_dofs)
    return ts


def _assert_png(path: Path) -> None:
    assert path.is_file(), path
    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    assert path.stat().st_size > 10_000, (path, path.stat().st_size)


@pytest.mark.parametrize(
    ("scenario", "with_radius", "task_dofs", "extra"),
    [
        ("paper_sim1", False, None, set()),
        ("paper_sim2", True, ("x", "y", "z", "roll", "pitch", "yaw"), {"formation_radius.png"}),
        ("paper_experiment", True, ("x", "y"), {"formation_radius.png", "payload_xy.png"}),
    ],
)
def test_plot_paper_figures_writes_valid_pngs(
    tmp_path: Path,
    scenario: str,
    with_radius: bool,
    task_dofs: tuple[str, ...] | None,
    extra: set[str],
) -> None:
    ts = synthetic_timeseries(with_radius=with_radius, task_dofs=task_dofs)
    out_dir = tmp_path / "figs" / scenario  # created by the function
    paths = plot_paper_figures(ts, out_dir, scenario)
    assert {p.name for p in paths} == BASE_FILES | extra
    assert len(paths) == len(set(paths))
    for path in paths:
        assert path.parent == out_dir
        _assert_png(path)
    assert plt.get_fignums() == []  # every figure closed


def test_plot_paper_figures_accepts_npz_roundtrip(tmp_path: Path) -> None:
    npz = tmp_path / "timeseries.npz"
    np.savez(npz, **synthetic_timeseries(task_dofs=("x", "y")))
    with np.load(npz) as data:
        paths = plot_paper_figures(data, tmp_path / "out", "paper_experiment")
    assert len(paths) == len(BASE_FILES) + 2
    for path in paths:
        _assert_png(path)


@pytest.mark.parametrize("with_radius", [True, False])
def test_plot_episode_writes_valid_png(tmp_path: Path, with_radius: bool) -> None:
    ts = synthetic_timeseries(with_radius=with_radius)
    out = tmp_path / "episodes" / "ep0.png"
    assert plot_episode(ts, out, "episode 0") == out
    _assert_png(out)
    assert plt.get_fignums() == []


def test_plot_episode_minimal_keys(tmp_path: Path) -> None:
    ts = synthetic_timeseries(with_radius=True)
    minimal = {k: ts[k] for k in (*EPISODE_KEYS, "formation_radius")}
    _assert_png(plot_episode(minimal, tmp_path / "ep.png", "minimal"))


@pytest.mark.parametrize("key", PAPER_KEYS)
def test_plot_paper_figures_missing_key(tmp_path: Path, key: str) -> None:
    ts = synthetic_timeseries()
    del ts[key]
    with pytest.raises(KeyError, match=key):
        plot_paper_figures(ts, tmp_path, "paper_sim1")
    assert plt.get_fignums() == []


@pytest.mark.parametrize(
    ("key", "with_radius"),
    [("t", True), ("tension_cmd", True), ("t_max", True), ("payload_pos_ref", False)],
)
def test_plot_episode_missing_key(tmp_path: Path, key: str, with_radius: bool) -> None:
    ts = synthetic_timeseries(with_radius=with_radius)
    del ts[key]
    with pytest.raises(KeyError, match=key):
        plot_episode(ts, tmp_path / "ep.png", "missing")


def test_plot_paper_figures_bad_shape(tmp_path: Path) -> None:
    ts = synthetic_timeseries()
    ts["tension_cmd"] = ts["tension_cmd"][:, :3]
    with pytest.raises(ValueError, match="tension_cmd"):
        plot_paper_figures(ts, tmp_path, "paper_sim1")
    assert plt.get_fignums() == []


def test_quat_to_rpy_matches_scipy() -> None:
    rng = np.random.default_rng(42)
    q = rng.standard_normal((1000, 4))  # w-x-y-z, not normalised on purpose
    rpy = quat_to_rpy(q)
    assert rpy.shape == (1000, 3)
    expected = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_euler("ZYX")[:, ::-1]
    np.testing.assert_allclose(rpy, expected, atol=1e-9)
    # sign of the quaternion does not matter
    np.testing.assert_allclose(quat_to_rpy(-q), rpy, atol=1e-9)


def test_quat_to_rpy_known_rotations() -> None:
    s = np.sqrt(0.5)
    q = np.array(
        [
            [1.0, 0.0, 0.0, 0.0],  # identity
            [s, s, 0.0, 0.0],  # roll +90 deg
            [np.cos(0.2), 0.0, np.sin(0.2), 0.0],  # pitch +0.4 rad
            [s, 0.0, 0.0, s],  # yaw +90 deg
        ]
    )
    expected = np.array(
        [[0.0, 0.0, 0.0], [np.pi / 2, 0.0, 0.0], [0.0, 0.4, 0.0], [0.0, 0.0, np.pi / 2]]
    )
    np.testing.assert_allclose(quat_to_rpy(q), expected, atol=1e-12)


def test_quat_to_rpy_rejects_bad_shape() -> None:
    with pytest.raises(ValueError, match="4"):
        quat_to_rpy(np.zeros((5, 3)))


def test_rotation_error_matches_scipy_rotvec() -> None:
    from rcdpr_train.report.plots import _rotation_error

    rng = np.random.default_rng(7)
    q, q_ref = rng.standard_normal((500, 4)), rng.standard_normal((500, 4))
    r, r_ref = (Rotation.from_quat(x[:, [1, 2, 3, 0]]) for x in (q, q_ref))
    expected = (r_ref * r.inv()).as_rotvec()  # log(R_d R^T)
    np.testing.assert_allclose(_rotation_error(q, q_ref), expected, atol=1e-12)
    np.testing.assert_allclose(_rotation_error(q, -q), 0.0, atol=1e-12)
