"""``rcdpr-export``: every kind of run becomes one ONNX actor that onnxruntime runs to the
actions :class:`~rcdpr_agents.learned.LearnedPolicy` (what ``rcdpr-eval`` acts with)
gives, within 1e-5, on observations of the env; its sidecar describes it; bad input is a
one-line error and writes nothing."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import shutil
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
import yaml

from rcdpr_agents.learned import LearnedPolicy
from rcdpr_agents.linear import LinearModel, feature_count
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.observations import observation_structure
from rcdpr_train.apps.export import (
    TOLERANCE,
    ExportError,
    actor_module,
    check,
    export,
    onnx_bytes,
)
from rcdpr_train.cli import export_main
from rcdpr_train.config import load_train_config
from rcdpr_train.engines.ppo import train
from tests.train.train_cli_testlib import (
    REPO,
    TINY_SHARED_CONFIG,
    assert_one_line_error,
    console_script,
    run_in_repo,
    snapshot,
)

onnxruntime = pytest.importorskip("onnxruntime", reason="the export extra (in the main venv)")

POLICIES = REPO / "policies"

SHIPPED = {
    "balance_shared": "PPO shared",
    "formation_shared": "PPO shared",
    "balance_mappo": "MAPPO",
    "formation_mappo": "MAPPO",
    "gap_mappo": "MAPPO",
    "unknown_load_mappo": "MAPPO",
    "gusts_mappo": "MAPPO",
    "formation_ars": "ARS on a law",
    "formation_ars_radius": "ARS on a law",
    "formation_ars_gentle": "ARS on a law",
    "formation_mappo_radius": "ARS on a trained run",
    "formation_ars_mappo": "ARS on a trained run",
}
"""Every shipped run and its kind."""

PPO_WIDE = {
    **TINY_SHARED_CONFIG["ppo"],
    "policy_kwargs": {"net_arch": [16], "ortho_init": False},
}
"""A tiny PPO whose action layer starts at PyTorch's default scale, not SB3's 0.01 (whose
actions would be too small for a difference in the export to show)."""

TINY_NETWORKS: dict[str, dict[str, Any]] = {
    "ppo-normalised": {**TINY_SHARED_CONFIG, "normalize_obs": True, "ppo": PPO_WIDE},
    "ppo-single": {
        **TINY_SHARED_CONFIG,
        "mode": "single",
        "normalize_obs": True,
        "env": {"num_drones": 4},
        "total_timesteps": 64,
        "checkpoint_every": 64,
        "ppo": {**PPO_WIDE, "batch_size": 32},
    },
    "mappo-normalised": {
        **TINY_SHARED_CONFIG,
        "algo": "mappo",
        "normalize_obs": True,
        "ppo": PPO_WIDE,
    },
    "ppo-sde-squashed": {
        **TINY_SHARED_CONFIG,
        "ppo": {
            **PPO_WIDE,
            "use_sde": True,
            "policy_kwargs": {**PPO_WIDE["policy_kwargs"], "squash_output": True},
        },
    },
    "sac": {
        **{k: v for k, v in TINY_SHARED_CONFIG.items() if k != "ppo"},
        "algo": "sac",
        "normalize_reward": False,
        "sac": {"learning_starts": 64, "buffer_size": 512, "batch_size": 32},
    },
}
"""Kinds no shipped run has (normalised observations, a team policy, gSDE with a squashed
mean, SAC), trained for a few updates."""

TINY_LINEAR: dict[str, tuple[str, str | None, int]] = {
    "ars-harmonics": ("formation", None, 4),
    "ars-tension-law": ("balance", "tension-feedback", 0),
}
"""ARS runs no shipped run is (task, residual, harmonics), with random weights."""


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The :data:`TINY_NETWORKS` and :data:`TINY_LINEAR` run folders."""
    root = tmp_path_factory.mktemp("tiny-runs")
    runs = {}
    for name, config in TINY_NETWORKS.items():
        assert train(load_train_config(config), root / name, progress_bar=False)
        runs[name] = root / name
    rng = np.random.default_rng(7)
    for name, (task, residual, harmonics) in TINY_LINEAR.items():
        folder = root / name
        folder.mkdir()
        config = {"task": task, "mode": "shared", "algo": "ars", "residual": residual}
        (folder / "config.yaml").write_text(yaml.safe_dump({"train": config}))
        weights = rng.normal(0.0, 0.3, (2, feature_count(36, harmonics)))
        LinearModel(weights, harmonics=harmonics).save(folder / "model.npz")
        runs[name] = folder
    return runs


