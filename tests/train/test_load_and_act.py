"""``examples/load_and_act.py``: a run folder used with numpy + stable-baselines3 +
rcdpr_env alone acts exactly as :class:`rcdpr_agents.learned.LearnedPolicy` does."""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

import numpy as np
import pytest

from rcdpr_agents.learned import LearnedPolicy
from rcdpr_train.report.evaluate import evaluate
from tests.train.train_cli_testlib import REPO, Run, run_in_repo

EXAMPLE = REPO / "examples" / "load_and_act.py"


def _example() -> ModuleType:
    spec = importlib.util.spec_from_file_location("load_and_act", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
@pytest.mark.cli
@pytest.mark.parametrize("fixture", ["shared_run", "single_run"])
def test_the_example_acts_as_the_learned_policy(
    fixture: str, request: pytest.FixtureRequest
) -> None:
    """Shared policy (8 drones, per-drone normalisation) and team policy (trained with
    ``env.num_drones=4``, flat normalisation): the same actions, bit for bit, on every
    observation of the example's episode, and the same episode as ``evaluate``."""
    run: Run = request.getfixturevalue(fixture)
    episode = _example().play_episode(run.run_dir, seed=5)
    policy = LearnedPolicy.load(run.run_dir)
    assert episode.actions and len(episode.actions) == len(episode.observations)
    for obs, actions in zip(episode.observations, episode.actions, strict=True):
        np.testing.assert_array_equal(actions, policy.act(obs, core=None))
    # the example built the env of the run's config (a team policy for 4 drones fits no other)
    assert episode.observations[0].shape[0] == (8 if fixture == "shared_run" else 4)
    (stats,) = evaluate(policy, policy.task or "balance", {}, 1, 5)
    assert stats.steps == len(episode.actions)
    assert stats.total_reward == pytest.approx(episode.reward, rel=1e-9, abs=1e-9)


@pytest.mark.slow
@pytest.mark.cli
def test_the_example_script_needs_neither_agents_nor_train(shared_run: Run) -> None:
    """Run as a script it prints the episode reward, importing nothing from the repository
    but ``rcdpr_env``."""
    code = (
        "import runpy, sys\n"
        f"sys.argv = ['load_and_act.py', {str(shared_run.run_dir)!r}, '--seed', '5']\n"
        "try:\n"
        f"    runpy.run_path({str(EXAMPLE)!r}, run_name='__main__')\n"
        "except SystemExit as exit:\n"
        "    assert not exit.code, exit.code\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('agents', 'train')))\n"
    )
    result = run_in_repo([sys.executable, "-c", code])
    assert result.returncode == 0, result.stderr[-3000:]
    lines = result.stdout.strip().splitlines()
    assert "episode reward" in lines[-2] and "(seed 5)" in lines[-2]
    assert lines[-1] == "[]"
