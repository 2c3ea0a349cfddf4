"""Figures of Masone et al., Sec. VI (Figs. 3, 4, 6), drawn from a logged timeseries.

The input is a mapping of numpy arrays, e.g. ``dict(np.load("timeseries.npz"))``, sampled
at the control rate:

==========================  ==========  =====================================================
key                         shape       meaning
==========================  ==========  =====================================================
``t``                       (T,)        time [s]
``payload_pos[_ref]``       (T, 3)      payload position, actual / reference [m]
``payload_quat[_ref]``      (T, 4)      payload attitude, w-x-y-z unit quaternions
``drone_pos[_ref]``         (T, m, 3)   quadrotor (anchor) positions, actual / reference [m]
``tension_cmd``             (T, m)      tensions t_d from the tension distribution [N]
``tension_meas``            (T, m)      tensions measured in the simulated cables [N]
``tension_cmd_no_td``       (T, m)      tensions with λ = 0 in eq. (26) [N]
``attach_points``           (m, 3)      cable attachment points B_i in the payload frame [m]
``cable_length``            (m,)        cable lengths [m]
``t_min``, ``t_max``        ()          tension bounds [N]
``formation_radius``        (T,)        optional: mean horizontal drone-payload distance [m]
``task_dofs``               (k,)        optional: names of the controlled payload DoF
==========================  ==========  =====================================================

:func:`plot_paper_figures` writes one PNG per paper panel; :func:`plot_episode` writes a
compact two-panel summary for RL episodes. Every function closes the figures it opens.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")

import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from rcdpr_env.core.geometry import quat_to_rotation

__all__ = ["EPISODE_KEYS", "PAPER_KEYS", "plot_episode", "plot_paper_figures", "quat_to_rpy"]

DPI = 120

#: Keys :func:`plot_paper_figures` needs (``formation_radius`` and ``task_dofs`` are optional).
PAPER_KEYS: tuple[str, ...] = (
    "t",
    "payload_pos",
    "payload_pos_ref",
    "payload_quat",
    "payload_quat_ref",
    "drone_pos",
    "drone_pos_ref",
    "tension_cmd",
    "tension_meas",
    "tension_cmd_no_td",
    "attach_points",
    "cable_length",
    "t_min",
    "t_max",
)

#: Keys :func:`plot_episode` always needs; without ``formation_radius`` it also needs
#: ``payload_pos`` and ``payload_pos_ref``.
EPISODE_KEYS: tuple[str, ...] = ("t", "tension_cmd", "t_min", "t_max")

_POS_NAMES = ("x", "y", "z")
_RPY_NAMES = ("roll", "pitch", "yaw")

# Which paper panel each figure mirrors, per scenario family (None: the generic label).
_FIG_IDS: dict[str, dict[str | None, str]] = {
    "payload_position": {None: "3d / 6b", "sim1": "3d", "experiment": "6b"},
    "payload_orientation": {None: "3e"},
    "tracking_error": {None: "3g-h"},
    "tensions_td": {None: "3f / 4e / 6d", "sim1": "3f", "sim2": "4e", "experiment": "6d"},
    "tensions_no_td": {None: "3i"},
    "drone_paths": {None: "4c"},
    "drone_tracking_error": {None: "4d / 6c", "sim2": "4d", "experiment": "6c"},
    "payload_xy": {None: "6a"},
}


# ----------------------------------------------------------------------------- maths


def quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [rad] of w-x-y-z quaternions, for ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    ``q`` has shape ``(T, 4)`` (any leading shape works); it is normalised first. Pitch is
    in [-π/2, π/2], roll and yaw in (-π, π]. Returns shape ``(T, 3)``.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != 4:
        raise ValueError(f"quaternions must have a last axis of size 4, got shape {q.shape}")
    R = quat_to_rotation(q)
    r00, r10, r20, r21, r22 = R[..., 0, 0], R[..., 1, 0], R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    roll = np.arctan2(r21, r22)
    pitch = -np.arcsin(np.clip(r20, -1.0, 1.0))
    yaw = np.arctan2(r10, r00)
    return np.stack([roll, pitch, yaw], axis=-1)


def _rotation_error(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] of ``R_ref Rᵀ`` (the controller's ``log_so3(R_d Rᵀ)``), (T, 3)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q_ref = q_ref / np.linalg.norm(q_ref, axis=-1, keepdims=True)
    w1, v1 = q_ref[:, :1], q_ref[:, 1:]
    w2, v2 = q[:, :1], -q[:, 1:]  # conjugate of q
    w = w1 * w2 - np.sum(v1 * v2, axis=1, keepdims=True)
    v = w1 * v2 + w2 * v1 + np.cross(v1, v2)
    sign = np.where(w < 0.0, -1.0, 1.0)  # shortest rotation
    w, v = w * sign, v * sign
    s = np.linalg.norm(v, axis=1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0)
    return v * scale


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-π, π]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


# ----------------------------------------------------------------------------- input


def _require(ts: Mapping[str, Any], keys: Sequence[str]) -> None:
    """Raise ``KeyError`` naming the first of ``keys`` that ``ts`` lacks."""
    for key in keys:
        if key not in ts:
            raise KeyError(f"timeseries is missing required key {key!r}")


def _arr(ts: Mapping[str, Any], key: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """``ts[key]`` as a float array, checked against ``shape`` (None: any size)."""
    a = np.asarray(ts[key], dtype=float)
    ok = a.ndim == len(shape) and all(
        s is None or s == n for s, n in zip(shape, a.shape, strict=True)
    )
    if not ok:
        want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"timeseries[{key!r}] has shape {a.shape}, expected {want}")
    return a


def _scalar(ts: Mapping[str, Any], key: str) -> float:
    return float(np.asarray(ts[key], dtype=float).reshape(()))


def _task_dofs(ts: Mapping[str, Any]) -> tuple[str, ...] | None:
    if "task_dofs" not in ts:
        return None
    return tuple(str(d) for d in np.asarray(ts["task_dofs"]).reshape(-1))


def _family(scenario: str) -> str | None:
    s = scenario.lower()
    if "experiment" in s:
        return "experiment"
    if "sim2" in s:
        return "sim2"
    if "sim1" in s:
        return "sim1"
    return None


def _title(fig_key: str, what: str, scenario: str) -> str:
    ids = _FIG_IDS[fig_key]
    return f"Fig. {ids.get(_family(scenario), ids[None])}: {what}  [{scenario}]"


# ----------------------------------------------------------------------------- drawing


@contextmanager
def _figure(
    path: Path, nrows: int = 1, figsize: tuple[float, float] = (8.0, 6.0), **kw: Any
) -> Iterator[tuple[Figure, Any]]:
    """Open a figure with ``nrows`` stacked axes, save it to ``path`` on exit, always close."""
    fig, axes = plt.subplots(nrows, 1, figsize=figsize, squeeze=False, **kw)
    try:
        yield fig, axes[:, 0]
        fig.savefig(path, dpi=DPI)
    finally:
        plt.close(fig)


def _colors(m: int) -> list[Any]:
    cmap = matplotlib.colormaps["tab10" if m <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(m)]


def _finish_time_axes(axes: Sequence[Axes], t: np.ndarray) -> None:
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if t.size > 1 and t[-1] > t[0]:
            ax.set_xlim(t[0], t[-1])
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel("time [s]")


def _mark_free(ax: Axes, dof: str, task_dofs: tuple[str, ...] | None) -> None:
    """Annotate an axis whose payload DoF is not in the task (not controlled)."""
    if task_dofs is not None and dof not in task_dofs:
        ax.text(
            0.99,
            0.94,
            "not controlled",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=8,
            color="0.35",
            style="italic",
        )


def _tension_axes(
    ax: Axes,
    t: np.ndarray,
    tensions: np.ndarray,
    t_min: float,
    t_max: float | None,
    measured: np.ndarray | None = None,
) -> None:
    """One line per cable, optional measured tensions dotted, and the bound lines."""
    m = tensions.shape[1]
    for i, c in enumerate(_colors(m)):
        ax.plot(t, tensions[:, i], color=c, lw=1.3, label=f"$t_{{{i + 1}}}$")
        if measured is not None:
            ax.plot(t, measured[:, i], color=c, lw=0.8, ls=":")
    ax.axhline(t_min, color="k", ls="--", lw=1.0, label=r"$\underline{t}$")
    if t_max is not None:
        ax.axhline(t_max, color="k", ls="-.", lw=1.0, label=r"$\overline{t}$")
    if measured is not None:
        ax.plot([], [], color="0.3", lw=0.8, ls=":", label="measured")
    ax.set_ylabel("tension [N]")
    ax.legend(loc="upper right", ncol=min(m + 3, 6), fontsize=7, framealpha=0.85)


def _cube_limits(ax: Any, points: np.ndarray) -> None:
    """Equal-ish 3-D aspect: a cube around all ``points`` (N, 3)."""
    lo, hi = np.nanmin(points, axis=0), np.nanmax(points, axis=0)
    centre = 0.5 * (lo + hi)
    half = max(0.55 * float(np.max(hi - lo)), 0.05)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


# ----------------------------------------------------------------------------- figures


@dataclass(frozen=True)
class PaperSeries:
    """The time series the paper's figures read, checked for shape (``T`` samples, ``m``
    drones), with the scenario's name and its controlled DoF for the titles."""

    t: np.ndarray
    p: np.ndarray
    p_ref: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    d: np.ndarray
    d_ref: np.ndarray
    t_cmd: np.ndarray
    t_meas: np.ndarray
    t_no_td: np.ndarray
    attach: np.ndarray
    t_min: float
    t_max: float
    radius: np.ndarray | None
    dofs: tuple[str, ...] | None
    scenario: str

    @classmethod
    def read(cls, ts: Mapping[str, np.ndarray], scenario: str) -> PaperSeries:
        """From a ``timeseries.npz`` mapping; ``KeyError`` names a missing key."""
        _require(ts, PAPER_KEYS)
        t = _arr(ts, "t", (None,))
        T = t.shape[0]
        d = _arr(ts, "drone_pos", (T, None, 3))
        m = d.shape[1]
        _arr(ts, "cable_length", (m,))
        return cls(
            t=t,
            p=_arr(ts, "payload_pos", (T, 3)),
            p_ref=_arr(ts, "payload_pos_ref", (T, 3)),
            q=_arr(ts, "payload_quat", (T, 4)),
            q_ref=_arr(ts, "payload_quat_ref", (T, 4)),
            d=d,
            d_ref=_arr(ts, "drone_pos_ref", (T, m, 3)),
            t_cmd=_arr(ts, "tension_cmd", (T, m)),
            t_meas=_arr(ts, "tension_meas", (T, m)),
            t_no_td=_arr(ts, "tension_cmd_no_td", (T, m)),
            attach=_arr(ts, "attach_points", (m, 3)),
            t_min=_scalar(ts, "t_min"),
            t_max=_scalar(ts, "t_max"),
            radius=_arr(ts, "formation_radius", (T,)) if "formation_radius" in ts else None,
            dofs=_task_dofs(ts),
            scenario=scenario,
        )

    def suptitle(self, fig: Figure, key: str, what: str) -> None:
        """The figure's title: what it shows, the scenario, the controlled DoF."""
        text = _title(key, what, self.scenario)
        note = None if self.dofs is None else f"controlled DoF: {', '.join(self.dofs)}"
        fig.suptitle(text if note is None else f"{text}\n{note}", fontsize=11)


