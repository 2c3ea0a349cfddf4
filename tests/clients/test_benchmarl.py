"""BenchMARL's MAPPO for one iteration on a cable-transport task (real run, no user code
beyond choosing the task). BenchMARL pins an older TorchRL than the ``interop`` extra and
needs torchvision, so this runs in a venv of its own (``make test-benchmarl``, part of
``make test``); the main suite skips it."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("benchmarl", reason="BenchMARL runs in its own venv: make test-benchmarl")

from benchmarl.algorithms import MappoConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig

from rcdpr_env.envs.scenes import task_names
from rcdpr_env.integrations.benchmarl import CableTransportTask

FRAMES = 200  # env steps in the iteration


def _config(folder: Path) -> ExperimentConfig:
    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_iters = 1
    cfg.max_n_frames = FRAMES
    cfg.on_policy_collected_frames_per_batch = FRAMES
    cfg.on_policy_n_envs_per_worker = 2
    cfg.on_policy_minibatch_size = 100
    cfg.on_policy_n_minibatch_iters = 1
    cfg.loggers = []
    cfg.evaluation = False
    cfg.render = False
    cfg.create_json = False
    cfg.checkpoint_interval = 0
    cfg.checkpoint_at_end = False
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.save_folder = str(folder)
    return cfg


@pytest.mark.filterwarnings("ignore::UserWarning", "ignore::DeprecationWarning")
def test_benchmarl_mappo_runs_an_iteration(tmp_path: Path) -> None:
    task = CableTransportTask.BALANCE.get_task(config={"num_drones": 4, "max_episode_steps": 50})
    experiment = Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=_config(tmp_path),
    )
    # The centralised critic sees the env's global state: 4 drones x 36 entries.
    assert experiment.test_env.observation_spec["state"].shape[-1] == 4 * 36
    experiment.run()
    assert experiment.n_iters_performed == 1
    assert experiment.total_frames == FRAMES


def test_tasks_are_the_envs_tasks() -> None:
    assert tuple(t.name.lower() for t in CableTransportTask) == task_names()
    with pytest.raises(ValueError, match="continuous actions only"):
        CableTransportTask.GAP.get_task().get_env_fun(1, False, 0, "cpu")


@pytest.mark.filterwarnings("ignore::UserWarning", "ignore::DeprecationWarning")
def test_the_benchmarl_tutorial_runs(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """``docs/tutorials/benchmarl_mappo.py``, one iteration of a tiny budget."""
    from tests.docs.docs_testlib import tutorial

    args = ["--frames", "200", "--frames-per-batch", "200", "--episode-steps", "50"]
    assert tutorial("benchmarl_mappo")([*args, "--out", str(tmp_path)]) == 0
    assert "1 iterations, 200 frames" in capsys.readouterr().out
