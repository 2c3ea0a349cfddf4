"""The trained policies shipped in ``policies/`` load, fit their task and do what docs/policies.md
says on a seed never used in training (the claims are checked, not only the loading)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from rcdpr_agents import FixedFrame, run_episode
from rcdpr_agents.baselines import make_baseline
from rcdpr_agents.learned import LearnedPolicy, policy_class
from rcdpr_env.envs.core import TransportCore
from rcdpr_train.config import TrainConfig, load_train_config
from tests.train.train_cli_testlib import stored_policy_class

POLICIES = Path(__file__).resolve().parents[2] / "policies"


@pytest.mark.parametrize(
    "name",
    [
        "balance_shared",
        "balance_mappo",
        "formation_shared",
        "formation_mappo",
        "gap_mappo",
        "formation_ars_mappo",
    ],
)
def test_shipped_policy_loads_and_acts_on_its_task(name: str) -> None:
    """Its config names its task; it is a shared policy whose spaces fit the task's env
    in its training configuration, and it returns bounded, deterministic actions."""
    folder = POLICIES / name
    config = yaml.safe_load((folder / "config.yaml").read_text())["train"]
    task = name.split("_")[0]
    assert config["task"] == task and config["mode"] == "shared"
    policy = LearnedPolicy.load(folder)
    assert policy.shared and policy.task == task
    assert policy.env_overrides.get("action_mode") == "offset"
    core = TransportCore(task, **policy.env_overrides)
    obs, _ = core.reset(np.random.default_rng(0))
    policy.reset(core, 0)
    actions = policy.act(obs, core)
    assert actions.shape == (core.num_agents, 2)
    assert np.all(np.abs(actions) <= 1.0)
    np.testing.assert_array_equal(actions, policy.act(obs, core))
    core.close()


@pytest.mark.parametrize("name", sorted(p.parent.name for p in POLICIES.glob("*/model.zip")))
def test_a_shipped_model_zip_names_the_installed_policy_class(name: str) -> None:
    """The policy class a shipped ``model.zip`` stores is the one this package builds it
    with, by the module path installed (``rcdpr_agents.mappo`` for MAPPO, not the
    ``train.mappo`` of the layout it was trained in), so ``PPO.load(path)`` of
    stable-baselines3 itself loads it (tests/test_wheel.py does, from the installed wheel)."""
    algo = yaml.safe_load((POLICIES / name / "config.yaml").read_text())["train"]["algo"]
    cls = policy_class(algo)
    assert stored_policy_class(POLICIES / name / "model.zip") == (cls.__module__, cls.__name__)


TRAINED = sorted(p.name for p in POLICIES.iterdir() if (p / "progress.csv").is_file())
"""The shipped policies made by one ``rcdpr-train`` run (the hand-made ones log none)."""

NOT_TRAINING = {"eval_baselines", "eval_every", "eval_episodes", "checkpoint_every", "vec_env"}
"""Settings that do not change what a run learns: what it is evaluated against and when,
how often it checkpoints, how its envs are stepped (the same trajectories either way)."""


@pytest.mark.parametrize("name", TRAINED)
def test_a_shipped_run_is_its_committed_config(name: str) -> None:
    """``rcdpr-train --config NAME`` (configs/train/NAME.yaml, seed and all) would train
    what ``policies/NAME`` holds: every setting that shapes the training is the same, and
    keys the run's config predates are at their defaults."""
    shipped = yaml.safe_load((POLICIES / name / "config.yaml").read_text())["train"]
    committed = load_train_config(name, []).to_dict()
    defaults = TrainConfig().to_dict()
    for key, value in committed.items():
        if key in NOT_TRAINING:
            continue
        assert shipped.get(key, defaults[key]) == value, key


@pytest.mark.slow
@pytest.mark.parametrize("name", ["balance_shared", "balance_mappo"])
def test_shipped_balance_policy_beats_eq29_on_a_held_out_seed(name: str) -> None:
    """Seed 1004 (an evaluation seed of the tables of docs/policies.md): the whole episode, a lower
    tension-balance cost and a higher reward than eq. (29), payload error within 1.5×."""
    policy = LearnedPolicy.load(POLICIES / name)
    learned = run_episode(TransportCore("balance", **policy.env_overrides), policy, 1004)
    fixed = run_episode(TransportCore("balance"), FixedFrame(), 1004)
    assert learned.steps == fixed.steps == 400 and learned.termination_reason is None
    assert learned.tension_balance_cost < 0.5 * fixed.tension_balance_cost
    assert learned.total_reward > fixed.total_reward + 100
    assert learned.mean_position_error < 1.5 * fixed.mean_position_error