def _reference_vs_actual(
    s: PaperSeries,
    path: Path,
    series: tuple[np.ndarray, np.ndarray],
    axes_of: tuple[Sequence[str], str],
    names: tuple[str, str],
) -> None:
    """Three stacked axes (``axes_of``: their DoF names and unit), the reference dashed
    and the actual solid, the free DoFs marked; ``names``: the figure's key and title."""
    (reference, actual), (dofs, unit) = series, axes_of
    with _figure(path, 3, (8.0, 7.0), layout="constrained") as (fig, axes):
        for k, ax in enumerate(axes):
            ax.plot(s.t, reference[:, k], "k--", lw=1.2, label="reference")
            ax.plot(s.t, actual[:, k], color="tab:blue", lw=1.3, label="actual")
            ax.set_ylabel(f"{dofs[k]} [{unit}]")
            _mark_free(ax, dofs[k], s.dofs)
        axes[0].legend(loc="upper left", fontsize=8)
        _finish_time_axes(axes, s.t)
        s.suptitle(fig, *names)


def _payload_position(s: PaperSeries, path: Path) -> None:
    """Fig. 3d / 6b: payload position, reference dashed vs actual."""
    names = ("payload_position", "payload position, reference vs actual")
    _reference_vs_actual(s, path, (s.p_ref, s.p), (_POS_NAMES, "m"), names)