def _observations(policy: LearnedPolicy, seed: int, steps: int) -> list[np.ndarray]:
    """The team's observations along ``steps`` steps of the policy's episode in its
    training env, each also with noise added (states off the policy's path)."""
    core = TransportCore(policy.task, **policy.env_overrides)
    rng = np.random.default_rng(seed)
    try:
        obs, _ = core.reset(np.random.default_rng(seed))
        policy.reset(core, seed)
        seen = []
        for _ in range(steps):
            seen += [obs, (obs + rng.normal(0.0, 1.0, obs.shape)).astype(np.float32)]
            outcome = core.step(policy.act(obs, core))
            if outcome.terminated:
                break
            obs = outcome.observations
        return seen
    finally:
        core.close()


def _max_difference(run_dir: Path, out: Path) -> float:
    """Largest difference between onnxruntime's actions of the exported ``out`` and the
    run's own, on 2 x 40 observations of seed 1000 (never the export's own check seed)."""
    policy = LearnedPolicy.load(run_dir)
    team = json.loads(out.with_suffix(".json").read_text())["input"]["rows"] == "team"
    session = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    worst = 0.0
    core = TransportCore(policy.task, **policy.env_overrides)  # for the laws' max_rate
    try:
        for obs in _observations(policy, 1000, 40):
            m = obs.shape[0]
            (actions,) = session.run(
                ["actions"], {"observations": obs.reshape(1, -1) if team else obs}
            )
            assert actions.dtype == np.float32
            assert actions.shape == ((1, 2 * m) if team else (m, 2))
            expected = policy.act(obs, core)
            worst = max(worst, float(np.abs(actions.reshape(m, 2) - expected).max()))
    finally:
        core.close()
    return worst


ONE_OF_EACH_KIND = ("balance_shared", "gap_mappo", "formation_ars_gentle", "formation_ars_mappo")
"""The shipped run of each kind the fast tests export (make test exports all)."""


def test_every_shipped_run_is_exported() -> None:
    """A run shipped in ``policies/`` (not the benchmark's seeds) is in :data:`SHIPPED`."""
    on_disk = {path.parent.name for path in POLICIES.glob("*/config.yaml")}
    assert on_disk == set(SHIPPED)


@pytest.mark.parametrize(
    "name",
    [
        name if name in ONE_OF_EACH_KIND else pytest.param(name, marks=pytest.mark.slow)
        for name in sorted(SHIPPED)
    ],
)
def test_a_shipped_run_exports_to_its_actions(name: str, tmp_path: Path) -> None:
    out = tmp_path / f"{name}.onnx"
    assert export_main([str(POLICIES / name), "--onnx", str(out)]) == 0
    worst = _max_difference(POLICIES / name, out)
    print(f"{SHIPPED[name]} ({name}): max |onnx - LearnedPolicy| = {worst:.3g}")
    assert worst <= TOLERANCE


