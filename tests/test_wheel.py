"""The package as a user installs it: a wheel built from this checkout, installed into a
fresh venv outside the repository, makes and steps an env, ships its configs and runs
the CLIs, with import names of its own (``rcdpr_agents``, ``rcdpr_train``)."""

from __future__ import annotations

import hashlib
import os
import shutil
import site
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

from rcdpr_agents.learned import LearnedPolicy

REPO = Path(__file__).resolve().parents[1]


def _run(cmd: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    environ = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    result = subprocess.run(
        cmd, cwd=cwd, capture_output=True, text=True, env={**environ, **env}, timeout=900
    )
    assert result.returncode == 0, f"{cmd}\n{result.stdout}\n{result.stderr}"
    return result


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A wheel of this checkout's files (tracked and untracked, not ignored), built in a
    copy so that no stale ``build/`` of the checkout's can leak into it."""
    source, out = tmp_path_factory.mktemp("source"), tmp_path_factory.mktemp("dist")
    listed = _run(["git", "ls-files", "-co", "--exclude-standard", "-z"], REPO).stdout
    for name in filter(None, listed.split("\0")):
        if (REPO / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, source / name)
    pip_wheel = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    _run([*pip_wheel, "-w", str(out), str(source)], cwd=out)
    (path,) = out.glob("rcdpr_env-*.whl")
    return path


def test_wheel_holds_namespaced_packages_and_the_configs(wheel: Path) -> None:
    names = zipfile.ZipFile(wheel).namelist()
    tops = {name.split("/", 1)[0] for name in names if not name.split("/", 1)[0].endswith("-info")}
    assert tops == {"rcdpr_env", "rcdpr_agents", "rcdpr_train"}
    # every module of the checkout's packages, subpackages included (pyproject lists them)
    for folder, package in (("train", "rcdpr_train"), ("agents", "rcdpr_agents")):
        for module in (REPO / folder).rglob("*.py"):
            assert f"{package}/{module.relative_to(REPO / folder).as_posix()}" in names, module
    for config in ("tasks/balance.yaml", "systems/paper_sim.yaml", "train/demo.yaml"):
        assert f"rcdpr_env/configs/{config}" in names
    assert "rcdpr_env/configs/scenarios/paper_sim1.yaml" in names


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv outside the repository with the wheel installed (not editable); its
    ``bin/``. The dependencies come from this interpreter's site-packages (no download);
    its .pth files, among them the editable install of this checkout, are not processed."""
    env_dir = tmp_path_factory.mktemp("installed") / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    purelib = Path(
        _run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
            env_dir,
        ).stdout.strip()
    )
    (purelib / "deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    _run([str(python), "-m", "pip", "install", "--no-deps", "-q", str(wheel)], env_dir)
    return env_dir / "bin"


@pytest.mark.slow
@pytest.mark.cli
def test_wheel_installed_outside_the_repo_makes_envs_and_runs_the_clis(
    installed: Path, tmp_path: Path
) -> None:
    python = installed / "python"
    work = tmp_path / "elsewhere"
    work.mkdir()
    code = (
        "import gymnasium, numpy as np, rcdpr_env, rcdpr_agents, rcdpr_train\n"
        "from pathlib import Path\n"
        "from rcdpr_env.config import config_dir\n"
        "for module in (rcdpr_env, rcdpr_agents, rcdpr_train):\n"
        "    assert 'site-packages' in module.__file__, module.__file__\n"
        "assert config_dir() == Path(rcdpr_env.__file__).parent / 'configs', config_dir()\n"
        "env = gymnasium.make(rcdpr_env.ENV_ID, task='gap')\n"
        "obs, info = env.reset(seed=0)\n"
        "obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))\n"
        "par = rcdpr_env.parallel_env(task='formation')\n"
        "par.reset(seed=0)\n"
        "from rcdpr_agents.baselines import make_baseline\n"
        "make_baseline('shrink-bloom', 'gap')\n"
        "make_baseline('open-loop', 'balance')  # its schedule is package data\n"
        "try:\n"
        "    import agents\n"
        "except ModuleNotFoundError:\n"
        "    print('no top-level agents')\n"
        "print(obs.shape, float(reward) > 0)\n"
    )
    result = _run([str(python), "-c", code], work, MUJOCO_GL="egl")
    assert result.stdout.split("\n")[:2] == ["no top-level agents", "(288,) True"]
    scripts = ("rcdpr-train", "rcdpr-eval", "rcdpr-bench", "rcdpr-curves", "rcdpr-teleop")
    for script in (*scripts, "rcdpr-export"):
        assert f"usage: {script}" in _run([str(installed / script), "--help"], work).stdout
    _run(
        [str(installed / "rcdpr-reproduce"), "paper_sim1", "--duration", "2", "--out", "out"],
        work,
        MUJOCO_GL="egl",
    )
    assert any((work / "out").rglob("*.json")), sorted(p.name for p in (work / "out").rglob("*"))


@pytest.mark.slow
@pytest.mark.cli
def test_every_shipped_model_zip_loads_with_sb3s_own_loader_from_the_wheel(
    installed: Path, tmp_path: Path
) -> None:
    """``PPO.load(path)`` of stable-baselines3 itself, as the README has a user do, on
    every shipped ``policies/*/model.zip``, from outside the repository: each names a
    policy class the installed package has (the MAPPO ones ``rcdpr_agents.mappo``, which
    the load imports), with the weights the project's own safe loader reads."""
    zips = sorted((REPO / "policies").glob("*/model.zip"))
    assert len(zips) >= 5
    code = (
        "import hashlib, sys\n"
        "from stable_baselines3 import PPO\n"
        "for path in sys.argv[1:]:\n"
        "    policy = PPO.load(path, device='cpu').policy\n"
        "    digest = hashlib.sha256()\n"
        "    for tensor in policy.state_dict().values():\n"
        "        digest.update(tensor.numpy().tobytes())\n"
        "    print(type(policy).__module__, type(policy).__name__, digest.hexdigest())\n"
    )
    result = _run([str(installed / "python"), "-c", code, *map(str, zips)], tmp_path)
    lines = result.stdout.strip().splitlines()
    assert len(lines) == len(zips), result.stdout
    for path, line in zip(zips, lines, strict=True):
        policy = LearnedPolicy.load(path.parent).model.policy
        digest = hashlib.sha256()
        for tensor in policy.state_dict().values():
            digest.update(tensor.numpy().tobytes())
        expected = f"{type(policy).__module__} {type(policy).__name__} {digest.hexdigest()}"
        assert line == expected, path
