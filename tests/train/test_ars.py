"""``algo: ars``: the random-search step against its oracles, and tiny runs (run folder,
loading, resume bit for bit, processes, config errors)."""

from __future__ import annotations

import csv
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from rcdpr_agents import linear
from rcdpr_agents.learned import LearnedPolicy
from rcdpr_agents.linear import LinearModel
from rcdpr_agents.residual import residual_actions, residual_law
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.validation import ConfigError
from rcdpr_train.config import TrainConfig, load_train_config
from rcdpr_train.engines import ars
from rcdpr_train.engines.interrupt import stop_on_signals
from rcdpr_train.engines.ppo import resume, train
from rcdpr_train.report.curves import load_run

# ---------------------------------------------------------------- the update


def test_the_step_follows_the_gradient_of_a_linear_return() -> None:
    """For r(W) = <G, W> every direction's r+ - r- is 2 ν <G, δ>, so with all directions
    kept the step is Σ <G, δ> δ ∝ G in expectation (E[δ δᵀ] = I): the cosine with G
    tends to 1 as directions grow."""
    rng = np.random.default_rng(0)
    G = rng.normal(size=(2, 12))
    weights = rng.normal(size=(2, 12))
    deltas = rng.standard_normal((4000, 2, 12))
    nu = 0.01
    r_plus = np.tensordot(deltas * nu + weights, G, axes=2)
    r_minus = np.tensordot(-deltas * nu + weights, G, axes=2)
    new, sigma = ars.ars_update(weights, deltas, r_plus, r_minus, 4000, 0.1)
    step = (new - weights).ravel()
    assert np.dot(step, G.ravel()) / (np.linalg.norm(step) * np.linalg.norm(G)) > 0.98
    assert sigma == pytest.approx(np.std(np.concatenate([r_plus, r_minus])))
    # The step is scaled by 1/σ_R: doubling every return leaves it unchanged.
    again, _ = ars.ars_update(weights, deltas, 2 * r_plus, 2 * r_minus, 4000, 0.1)
    np.testing.assert_allclose(again, new, rtol=1e-12, atol=1e-12)


def test_only_the_best_directions_count() -> None:
    """With one direction kept, the step is along the direction whose better side scored
    highest, signed by which side did, of length step_size |r+ - r-| / σ_R."""
    deltas = np.eye(3).reshape(3, 1, 3)
    r_plus = np.array([1.0, 0.0, 5.0])
    r_minus = np.array([0.0, 7.0, 4.0])  # direction 1 holds the best score, on its minus side
    new, sigma = ars.ars_update(np.zeros((1, 3)), deltas, r_plus, r_minus, 1, 0.5)
    assert sigma == pytest.approx(3.5)  # std of (0, 7)
    np.testing.assert_allclose(new, [[0.0, 0.5 * (0.0 - 7.0) / 3.5, 0.0]], atol=1e-15)


def test_equal_returns_leave_the_weights() -> None:
    weights = np.ones((2, 4))
    deltas = np.random.default_rng(1).standard_normal((3, 2, 4))
    new, sigma = ars.ars_update(weights, deltas, np.full(3, 2.0), np.full(3, 2.0), 2, 1.0)
    assert sigma == 0.0
    np.testing.assert_array_equal(new, weights)


def test_the_search_climbs_a_concave_return_to_its_maximum() -> None:
    """r(W) = −|W − W*|²: iterating the step (fresh directions each time) from W = 0
    brings the weights near W*, the known maximiser."""
    rng = np.random.default_rng(2)
    target = rng.normal(size=(2, 5))
    weights = np.zeros((2, 5))

    def ret(w: np.ndarray) -> np.ndarray:
        return -np.sum((w - target) ** 2, axis=(-2, -1))

    for _ in range(400):
        deltas = rng.standard_normal((8, 2, 5))
        weights, _ = ars.ars_update(
            weights, deltas, ret(weights + 0.05 * deltas), ret(weights - 0.05 * deltas), 4, 0.05
        )
    assert np.linalg.norm(weights - target) < 0.1 * np.linalg.norm(target)