@pytest.mark.parametrize("name", [*TINY_NETWORKS, *TINY_LINEAR])
def test_a_kind_no_shipped_run_has_exports_to_its_actions(
    name: str, tiny_runs: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / f"{name}.onnx"
    export(tiny_runs[name], out)
    worst = _max_difference(tiny_runs[name], out)
    print(f"{name}: max |onnx - LearnedPolicy| = {worst:.3g}")
    assert worst <= TOLERANCE


def test_the_sidecar_says_what_goes_in_and_what_comes_out(
    tiny_runs: dict[str, Path], tmp_path: Path
) -> None:
    """Per-agent rows for a shared policy (MAPPO's actor reads the drone's own observation
    alone), flat team rows for a single one; the observation layout, the action interface
    and the env settings of the run's config; the package version; the check it passed."""
    out = tmp_path / "gap.onnx"
    described = export(POLICIES / "gap_mappo", out)
    assert json.loads((tmp_path / "gap.json").read_text()) == described
    shipped = yaml.safe_load((POLICIES / "gap_mappo" / "config.yaml").read_text())["train"]
    core = TransportCore("gap", **shipped["env"])
    assert described["input"] == {
        "name": "observations",
        "dtype": "float32",
        "shape": ["batch", 36],
        "rows": "agent",
        "num_drones": core.num_agents,
        "obs_dim": 36,
        "observation_structure": observation_structure(core.task.neighbours),
    }
    assert sum(described["input"]["observation_structure"].values()) == 36
    assert described["output"]["shape"] == ["batch", 2]
    interface = described["action_interface"]
    assert interface["action_mode"] == "offset" and interface["max_offset"] == 0.8
    assert interface["max_rate"] == core.task.max_rate
    assert interface["action_frame"] == core.task.action_frame
    assert interface["step_dt"] == core.step_dt
    core.close()
    assert described["env"] == {"task": "gap", "overrides": shipped["env"]}
    assert described["run"] == {"algo": "mappo", "mode": "shared", "residual": None}
    assert described["rcdpr_env_version"] == importlib.metadata.version("rcdpr-env")
    assert 0 <= described["check"]["max_abs_diff"] <= TOLERANCE
    assert described["check"]["steps"] > 0

    team = export(tiny_runs["ppo-single"], tmp_path / "team.onnx")
    assert team["input"]["rows"] == "team" and team["input"]["num_drones"] == 4
    assert team["input"]["shape"] == ["batch", 4 * 36]
    assert team["output"]["shape"] == ["batch", 8]
    assert team["env"] == {"task": "balance", "overrides": {"num_drones": 4}}


def test_an_export_that_does_not_act_as_the_run_is_refused() -> None:
    """The check before writing: the actor of ``formation_ars`` passed off as that of
    ``formation_ars_gentle`` (the same law, other weights) fails it, naming the difference."""
    gentle = LearnedPolicy.load(POLICIES / "formation_ars_gentle")
    other = LearnedPolicy.load(POLICIES / "formation_ars")
    core = TransportCore("formation", **gentle.env_overrides)
    try:
        model = onnx_bytes(actor_module(other, core), core.obs_dim)
        with pytest.raises(ExportError, match=r"differs from the run's policy by [0-9.e-]+ \(more"):
            check(model, gentle, core, team=False)
    finally:
        core.close()


def _refused(argv: list[Any], capsys: pytest.CaptureFixture[str], *needles: str) -> str:
    code = export_main([str(a) for a in argv])
    return assert_one_line_error((code, capsys.readouterr().err), "rcdpr-export", *needles)


def test_what_is_not_a_run_folder_is_refused_and_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out" / "policy.onnx"
    empty = tmp_path / "empty"
    empty.mkdir()
    (tmp_path / "a-file").write_text("not a run")
    _refused([tmp_path / "missing", "--onnx", out], capsys, "missing", "not a run folder")
    _refused([tmp_path / "a-file", "--onnx", out], capsys, "a-file", "not a run folder")
    _refused([empty, "--onnx", out], capsys, "empty", "not a run folder")
    bare = tmp_path / "bare.zip"
    shutil.copy(POLICIES / "balance_shared" / "model.zip", bare)
    _refused([bare, "--onnx", out], capsys, "bare.zip", "not a run folder")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("source", "broken", "needle"),
    [
        ("balance_shared", "model.zip", "cannot load policy"),
        ("formation_ars", "model.npz", "not a linear policy"),
        ("balance_mappo", "obs_norm.npz", "unreadable normalisation"),
        ("balance_shared", "config.yaml", "config.yaml"),
    ],
)
def test_a_corrupt_run_is_refused_and_nothing_written(
    source: str, broken: str, needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    shutil.copytree(POLICIES / source, run)
    (run / broken).write_bytes(b"train: [not, a: run" if broken == "config.yaml" else b"PK\x03")
    out = tmp_path / "out"
    out.mkdir()
    _refused([run, "--onnx", out / "policy.onnx"], capsys, needle)
    assert not any(out.iterdir())


def test_an_unwritable_or_unfit_output_is_refused_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Under a regular file (what root cannot write either), onto a folder, or not an
    ``.onnx`` name; an earlier export there is left as it was."""
    run = POLICIES / "formation_ars"
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    _refused([run, "--onnx", blocker / "p.onnx"], capsys, "--onnx", "cannot write there")
    assert blocker.read_text() == "not a folder"
    out = tmp_path / "out"
    export(run, out / "earlier.onnx")
    before = snapshot(out)
    (out / "taken.onnx").mkdir()
    _refused([run, "--onnx", out / "taken.onnx"], capsys, "taken.onnx", "is a folder")
    (out / "taken.onnx").rmdir()
    (out / "sidecar.json").mkdir()
    _refused([run, "--onnx", out / "sidecar.onnx"], capsys, "sidecar.json", "is a folder")
    (out / "sidecar.json").rmdir()
    _refused([run, "--onnx", out / "earlier.txt"], capsys, "earlier.txt", "must end in .onnx")
    assert snapshot(out) == before


@pytest.mark.slow
@pytest.mark.cli
def test_the_console_script_exports_and_fails_in_one_line(tmp_path: Path) -> None:
    script = console_script("rcdpr-export")
    assert script is not None, "rcdpr-export is not installed beside this interpreter"
    out = tmp_path / "balance.onnx"
    result = run_in_repo([str(script), "policies/balance_mappo", "--onnx", str(out)])
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"rcdpr-export: wrote {out} and {out.with_suffix('.json')}")
    assert out.is_file() and out.with_suffix(".json").is_file()
    result = run_in_repo([str(script), str(tmp_path / "nowhere"), "--onnx", str(out)])
    assert_one_line_error(result, "rcdpr-export", "not a run folder")


def test_an_rllib_run_is_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Its policy is an RLlib module, which rcdpr-export does not take apart."""
    rllib = tmp_path / "rllib"
    rllib.mkdir()
    config = {"task": "balance", "mode": "shared", "engine": "rllib"}
    (rllib / "config.yaml").write_text(yaml.safe_dump({"train": config}))
    out = tmp_path / "out"
    out.mkdir()
    _refused([rllib, "--onnx", out / "p.onnx"], capsys, "engine: rllib", "not exported")
    assert not any(out.iterdir())


EXAMPLE = REPO / "examples" / "act_with_onnx.py"


def _example() -> ModuleType:
    spec = importlib.util.spec_from_file_location("act_with_onnx", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["formation_ars_mappo", "ppo-single"])
def test_the_example_acts_as_the_run(name: str, tiny_runs: dict[str, Path], tmp_path: Path) -> None:
    """``examples/act_with_onnx.py`` on the export of a residual on MAPPO (each drone runs
    its own row) and of a team policy (4 drones, one flat row): on every observation of
    its episode, the run's own actions within 1e-5."""
    run_dir = tiny_runs.get(name, POLICIES / name)
    out = tmp_path / "policy.onnx"
    export(run_dir, out)
    episode = _example().play_episode(out, seed=5)
    policy = LearnedPolicy.load(run_dir)
    core = TransportCore(policy.task, **policy.env_overrides)
    try:
        assert episode.actions and len(episode.actions) == len(episode.observations)
        assert episode.observations[0].shape == (core.num_agents, core.obs_dim)
        for obs, actions in zip(episode.observations, episode.actions, strict=True):
            assert np.abs(actions - policy.act(obs, core)).max() <= TOLERANCE
    finally:
        core.close()


@pytest.mark.slow
@pytest.mark.cli
def test_the_example_script_needs_neither_torch_nor_the_repository(tmp_path: Path) -> None:
    """Run as a script it prints the episode reward, importing onnxruntime, numpy and
    ``rcdpr_env``, and neither PyTorch, stable-baselines3 nor this repository's agents/
    and train/."""
    out = tmp_path / "gap.onnx"
    export(POLICIES / "gap_mappo", out)
    code = (
        "import runpy, sys\n"
        f"sys.argv = ['act_with_onnx.py', {str(out)!r}, '--seed', '5']\n"
        "try:\n"
        f"    runpy.run_path({str(EXAMPLE)!r}, run_name='__main__')\n"
        "except SystemExit as exit:\n"
        "    assert not exit.code, exit.code\n"
        "tops = {m.split('.')[0] for m in sys.modules}\n"
        "banned = {'torch', 'stable_baselines3', 'agents', 'train', 'rcdpr_agents', "
        "'rcdpr_train'}\n"
        "print(sorted(tops & banned), 'onnxruntime' in tops)\n"
    )
    result = run_in_repo([sys.executable, "-c", code])
    assert result.returncode == 0, result.stderr[-3000:]
    lines = result.stdout.strip().splitlines()
    assert "episode reward" in lines[-2] and "(seed 5)" in lines[-2]
    assert lines[-1] == "[] True"


@pytest.mark.parametrize("missing", ["onnx", "onnxruntime"])
def test_without_the_export_extra_it_says_what_to_install(
    missing: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setitem(sys.modules, missing, None)  # as if not installed
    argv = [POLICIES / "formation_ars", "--onnx", tmp_path / "p.onnx"]
    _refused(argv, capsys, "export extra", missing, "pip install")
    assert not any(tmp_path.iterdir())