def _payload_orientation(s: PaperSeries, path: Path) -> None:
    """Fig. 3e: payload orientation in degrees. The reference is unwrapped; the actual
    angles are drawn as reference + wrapped difference, so both stay on one branch."""
    rpy = quat_to_rpy(s.q)
    rpy_ref = np.unwrap(quat_to_rpy(s.q_ref), axis=0)
    rpy_act = rpy_ref + _wrap(rpy - rpy_ref)
    names = ("payload_orientation", "payload roll-pitch-yaw, reference vs actual")
    degrees = (np.degrees(rpy_ref), np.degrees(rpy_act))
    _reference_vs_actual(s, path, degrees, (_RPY_NAMES, "deg"), names)


def _tracking_error(s: PaperSeries, path: Path) -> None:
    """Fig. 3g-h: payload tracking errors."""
    e_p = 100.0 * (s.p_ref - s.p)
    e_r = np.degrees(_rotation_error(s.q, s.q_ref))
    with _figure(path, 2, (8.0, 6.5), layout="constrained") as (fig, axes):
        for k, c in enumerate(("tab:red", "tab:green", "tab:blue")):
            axes[0].plot(s.t, e_p[:, k], color=c, lw=1.1, label=f"$e_{_POS_NAMES[k]}$")
            axes[1].plot(s.t, e_r[:, k], color=c, lw=1.1, label=f"$e_{{R,{_POS_NAMES[k]}}}$")
        axes[0].plot(s.t, np.linalg.norm(e_p, axis=1), "k", lw=1.5, label=r"$\|e_p\|$")
        axes[1].plot(s.t, np.linalg.norm(e_r, axis=1), "k", lw=1.5, label=r"$\|e_R\|$")
        axes[0].set_ylabel("position error [cm]")
        axes[1].set_ylabel("orientation error [deg]")
        axes[0].set_title(r"(g) $e_p = p_d - p$", fontsize=9, loc="left")
        axes[1].set_title(r"(h) $e_R = \log(R_d R^T)^\vee$", fontsize=9, loc="left")
        for ax in axes:
            ax.legend(loc="upper right", ncol=4, fontsize=8)
        _finish_time_axes(axes, s.t)
        s.suptitle(fig, "tracking_error", "payload tracking error")


