"""The RLlib engine (``engine: rllib``) on a two-node Ray cluster on loopback.

Runs in ``.venv-rllib`` (``make test-rllib``, part of ``make test``); the main venv, which
has no Ray, skips it. A head node and a worker node with one CPU each start on
127.0.0.1 (``ray.cluster_utils.Cluster``); ``rcdpr-train --address`` trains the shared
policy with one env runner on each node for 2 iterations, a longer target then resumes
it from its checkpoint, and ``rcdpr-eval`` evaluates it beside a baseline. Everything
stops at the end of the module; no new socket listens beyond loopback.
"""

from __future__ import annotations

import csv
import ipaddress
import json
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

pytest.importorskip("ray", reason="RLlib runs in its own venv: make test-rllib")

from ray.cluster_utils import Cluster

from rcdpr_agents.learned import LearnedPolicy
from tests.train.train_cli_testlib import (
    REPO,
    TIMEOUT_S,
    assert_ok,
    assert_one_line_error,
    cli_command,
    cli_env,
    snapshot,
)

DRONES = 4
ENV_STEPS_PER_ITERATION = 200  # n_steps 100 x 2 envs
SLOTS_PER_ITERATION = ENV_STEPS_PER_ITERATION * DRONES


def _listeners() -> set[str]:
    """Local addresses of the listening TCP sockets (``ss -ltn``)."""
    out = subprocess.run(["ss", "-ltnH"], capture_output=True, text=True, check=True).stdout
    return {line.split()[3] for line in out.splitlines() if line.strip()}


def run_cli(command: str, *args: object) -> subprocess.CompletedProcess:
    """``rcdpr_train.cli COMMAND ARGS`` as a driver of the loopback cluster: Ray replaces a
    loopback address by the machine's own IP unless told that this host is the whole
    cluster (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``: the local node's IP is 127.0.0.1)."""
    env = {**cli_env(), "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    return subprocess.run(
        cli_command(command, *args),
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )


def _is_loopback(address: str) -> bool:
    """``127.0.0.1:80``, ``[::1]:80`` or ``[::ffff:127.0.0.1]:80``."""
    ip = ipaddress.ip_address(address.rsplit(":", 1)[0].strip("[]"))
    mapped = getattr(ip, "ipv4_mapped", None)
    return ip.is_loopback or (mapped is not None and mapped.is_loopback)


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    before = _listeners()
    head = {"num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False}
    nodes = Cluster(initialize_head=True, head_node_args=head)
    try:
        nodes.add_node(num_cpus=1, node_ip_address="127.0.0.1")
        nodes.wait_for_nodes()
        opened = _listeners() - before
        assert opened, "the cluster opened no socket"
        beyond = sorted(a for a in opened if not _is_loopback(a))
        assert not beyond, f"Ray listens beyond loopback: {beyond}"
        yield nodes
    finally:
        nodes.shutdown()


def _config(tmp_path: Path, total: int, **rllib: object) -> Path:
    train = {
        "task": "balance",
        "mode": "shared",
        "algo": "mappo",
        "engine": "rllib",
        "env": {"num_drones": DRONES, "action_mode": "offset"},
        "total_timesteps": total,
        "n_envs": 2,
        "checkpoint_every": SLOTS_PER_ITERATION,
        "eval_episodes": 0,
        "normalize_reward": False,
        "rllib": {"num_env_runners": 2, **rllib},
        "ppo": {
            "n_steps": 100,
            "batch_size": 200,
            "n_epochs": 1,
            "policy_kwargs": {"net_arch": [16]},
        },
    }
    path = tmp_path / "rllib.yaml"
    path.write_text(yaml.safe_dump({"train": train}))
    return path


def _progress_steps(run_dir: Path) -> list[int]:
    with open(run_dir / "tb" / "progress.csv") as fh:
        return [int(float(row["time/total_timesteps"])) for row in csv.DictReader(fh)]


@pytest.fixture(scope="module")
def trained(cluster: Cluster, tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp_path = tmp_path_factory.mktemp("rllib")
    run_dir = tmp_path / "run"
    config = _config(tmp_path, 2 * SLOTS_PER_ITERATION)
    result = run_cli(
        "train", "--config", config, "--run-dir", run_dir, "--address", cluster.address
    )
    assert_ok(result)
    return run_dir


def test_two_iterations_with_env_runners_on_both_nodes(trained: Path) -> None:
    assert _progress_steps(trained) == [SLOTS_PER_ITERATION, 2 * SLOTS_PER_ITERATION]
    placement = json.loads((trained / "cluster.json").read_text())
    assert len(placement["env_runner_nodes"]) == 2 and placement["nodes"] == 2
    latest = json.loads((trained / "checkpoints" / "latest.json").read_text())
    assert latest["step"] == 2 * SLOTS_PER_ITERATION
    assert (trained / "checkpoints" / latest["model"] / "learner_group").is_dir()
    tags = {p.name for p in (trained / "tb").iterdir()}
    assert any(name.startswith("events.out.tfevents") for name in tags)


def test_resume_continues_from_the_checkpoint(
    cluster: Cluster, trained: Path, tmp_path: Path
) -> None:
    run_dir = tmp_path / "run"
    subprocess.run(["cp", "-r", str(trained), str(run_dir)], check=True)
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    config["train"]["total_timesteps"] = 3 * SLOTS_PER_ITERATION  # a longer target
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config))
    assert_ok(run_cli("train", "--resume", run_dir, "--address", cluster.address))
    steps = _progress_steps(run_dir)
    assert steps == [SLOTS_PER_ITERATION * k for k in (1, 2, 3)]
    again = run_cli("train", "--resume", run_dir, "--address", cluster.address)
    assert_ok(again)
    assert '"status": "already complete"' in again.stdout