@pytest.mark.slow
def test_shipped_gap_policy_passes_the_window_where_eq29_hits_it() -> None:
    """Seed 1004 (an evaluation seed; its window is 0.82 m half wide, the resting team
    1.13 m): the learned team passes and runs to the time limit, eq. (29) hits the wall."""
    policy = LearnedPolicy.load(POLICIES / "gap_mappo")
    learned = run_episode(TransportCore("gap", **policy.env_overrides), policy, 1004)
    fixed = run_episode(TransportCore("gap"), FixedFrame(), 1004)
    assert fixed.termination_reason == "wall_collision"
    assert learned.steps == 400 and learned.termination_reason is None
    assert learned.total_reward > fixed.total_reward + 100


@pytest.mark.parametrize("name", ["formation_ars", "formation_ars_gentle"])
def test_shipped_ars_policy_is_the_law_plus_its_linear_correction(name: str) -> None:
    """``policies/formation_ars`` and ``formation_ars_gentle``: a linear ``W`` shared by the
    drones on the radius-feedback law in the polar-rate interface; the action is
    ``clip(law + clip(W o), -1, 1)``."""
    policy = LearnedPolicy.load(POLICIES / name)
    assert policy.task == "formation" and policy.residual == "radius-feedback"
    assert policy.env_overrides == {"action_mode": "polar_rate"}
    core = TransportCore("formation", **policy.env_overrides)
    law = make_baseline("radius-feedback", "formation")
    obs, _ = core.reset(np.random.default_rng(0))
    policy.reset(core, 0)
    law.reset(core, 0)
    for _ in range(20):
        actions = policy.act(obs, core)
        correction = np.clip(np.asarray(obs, dtype=np.float64) @ policy.model.weights.T, -1, 1)
        expected = np.clip(law.act(obs, core) + correction, -1.0, 1.0)
        np.testing.assert_allclose(actions, expected, atol=1e-12)
        obs = core.step(actions).observations
    assert np.abs(policy.model.weights).max() > 0  # the search moved away from the law
    core.close()


@pytest.mark.slow
def test_shipped_ars_policy_beats_its_law_on_a_held_out_seed() -> None:
    """Seed 1004 (an evaluation seed): the whole episode, a higher reward than the law it
    corrects at nearly the law's formation error."""
    policy = LearnedPolicy.load(POLICIES / "formation_ars")
    learned = run_episode(TransportCore("formation", **policy.env_overrides), policy, 1004)
    law = run_episode(
        TransportCore("formation"), make_baseline("radius-feedback", "formation"), 1004
    )
    assert learned.steps == law.steps == 400 and learned.termination_reason is None
    assert learned.total_reward > law.total_reward + 30
    assert learned.mean_formation_error < 1.05 * law.mean_formation_error


@pytest.mark.slow
def test_shipped_formation_policy_beats_the_laws_on_a_held_out_seed() -> None:
    """``policies/formation_ars_gentle`` on seed 1004 (an evaluation seed): the whole
    episode, a higher reward and a lower formation error than the radius-feedback law and
    shrink/bloom, and a payload error within 1.5x shrink/bloom's (docs/policies.md)."""
    policy = LearnedPolicy.load(POLICIES / "formation_ars_gentle")
    learned = run_episode(TransportCore("formation", **policy.env_overrides), policy, 1004)
    laws = [
        run_episode(TransportCore("formation"), make_baseline(name, "formation"), 1004)
        for name in ("radius-feedback", "shrink-bloom")
    ]
    assert learned.steps == 400 and learned.termination_reason is None
    for law in laws:
        assert learned.total_reward > law.total_reward + 30
        assert learned.mean_formation_error < law.mean_formation_error
    assert learned.mean_position_error < 1.5 * laws[1].mean_position_error


def test_mappo_with_radius_feedback_is_mappo_plus_one_gain() -> None:
    """``policies/formation_mappo_radius`` (made by hand, the start of the
    formation_ars_mappo search): MAPPO's action plus ``clip(-2 (r - r*))`` on the polar
    channel, computed here from MAPPO loaded on its own and observation entry 23."""
    policy = LearnedPolicy.load(POLICIES / "formation_mappo_radius")
    mappo = LearnedPolicy.load(POLICIES / "formation_mappo")
    assert policy.residual == "policies/formation_mappo"
    assert policy.env_overrides == mappo.env_overrides
    weights = policy.model.weights
    assert weights[1, 23] == -2.0 and np.count_nonzero(weights) == 1
    core = TransportCore("formation", **policy.env_overrides)
    obs, _ = core.reset(np.random.default_rng(2))
    policy.reset(core, 2)
    for _ in range(20):
        actions = policy.act(obs, core)
        feedback = np.zeros_like(actions)
        feedback[:, 1] = np.clip(-2.0 * obs[:, 23].astype(np.float64), -1.0, 1.0)
        expected = np.clip(mappo.act(obs, core) + feedback, -1.0, 1.0)
        np.testing.assert_allclose(actions, expected, atol=1e-12)
        obs = core.step(actions).observations
    core.close()