def _tensions_td(s: PaperSeries, path: Path) -> None:
    """Fig. 3f / 4e / 6d: tensions with tension distribution (+ measured, dotted)."""
    with _figure(path, 1, (9.0, 5.0), layout="constrained") as (fig, axes):
        _tension_axes(axes[0], s.t, s.t_cmd, s.t_min, s.t_max, measured=s.t_meas)
        hi = max(s.t_max, float(np.nanmax(s.t_cmd)), float(np.nanmax(s.t_meas)))
        lo = min(0.0, float(np.nanmin(s.t_cmd)), float(np.nanmin(s.t_meas)))
        pad = 0.08 * (hi - lo) if hi > lo else 1.0
        axes[0].set_ylim(lo - pad, hi + 2.5 * pad)  # room for the legend
        _finish_time_axes(axes, s.t)
        s.suptitle(fig, "tensions_td", "tensions with tension distribution")


def _tensions_no_td(s: PaperSeries, path: Path) -> None:
    """Fig. 3i: tensions with λ = 0; the infeasible region t < 0 is shaded."""
    T = s.t.shape[0]
    with _figure(path, 1, (9.0, 5.0), layout="constrained") as (fig, axes):
        ax = axes[0]
        _tension_axes(ax, s.t, s.t_no_td, s.t_min, None)
        lo = min(float(np.nanmin(s.t_no_td)), -0.1 * max(s.t_max, 1.0))
        hi = max(float(np.nanmax(s.t_no_td)), s.t_min)
        pad = 0.08 * (hi - lo)
        ax.set_ylim(lo - pad, hi + 2.5 * pad)
        ax.axhspan(lo - pad, 0.0, color="tab:red", alpha=0.12, lw=0, zorder=0)
        ax.axhline(0.0, color="tab:red", lw=0.8)
        n_neg = int(np.sum(np.nanmin(s.t_no_td, axis=1) < 0.0))
        ax.text(
            0.01,
            0.03,
            f"t < 0 (infeasible) in some cable at {100.0 * n_neg / max(T, 1):.0f}% of samples, "
            f"min {np.nanmin(s.t_no_td):.2f} N",
            transform=ax.transAxes,
            fontsize=8,
            color="tab:red",
        )
        _finish_time_axes(axes, s.t)
        s.suptitle(fig, "tensions_no_td", r"tensions without tension distribution ($\lambda = 0$)")


