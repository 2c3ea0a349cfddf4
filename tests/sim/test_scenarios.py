"""The paper's claims checked in the physics (MuJoCo, slack-capable cables), not on the model.

Thresholds, and why (also in docs/reproducing.md):
* tracking "small": RMS below 2 cm and 2° (the issue's aim; the paper shows mm-level errors);
* cables fixed in the payload frame within 1°: the drones track N_d to within their position
  error (mm) over 1 m cables, i.e. well below 1°;
* measured vs commanded tensions within 0.15 N RMS: the realised split among redundant cables
  is set by mm-level drone errors along the cables (stiffness m k2 ≈ 25–64 N/m);
* the first second is excluded from the statistics (start from the keyframe).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rcdpr_env.sim.scenario import load_scenario, run_scenario, scenario_metrics


@pytest.fixture(scope="module")
def sim1():
    ts = run_scenario(load_scenario("paper_sim1"))
    return ts, scenario_metrics(ts)


@pytest.fixture(scope="module")
def sim2():
    ts = run_scenario(load_scenario("paper_sim2"))
    return ts, scenario_metrics(ts)


def test_sim1_tensions_stay_in_bounds_and_cables_taut(sim1) -> None:
    """Fig. 3f: commanded tensions within [t_min, t_max], every cable pulling (> 0)."""
    ts, m = sim1
    assert m["stable"] == 1.0
    assert m["td_feasible_fraction"] == 1.0
    assert m["tension_cmd_min"] >= float(ts["t_min"]) - 1e-9
    assert m["tension_cmd_max"] <= float(ts["t_max"]) + 1e-9
    assert m["tension_meas_min"] > 0.0


def test_sim1_lambda_zero_goes_negative(sim1) -> None:
    """Fig. 3i: without tension distribution (λ = 0) some tension becomes negative."""
    assert sim1[1]["tension_no_td_min"] < 0.0


def test_sim1_at_most_m_minus_n_cables_at_t_min(sim1) -> None:
    """Sec. VI-A: never more than m − n = 2 cables at the minimum tension at once."""
    ts, m = sim1
    redundancy = ts["cable_length"].size - len(ts["task_dofs"])
    assert m["max_cables_at_t_min"] <= redundancy
    assert m["max_cables_at_t_min"] >= 1  # the bound is actually exercised


def test_sim1_tracks_the_6dof_trajectory(sim1) -> None:
    """Fig. 3g–h: payload RMS error below 2 cm and 2° while moving in all 6 DoF."""
    ts, m = sim1
    assert m["payload_pos_rms_cm"] < 2.0
    assert m["payload_rot_rms_deg"] < 2.0
    travel = np.ptp(ts["payload_pos_ref"], axis=0)
    assert np.all(travel > 1.0)  # the reference really moves (±0.6–0.8 m)


def test_sim1_cables_fixed_in_payload_frame(sim1) -> None:
    """Eq. (29): measured cable directions stay fixed in the payload frame within 1°."""
    assert sim1[1]["cable_dir_drift_max_deg"] < 1.0


def test_sim1_measured_tensions_follow_commanded(sim1) -> None:
    """Measured (tendon-limit force) and commanded tensions agree within 0.15 N RMS."""
    assert sim1[1]["tension_meas_cmd_rms"] < 0.15


def test_sim2_payload_holds_while_team_shrinks_then_blooms(sim2) -> None:
    """Fig. 4: drift < 1 cm and 1°; taut cables (1 %); radius falls, then grows back."""
    ts, m = sim2
    assert m["payload_drift_cm"] < 1.0
    assert m["payload_rot_max_deg"] < 1.0
    assert m["cable_length_dev_max_rel"] < 0.01
    t, radius = ts["t"], ts["formation_radius"]
    shrunk = radius[np.searchsorted(t, 7.5)]
    assert shrunk < radius[0] - 0.1  # shrink phase (1–7 s, α > 0)
    assert radius[-1] > shrunk + 0.1  # bloom phase (8–14 s, α < 0)
    in_shrink = (t > 1.5) & (t < 6.5)
    assert np.all(np.diff(radius[in_shrink]) < 0)


def test_experiment_follows_the_joypad_in_xy() -> None:
    """Fig. 6b: the 4-drone x–y task follows the scripted joypad reference."""
    ts = run_scenario(load_scenario("paper_experiment"))
    m = scenario_metrics(ts)
    assert m["stable"] == 1.0
    assert m["payload_task_pos_rms_cm"] < 2.0
    assert np.ptp(ts["payload_pos_ref"][:, 0]) > 1.0  # the pilot moved it over a metre


def test_reproduce_cli_writes_timeseries_metrics_plots_and_video(tmp_path: Path) -> None:
    """``rcdpr-reproduce`` writes the npz with the documented keys, metrics, PNGs and an MP4."""
    out = tmp_path / "exp"
    cmd = [
        sys.executable,
        "-m",
        "rcdpr_train.cli",
        "paper_experiment",
        "--out",
        str(out),
        "--duration",
        "2",
        "--video",
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    ts = np.load(out / "timeseries.npz")
    T = ts["t"].shape[0]
    m = ts["attach_points"].shape[0]
    shapes = {
        "payload_pos": (T, 3),
        "payload_pos_ref": (T, 3),
        "payload_quat": (T, 4),
        "payload_quat_ref": (T, 4),
        "drone_pos": (T, m, 3),
        "drone_pos_ref": (T, m, 3),
        "tension_cmd": (T, m),
        "tension_meas": (T, m),
        "tension_cmd_no_td": (T, m),
        "attach_points": (m, 3),
        "cable_length": (m,),
        "t_min": (),
        "t_max": (),
    }
    for key, shape in shapes.items():
        assert ts[key].shape == shape, key
    assert T == 40  # 2 s at 20 Hz
    assert set(json.loads((out / "metrics.json").read_text())) >= {"payload_task_pos_rms_cm"}
    assert len(list(out.glob("*.png"))) >= 7
    assert (out / "paper_experiment.mp4").stat().st_size > 10_000


def test_reproduce_cli_unknown_scenario_is_a_one_line_error(tmp_path: Path) -> None:
    """A wrong name exits 2 with a message listing the available scenarios."""
    proc = subprocess.run(
        [sys.executable, "-m", "rcdpr_train.cli", "nope", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "available" in proc.stderr and "paper_sim1" in proc.stderr


def test_reproduce_writes_only_under_out_whatever_the_scenario_paths(tmp_path: Path) -> None:
    """Scenario names given as paths (relative with '..', absolute) get folders named by
    their stem inside ``--out``; nothing is written beside the scenario files."""
    from rcdpr_env.config import config_dir

    scenarios = tmp_path / "scenarios"
    shutil.copytree(config_dir() / "scenarios", scenarios)
    work = tmp_path / "work"
    work.mkdir()
    before = sorted(p.name for p in scenarios.iterdir())
    cmd = [
        sys.executable,
        "-m",
        "rcdpr_train.cli",
        "../scenarios/paper_sim2.yaml",
        str(scenarios / "paper_experiment.yaml"),
        "--out",
        "A/B",
        "--duration",
        "1.5",
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300, cwd=work)
    assert sorted(p.name for p in scenarios.iterdir()) == before
    assert sorted(p.name for p in (work / "A" / "B").iterdir()) == [
        "paper_experiment",
        "paper_sim2",
    ]
    assert sorted(p.name for p in work.iterdir()) == ["A"]
    assert sorted(p.name for p in (work / "A").iterdir()) == ["B"]


def _reproduce(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "rcdpr_train.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=cwd)


def test_reproduce_reads_override_values_as_yaml_and_reports_bad_input_in_one_line(
    tmp_path: Path,
) -> None:
    ok = _reproduce(
        "paper_sim1", "--out", "a", "--duration", "1.5", "-o", "task_dofs=[x, y, z]", cwd=tmp_path
    )
    assert ok.returncode == 0, ok.stderr
    (tmp_path / "bad.yaml").write_text("scenario: {a: [1\n")
    for args, needle in (
        (["paper_sim1", "-o", "task_dofs=[x,"], "system.task_dofs: unreadable value"),
        (["./bad.yaml"], "unreadable YAML"),
        (["paper_sim1", "--duration", "inf"], "scenario.duration: must be finite"),
        (["paper_sim1", "--duration", "0.5"], "too short for the metrics"),
    ):
        proc = _reproduce(*args, "--out", "b", cwd=tmp_path)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, proc.stderr
        assert lines[0].startswith("rcdpr-reproduce: error: ") and needle in lines[0], lines[0]