def test_ars_with_more_radius_feedback_is_formation_ars_with_a_higher_law_gain() -> None:
    """``policies/formation_ars_radius`` (made by hand, the start of the
    formation_ars_gentle search): formation_ars's W but for ``W[1, 23]`` lowered by 1, so
    that, while the correction is within its clip, it acts as formation_ars's correction on
    the radius-feedback law at gain 2.5 instead of 2 (``a = -gain (r - r*) / max_rate``)."""
    policy = LearnedPolicy.load(POLICIES / "formation_ars_radius")
    source = LearnedPolicy.load(POLICIES / "formation_ars")
    assert policy.residual == source.residual == "radius-feedback"
    assert policy.env_overrides == source.env_overrides
    change = policy.model.weights - source.model.weights
    assert change[1, 23] == -1.0 and np.count_nonzero(change) == 1
    core = TransportCore("formation", **policy.env_overrides)
    law = make_baseline("radius-feedback", "formation", gain=2.5)
    obs, _ = core.reset(np.random.default_rng(3))
    policy.reset(core, 3)
    law.reset(core, 3)
    checked = 0
    for _ in range(40):
        actions = policy.act(obs, core)
        o = np.asarray(obs, dtype=np.float64)
        own = o @ source.model.weights.T  # formation_ars's correction
        inside = (  # no clip acts: the two sums are then the same
            np.all(np.abs(o @ policy.model.weights.T) < 1.0, axis=1)
            & np.all(np.abs(own) < 1.0, axis=1)
            & (np.abs(5.0 * o[:, 23]) < 1.0)
        )
        expected = np.clip(law.act(obs, core) + own, -1.0, 1.0)
        np.testing.assert_allclose(actions[inside], expected[inside], atol=1e-9)
        checked += int(inside.sum())
        obs = core.step(actions).observations
    assert checked > 100  # most drone steps had the correction inside its clip
    core.close()


def test_shipped_ars_on_mappo_is_mappo_plus_its_linear_correction() -> None:
    """``policies/formation_ars_mappo``: the search's W on MAPPO's actor, in MAPPO's offset
    interface; its action is ``clip(mappo + clip(W o), -1, 1)``, MAPPO loaded on its own."""
    policy = LearnedPolicy.load(POLICIES / "formation_ars_mappo")
    mappo = LearnedPolicy.load(POLICIES / "formation_mappo")
    assert policy.residual == "policies/formation_mappo"
    assert policy.env_overrides == mappo.env_overrides
    weights = policy.model.weights
    start = LearnedPolicy.load(POLICIES / "formation_mappo_radius").model.weights
    assert np.count_nonzero(weights) > 1 and not np.array_equal(weights, start)
    core = TransportCore("formation", **policy.env_overrides)
    obs, _ = core.reset(np.random.default_rng(4))
    policy.reset(core, 4)
    for _ in range(20):
        actions = policy.act(obs, core)
        correction = np.clip(obs.astype(np.float64) @ weights.T, -1.0, 1.0)
        expected = np.clip(mappo.act(obs, core) + correction, -1.0, 1.0)
        np.testing.assert_allclose(actions, expected, atol=1e-12)
        obs = core.step(actions).observations
    core.close()


@pytest.mark.slow
def test_shipped_ars_on_mappo_beats_mappo_and_the_law_on_a_held_out_seed() -> None:
    """Seed 1004 (an evaluation seed): the whole episode, a higher reward than MAPPO and
    the law, a lower formation error than MAPPO's and within 5 % of the law's."""
    policy = LearnedPolicy.load(POLICIES / "formation_ars_mappo")
    mappo = LearnedPolicy.load(POLICIES / "formation_mappo")
    learned = run_episode(TransportCore("formation", **policy.env_overrides), policy, 1004)
    base = run_episode(TransportCore("formation", **mappo.env_overrides), mappo, 1004)
    law = run_episode(
        TransportCore("formation"), make_baseline("radius-feedback", "formation"), 1004
    )
    assert learned.steps == 400 and learned.termination_reason is None
    assert learned.total_reward > max(base.total_reward + 10, law.total_reward + 50)
    assert learned.mean_formation_error < base.mean_formation_error
    assert learned.mean_formation_error < 1.05 * law.mean_formation_error