def _drone_paths(s: PaperSeries, path: Path) -> None:
    """Fig. 4c: 3-D paths of the drones and of the payload; cables at the first and the
    last sample."""
    T, m = s.d.shape[0], s.d.shape[1]
    fig = plt.figure(figsize=(8.0, 7.5))
    try:
        ax = fig.add_subplot(projection="3d")
        for i, c in enumerate(_colors(m)):
            ax.plot(*s.d[:, i].T, color=c, lw=1.4, label=f"quadrotor {i + 1}")
            ax.plot(*s.d_ref[:, i].T, color=c, lw=1.0, ls="--", alpha=0.8)
            ax.scatter(*s.d[0, i], color=c, s=18, marker="o")
        ax.plot(*s.p.T, color="k", lw=1.6, label="payload")
        ax.plot(*s.p_ref.T, color="k", lw=1.0, ls="--", alpha=0.8)
        ax.plot([], [], color="0.4", ls="--", label="references")
        R = quat_to_rotation(s.q[[0, -1]])
        for j, k in enumerate((0, T - 1)):
            b = s.p[k] + s.attach @ R[j].T  # attachment points in the world frame
            for i in range(m):
                seg = np.stack([b[i], s.d[k, i]])
                ax.plot(*seg.T, color="0.55", lw=0.7, alpha=0.4 if j == 0 else 0.9)
        points = [s.d.reshape(-1, 3), s.d_ref.reshape(-1, 3), s.p, s.p_ref]
        _cube_limits(ax, np.concatenate(points))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.legend(loc="upper left", fontsize=7, ncol=2)
        ax.set_title(
            _title("drone_paths", "3-D paths of the quadrotors and the payload", s.scenario)
            + "\n(solid: actual, dashed: reference, grey: cables at start and end)",
            fontsize=10,
        )
        fig.savefig(path, dpi=DPI)
    finally:
        plt.close(fig)


def _drone_tracking_error(s: PaperSeries, path: Path) -> None:
    """Fig. 4d / 6c: quadrotor 1 (drone 0) reference vs actual, and its error norm."""
    with _figure(path, 4, (8.0, 8.5), layout="constrained") as (fig, axes):
        for k in range(3):
            axes[k].plot(s.t, s.d_ref[:, 0, k], "k--", lw=1.2, label="reference")
            axes[k].plot(s.t, s.d[:, 0, k], color="tab:orange", lw=1.3, label="actual")
            axes[k].set_ylabel(f"{_POS_NAMES[k]} [m]")
        axes[0].legend(loc="upper left", fontsize=8)
        err = 100.0 * np.linalg.norm(s.d_ref[:, 0] - s.d[:, 0], axis=1)
        axes[3].plot(s.t, err, color="tab:red", lw=1.3)
        axes[3].set_ylabel(r"$\|e\|$ [cm]")
        _finish_time_axes(axes, s.t)
        s.suptitle(fig, "drone_tracking_error", "quadrotor 1 (drone 0) position tracking")


def _formation_radius(s: PaperSeries, path: Path) -> None:
    """The formation radius over time (the internal motion, cf. Fig. 4c)."""
    assert s.radius is not None
    with _figure(path, 1, (8.0, 4.0), layout="constrained") as (fig, axes):
        axes[0].plot(s.t, s.radius, color="tab:purple", lw=1.5)
        axes[0].set_ylabel("formation radius [m]")
        _finish_time_axes(axes, s.t)
        fig.suptitle(
            f"Formation radius: mean horizontal drone-payload distance "
            f"(internal motion, cf. Fig. 4c)  [{s.scenario}]",
            fontsize=11,
        )