def test_an_iterations_draws_depend_on_seed_and_iteration_alone() -> None:
    deltas, seeds = ars.iteration_draws(3, 7, 4, (2, 5), 6)
    again, seeds_again = ars.iteration_draws(3, 7, 4, (2, 5), 6)
    np.testing.assert_array_equal(deltas, again)
    assert seeds == seeds_again and len(seeds) == 6
    assert min(seeds) >= ars.TRAINING_SEED_BASE  # away from the tuning and report seeds
    other, other_seeds = ars.iteration_draws(3, 8, 4, (2, 5), 6)
    assert not np.array_equal(other, deltas) and other_seeds != seeds


# ---------------------------------------------------------------- tiny runs

TINY_OVERRIDES = [
    "ars.directions=1",
    "ars.top_directions=1",
    "ars.seeds_per_direction=1",
    "vec_env=dummy",
    "eval_episodes=0",
]
"""One direction on one seed: 2 training episodes (6400 drone steps) per iteration."""

ITERATION = 2 * 400 * 8


def _tiny(*extra: str) -> TrainConfig:
    return load_train_config(
        "formation_ars",
        [
            *TINY_OVERRIDES,
            f"total_timesteps={2 * ITERATION}",
            f"checkpoint_every={ITERATION}",
            *extra,
        ],
    )


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two iterations with an evaluation after the second, in this process."""
    run_dir = tmp_path_factory.mktemp("ars") / "run"
    cfg = _tiny("eval_episodes=1", f"eval_every={2 * ITERATION}", "eval_baselines=[]")
    assert train(cfg, run_dir)
    return run_dir


def _rows(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "tb" / "progress.csv") as fh:
        return list(csv.DictReader(fh))


def test_a_run_writes_its_folder_and_its_policy_acts_as_the_law_plus_w_o(tiny_run: Path) -> None:
    """model.npz, checkpoints, a log row per iteration, eval.json; loaded, each drone acts
    clip(law + clip(W o)), the law's actions plus the learned correction."""
    model = LinearModel.load(tiny_run / "model.npz")
    assert model.num_timesteps == 2 * ITERATION and np.any(model.weights != 0.0)
    assert json.loads((tiny_run / "checkpoints" / "latest.json").read_text())["step"] == (
        2 * ITERATION
    )
    rows = _rows(tiny_run)
    assert [int(r["time/total_timesteps"]) for r in rows] == [ITERATION, 2 * ITERATION]
    assert float(rows[-1]["rollout/ep_len_mean"]) == 400.0
    assert float(rows[-1]["reward_terms/alive"]) == pytest.approx(3.0)  # weight 3, whole
    history = json.loads((tiny_run / "eval.json").read_text())
    assert [e["num_timesteps"] for e in history] == [2 * ITERATION]
    assert (tiny_run / "best" / "model.npz").is_file()

    policy = LearnedPolicy.load(tiny_run)
    assert policy.residual == "radius-feedback" and policy.env_overrides == {
        "action_mode": "polar_rate"
    }
    core = TransportCore("formation", **policy.env_overrides)
    obs, _ = core.reset(np.random.default_rng(5))
    policy.reset(core, 5)
    law = residual_law("radius-feedback", "formation")
    law.reset(core, 5)
    correction = np.clip(obs.astype(np.float64) @ model.weights.T, -1.0, 1.0)
    expected = residual_actions(correction, law.act(obs, core))
    np.testing.assert_array_equal(policy.act(obs, core), expected)
    core.close()


def test_the_learning_curves_read_an_ars_run(tiny_run: Path) -> None:
    run = load_run(tiny_run)
    assert run.algo == "ars" and run.task == "formation"
    np.testing.assert_array_equal(run.env_steps, [800.0, 1600.0])  # drone steps / 8
    assert np.all(run.cost > 0.0) and len(run.evals) == 1