def test_rcdpr_eval_evaluates_the_run_beside_a_baseline(trained: Path, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    result = run_cli(
        "eval", "--policy", trained, "--policy", "fixed-frame", "--episodes", 1, "--out", out
    )
    assert_ok(result)
    policies = json.loads((out / "results.json").read_text())["policies"]
    assert list(policies) == ["run", "fixed-frame"]
    assert policies["run"]["episodes"] == 1 and policies["run"]["steps_mean"] > 0


def test_per_drone_policies(cluster: Cluster, tmp_path: Path) -> None:
    """``rllib.policies: per_drone``: a module per drone, each acting for its own drone."""
    run_dir = tmp_path / "run"
    config = _config(tmp_path, SLOTS_PER_ITERATION, policies="per_drone")
    assert_ok(
        run_cli("train", "--config", config, "--run-dir", run_dir, "--address", cluster.address)
    )
    latest = json.loads((run_dir / "checkpoints" / "latest.json").read_text())
    modules = run_dir / "checkpoints" / latest["model"] / "learner_group" / "learner" / "rl_module"
    assert sorted(p.name for p in modules.iterdir() if p.is_dir()) == [
        f"drone_{i}" for i in range(DRONES)
    ]
    result = run_cli("eval", "--policy", run_dir, "--episodes", 1, "--out", tmp_path / "eval")
    assert_ok(result)


def test_a_corrupt_checkpoint_index_is_a_one_line_error(trained: Path, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    subprocess.run(["cp", "-r", str(trained), str(run_dir)], check=True)
    (run_dir / "checkpoints" / "latest.json").write_text('{"step": 5, "model": "../../x"}')
    result = run_cli("eval", "--policy", run_dir, "--episodes", 1, "--out", tmp_path / "e")
    assert result.returncode == 2 and "corrupt checkpoint index" in result.stderr


def test_resume_refuses_a_config_edited_since_the_checkpoint(trained: Path, tmp_path: Path) -> None:
    """Before Ray starts: the checkpoint's record names the settings it was trained with."""
    run_dir = tmp_path / "run"
    subprocess.run(["cp", "-r", str(trained), str(run_dir)], check=True)
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    config["train"]["env"]["num_drones"] = DRONES + 2
    config["train"]["rllib"]["policies"] = "per_drone"
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config))
    before = snapshot(run_dir)
    result = run_cli("train", "--resume", run_dir)
    # RLlib's import logs a deprecation warning on stderr: the error is the line of ours
    ours = [line for line in result.stderr.splitlines() if line.startswith("rcdpr-train:")]
    assert_one_line_error(
        (result.returncode, "\n".join(ours)),
        "rcdpr-train",
        "train.env.num_drones is 6, was 4",
        "train.rllib.policies",
    )
    assert snapshot(run_dir) == before


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_a_signal_saves_a_checkpoint_and_resume_finishes(
    cluster: Cluster, tmp_path: Path, signum: int
) -> None:
    """Ctrl-C (SIGINT) or ``kill`` (SIGTERM, which Ray's own handler would turn into an
    exit without a checkpoint) after the first checkpoint: exit 130 with a checkpoint at
    the step reached, which rcdpr-eval's loader takes as the run's policy; ``--resume``
    then trains to the target."""
    run_dir = tmp_path / "run"
    config = _config(tmp_path, 50 * SLOTS_PER_ITERATION)
    command = cli_command(
        "train", "--config", config, "--run-dir", run_dir, "--address", cluster.address
    )
    env = {**cli_env(), "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    proc = subprocess.Popen(
        command, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + TIMEOUT_S
        while not (run_dir / "checkpoints" / "latest.json").exists():
            assert proc.poll() is None and time.monotonic() < deadline, "no checkpoint"
            time.sleep(0.2)
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, f"{stdout}\n{stderr}"
    assert "interrupted (checkpoint saved; continue with --resume)" in stdout
    assert "Traceback" not in stderr, stderr
    step = json.loads((run_dir / "checkpoints" / "latest.json").read_text())["step"]
    assert SLOTS_PER_ITERATION <= step < 50 * SLOTS_PER_ITERATION
    assert _progress_steps(run_dir)[-1] <= step  # the last row: the last whole iteration
    policy = LearnedPolicy.load(run_dir)
    assert policy.task == "balance"
    config_data = yaml.safe_load((run_dir / "config.yaml").read_text())
    config_data["train"]["total_timesteps"] = step + SLOTS_PER_ITERATION  # finish soon
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config_data))
    assert_ok(run_cli("train", "--resume", run_dir, "--address", cluster.address))
    assert _progress_steps(run_dir)[-1] >= step + SLOTS_PER_ITERATION