def _payload_xy(s: PaperSeries, path: Path) -> None:
    """Fig. 6a: the payload's path in the x-y plane (the joypad experiment)."""
    with _figure(path, 1, (7.0, 6.5), layout="constrained") as (fig, axes):
        ax = axes[0]
        ax.plot(s.p_ref[:, 0], s.p_ref[:, 1], "k--", lw=1.3, label="reference")
        ax.plot(s.p[:, 0], s.p[:, 1], color="tab:blue", lw=1.3, label="actual")
        ax.scatter(*s.p_ref[0, :2], color="tab:green", s=30, zorder=3, label="start")
        ax.scatter(*s.p_ref[-1, :2], color="tab:red", s=30, zorder=3, label="end")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        s.suptitle(fig, "payload_xy", "payload trajectory in the x-y plane")


PAPER_FIGURES = (
    ("payload_position", _payload_position),
    ("payload_orientation", _payload_orientation),
    ("tracking_error", _tracking_error),
    ("tensions_td", _tensions_td),
    ("tensions_no_td", _tensions_no_td),
    ("drone_paths", _drone_paths),
    ("drone_tracking_error", _drone_tracking_error),
)
"""The figures every scenario gets, by file name, in the order they are written."""


def plot_paper_figures(ts: Mapping[str, np.ndarray], out_dir: Path, scenario: str) -> list[Path]:
    """Write PNGs mirroring the panels of Figs. 3, 4, 6 into ``out_dir``; return their paths.

    Always: :data:`PAPER_FIGURES`; plus ``formation_radius`` when ``ts`` has it, and
    ``payload_xy`` for scenarios whose name contains "experiment". Raises ``KeyError``
    naming a missing key of :data:`PAPER_KEYS`.
    """
    series = PaperSeries.read(ts, scenario)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = list(PAPER_FIGURES)
    if series.radius is not None:
        figures.append(("formation_radius", _formation_radius))
    if "experiment" in scenario.lower():
        figures.append(("payload_xy", _payload_xy))
    written = []
    for name, draw in figures:
        path = out_dir / f"{name}.png"
        draw(series, path)
        written.append(path)
    return written


def plot_episode(ts: Mapping[str, np.ndarray], out_path: Path, title: str) -> Path:
    """Two-panel summary of an episode, saved to ``out_path``; returns the path.

    Top: commanded tensions (measured dotted when ``tension_meas`` is present) with the
    bounds. Bottom: ``formation_radius`` when present, otherwise the payload position error
    norm (needs ``payload_pos`` and ``payload_pos_ref``). Raises ``KeyError`` naming a
    missing key.
    """
    _require(ts, EPISODE_KEYS)
    has_radius = "formation_radius" in ts
    if not has_radius:
        _require(ts, ("payload_pos", "payload_pos_ref"))
    t = _arr(ts, "t", (None,))
    T = t.shape[0]
    tensions = _arr(ts, "tension_cmd", (T, None))
    m = tensions.shape[1]
    measured = _arr(ts, "tension_meas", (T, m)) if "tension_meas" in ts else None
    t_min, t_max = _scalar(ts, "t_min"), _scalar(ts, "t_max")

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with _figure(out_path, 2, (9.0, 6.5), layout="constrained") as (fig, axes):
        _tension_axes(axes[0], t, tensions, t_min, t_max, measured=measured)
        hi = max(t_max, float(np.nanmax(tensions)))
        lo = min(0.0, float(np.nanmin(tensions)))
        pad = 0.08 * (hi - lo) if hi > lo else 1.0
        axes[0].set_ylim(lo - pad, hi + 2.5 * pad)
        axes[0].set_title("cable tensions", fontsize=9, loc="left")
        if has_radius:
            axes[1].plot(t, _arr(ts, "formation_radius", (T,)), color="tab:purple", lw=1.5)
            axes[1].set_ylabel("formation radius [m]")
            axes[1].set_title("mean horizontal drone-payload distance", fontsize=9, loc="left")
        else:
            p = _arr(ts, "payload_pos", (T, 3))
            p_ref = _arr(ts, "payload_pos_ref", (T, 3))
            axes[1].plot(t, 100.0 * np.linalg.norm(p_ref - p, axis=1), color="tab:red", lw=1.3)
            axes[1].set_ylabel(r"$\|p_d - p\|$ [cm]")
            axes[1].set_title("payload position error", fontsize=9, loc="left")
        _finish_time_axes(axes, t)
        fig.suptitle(title, fontsize=11)
    return out_path