def test_an_interrupted_run_resumes_to_the_same_weights_bit_for_bit(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C during the second iteration saves the first one's checkpoint; resuming runs
    the second iteration again, with the same directions and seeds."""
    real = ars.Search.iterate
    calls = []

    def interrupted(self: ars.Search, run: ars.Runner) -> dict[str, float]:
        calls.append(self.state.iteration)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, run)

    monkeypatch.setattr(ars.Search, "iterate", interrupted)
    run_dir = tmp_path / "run"
    assert not train(_tiny(), run_dir)
    assert LinearModel.load(run_dir / "model.npz").num_timesteps == ITERATION
    monkeypatch.setattr(ars.Search, "iterate", real)
    assert resume(run_dir)
    final = LinearModel.load(run_dir / "model.npz")
    reference = LinearModel.load(tiny_run / "model.npz")
    assert final.num_timesteps == 2 * ITERATION
    np.testing.assert_array_equal(final.weights, reference.weights)
    assert [int(r["time/total_timesteps"]) for r in _rows(run_dir)] == [ITERATION, 2 * ITERATION]


def test_a_signal_during_an_iterations_rollouts_stops_the_run_at_the_last_whole_one(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SIGTERM as the second iteration's first job starts (a stop request,
    rcdpr_train.engines.interrupt): the job runs, the run then drops that iteration, saves the
    first one's checkpoint and reports itself unfinished; resuming ends where a straight
    run does, bit for bit."""
    real = ars.run_rollout
    jobs = []

    def rollout(job: ars.RolloutJob) -> list[ars.EpisodeResult]:
        jobs.append(job)
        if len(jobs) == 3:  # the second iteration's first job (2 jobs per iteration)
            os.kill(os.getpid(), signal.SIGTERM)
        return real(job)

    monkeypatch.setattr(ars, "run_rollout", rollout)
    run_dir = tmp_path / "run"
    with stop_on_signals():
        assert not train(_tiny(), run_dir)
    assert len(jobs) == 3
    assert LinearModel.load(run_dir / "model.npz").num_timesteps == ITERATION
    monkeypatch.setattr(ars, "run_rollout", real)
    assert resume(run_dir)
    np.testing.assert_array_equal(
        LinearModel.load(run_dir / "model.npz").weights,
        LinearModel.load(tiny_run / "model.npz").weights,
    )


@pytest.mark.slow
def test_worker_processes_give_the_same_weights(tiny_run: Path, tmp_path: Path) -> None:
    """vec_env: subproc with 2 spawned workers steps the same episodes: same weights."""
    run_dir = tmp_path / "run"
    assert train(_tiny("vec_env=subproc", "n_envs=2"), run_dir)
    np.testing.assert_array_equal(
        LinearModel.load(run_dir / "model.npz").weights,
        LinearModel.load(tiny_run / "model.npz").weights,
    )


# ---------------------------------------------------------------- configs


@pytest.mark.parametrize(
    ("override", "field", "needle"),
    [
        ("mode=single", "train.mode", "shared"),
        ("normalize_reward=true", "train.normalize_reward", "spread of the returns"),
        ("normalize_obs=true", "train.normalize_obs", "false"),
        ("lr_schedule=linear", "train.lr_schedule", "constant"),
        ("ars.top_directions=9", "train.ars.top_directions", "at most ars.directions"),
        ("ars.noise=0", "train.ars.noise", "must be in (0"),
        ("ars.directions=0", "train.ars.directions", "must be in [1"),
        ("ars.seeds=4", "train.ars.seeds", "unknown key"),
        ("ars.reward_weights=3", "train.ars.reward_weights", "must be a mapping"),
        ("ars.reward_weights.speed=1", "train.ars.reward_weights", "unknown key"),
        ("ars.reward_weights.tracking=-1", "train.ars.reward_weights.tracking", ">= 0"),
    ],
)
def test_bad_ars_settings_name_their_field(override: str, field: str, needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_train_config("formation_ars", [override])
    assert field in str(err.value) and needle in str(err.value)


def test_the_search_scores_by_its_reward_weights_and_leaves_the_task_reward() -> None:
    """With ``ars.reward_weights`` the search's return of an episode is the task's with
    those terms reweighted (same trajectory, so the terms sum up again), while the env
    the policy is trained for and evaluated in keeps the task's weights."""
    cfg = _tiny("ars.reward_weights.tracking=5.0", "ars.reward_weights.alive=0")
    env = ars.search_env(cfg)
    assert "reward_weights" not in cfg.env
    task_weights = TransportCore("formation", **cfg.env).readout.weights
    weights = np.zeros((2, linear.feature_count(36, 0)))
    job = ars.RolloutJob("formation", dict(cfg.env), cfg.residual, weights, 0, (7,))
    (task,) = ars.run_rollout(job)
    (search,) = ars.run_rollout(ars.RolloutJob(**{**job.__dict__, "env": env}))
    assert search.steps == task.steps
    tracking = task.term_sums["tracking"] / task_weights["tracking"]
    reweighted = (5.0 - task_weights["tracking"]) * tracking
    expected = task.total_reward - task.term_sums["alive"] + reweighted
    assert search.total_reward == pytest.approx(expected, rel=1e-12, abs=1e-9)
    assert abs(search.total_reward - task.total_reward) > 100.0  # the weights did change it
    given: list[ars.RolloutJob] = []

    def record(jobs: list[ars.RolloutJob]) -> list[list[ars.EpisodeResult]]:
        given.extend(jobs)
        return [[search] for _ in jobs]

    ars.Search(cfg, Path("unused"), ars.SearchState(weights)).iterate(record)
    assert given and all(job.env == env for job in given)  # what the iterations score


def test_a_linear_model_file_that_is_not_one_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "model.npz"
    np.savez(bad, weights=np.zeros((3, 4)), num_timesteps=0)
    with pytest.raises(ValueError, match=r"\(2, obs_dim\)"):
        LinearModel.load(bad)
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a linear policy"):
        LinearModel.load(bad)


# ---------------------------------------------------------------- drone-identity features


def test_harmonic_features_are_those_of_each_drones_attachment_azimuth() -> None:
    """φ(o_i) ends with 1, cos kθ_i, sin kθ_i, θ_i the azimuth of b_i^L taken from the
    system (not from the observation); with H = m/2 on the ring the 8 drones' extra
    features have rank 8, so any per-drone constant command is some W's output."""
    core = TransportCore("formation", action_mode="polar_rate")
    obs, _ = core.reset(np.random.default_rng(3))
    attach = core.system.attach_points
    theta = np.arctan2(attach[:, 1], attach[:, 0])
    phi = linear.features(obs.astype(np.float64), 4)
    k = np.arange(1, 5)
    np.testing.assert_array_equal(phi[:, :36], obs)
    np.testing.assert_allclose(phi[:, 36], 1.0)
    np.testing.assert_allclose(phi[:, 37:41], np.cos(np.outer(theta, k)), atol=1e-6)
    np.testing.assert_allclose(phi[:, 41:45], np.sin(np.outer(theta, k)), atol=1e-6)
    extra = phi[:, 36:]
    assert np.linalg.matrix_rank(extra) == 8
    pattern = np.random.default_rng(4).uniform(-0.5, 0.5, 8)  # any stagger of the team
    w, *_ = np.linalg.lstsq(extra, pattern, rcond=None)
    weights = np.zeros((2, 45))
    weights[1, 36:] = w
    actions, _ = LinearModel(weights, harmonics=4).predict(obs)
    np.testing.assert_allclose(actions[:, 1], pattern, atol=1e-9)
    np.testing.assert_allclose(actions[:, 0], 0.0, atol=1e-12)
    core.close()


def test_a_model_with_harmonics_round_trips_and_an_older_file_loads_with_none(
    tmp_path: Path,
) -> None:
    weights = np.random.default_rng(5).normal(size=(2, 36 + 1 + 2 * 3))
    LinearModel(weights, 7, harmonics=3).save(tmp_path / "model.npz")
    loaded = LinearModel.load(tmp_path / "model.npz")
    assert loaded.harmonics == 3 and loaded.num_timesteps == 7
    assert loaded.observation_space.shape == (36,)
    np.testing.assert_array_equal(loaded.weights, weights)
    np.savez(tmp_path / "old.npz", weights=weights[:, :36], num_timesteps=np.int64(0))
    assert LinearModel.load(tmp_path / "old.npz").harmonics == 0
    with pytest.raises(ValueError, match=r"\(2, obs_dim \+ 7\) with 3 harmonics"):
        LinearModel(weights[:, :7], harmonics=3)  # no column left for the observation


def _acts_alike(first: Path | LinearModel, second: LinearModel) -> None:
    one = LinearModel.load(first) if isinstance(first, Path) else first
    core = TransportCore("formation", action_mode="polar_rate")
    obs, _ = core.reset(np.random.default_rng(6))
    np.testing.assert_allclose(one.predict(obs)[0], second.predict(obs)[0], atol=1e-12)
    core.close()


def test_init_from_starts_a_richer_search_where_the_source_acts(tiny_run: Path) -> None:
    """The start of a search with more harmonics acts as init_from's policy: its weights
    in place, the new features at 0 (source without harmonics, and with 2 of 4)."""
    cfg = _tiny(f"init_from={tiny_run}", "ars.harmonics=4")
    start = LinearModel(ars.initial_weights(cfg, 36, 4), harmonics=4)
    _acts_alike(tiny_run / "model.npz", start)
    rng = np.random.default_rng(7)
    two = LinearModel(rng.normal(scale=0.1, size=(2, 36 + 5)), harmonics=2)
    two.save(tiny_run.parent / "two.npz")
    cfg = _tiny(f"init_from={tiny_run.parent / 'two.npz'}", "ars.harmonics=4")
    _acts_alike(two, LinearModel(ars.initial_weights(cfg, 36, 4), harmonics=4))


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        (["ars.harmonics=0", "init_from=TWO"], "2 harmonics do not fit"),
        (["residual=null"], "trained with residual 'radius-feedback'"),
        (["env.max_offset=0.8"], "trained with env"),
        (["init_from=nowhere"], "not a linear policy"),
    ],
)
def test_an_init_from_that_does_not_fit_names_the_field(
    tiny_run: Path, overrides: list[str], needle: str
) -> None:
    two = tiny_run.parent / "two.npz"
    LinearModel(np.zeros((2, 36 + 5)), harmonics=2).save(two)
    extra = [o.replace("TWO", str(two)) for o in overrides]
    cfg = _tiny(f"init_from={tiny_run}", *extra)
    with pytest.raises(ConfigError) as err:
        ars.initial_weights(cfg, 36, int(cfg.ars.get("harmonics", 0)))
    assert "train.init_from" in str(err.value) and needle in str(err.value)


# ---------------------------------------------------------------- a trained run as the base


def test_a_search_on_a_trained_run_acts_as_that_runs_policy_plus_w_o(
    tiny_run: Path, tmp_path: Path
) -> None:
    """residual: a run folder. One iteration on top of tiny_run (itself the law plus a
    correction); the result acts clip(base + clip(W o)) with the base loaded on its own."""
    cfg = _tiny(f"residual={tiny_run}", f"total_timesteps={ITERATION}")
    run_dir = tmp_path / "run"
    assert train(cfg, run_dir)
    policy = LearnedPolicy.load(run_dir)
    base = LearnedPolicy.load(tiny_run)
    core = TransportCore("formation", **policy.env_overrides)
    obs, _ = core.reset(np.random.default_rng(8))
    policy.reset(core, 8)
    base.reset(core, 8)
    weights = LinearModel.load(run_dir / "model.npz").weights
    assert np.any(weights != 0.0)
    for _ in range(5):
        correction = np.clip(obs.astype(np.float64) @ weights.T, -1.0, 1.0)
        expected = np.clip(base.act(obs, core) + correction, -1.0, 1.0)
        actions = policy.act(obs, core)
        np.testing.assert_array_equal(actions, expected)
        obs = core.step(actions).observations
    core.close()


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        (["algo=ppo", "vec_env=batched"], "a base for algo: ars"),
        (["env.action_mode=rate"], "acts in its training env"),
        (["task=balance", "eval_baselines=[]"], "trained on task 'formation'"),
    ],
)
def test_a_trained_base_that_does_not_fit_names_the_field(
    tiny_run: Path, overrides: list[str], needle: str
) -> None:
    with pytest.raises(ConfigError) as err:
        _tiny(f"residual={tiny_run}", *overrides)
    assert "train.residual" in str(err.value) and needle in str(err.value)
