"""Unit tests (no subprocess) of the training plumbing: configs and overrides, atomic
writes and checkpoints, the shared-policy VecEnv adapter, info logging, LearnedPolicy."""

from __future__ import annotations

import json
import os
from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3.common.vec_env import DummyVecEnv

from rcdpr_agents.learned import LearnedPolicy, PolicyLoadError, read_obs_norm
from rcdpr_env.envs.rewards import terms_from_info
from rcdpr_env.validation import ConfigError
from rcdpr_train.checkpoints import (
    KEEP_CHECKPOINTS,
    CheckpointError,
    atomic_write,
    atomic_write_text,
    latest_checkpoint,
    save_checkpoint,
    save_obs_norm,
)
from rcdpr_train.config import (
    TrainConfig,
    load_train_config,
    parse_overrides,
    resolve_path,
    train_config_from_dict,
)
from rcdpr_train.engines.callbacks import EpisodeInfoLogger
from rcdpr_train.engines.vec import AgentsAsEnvs, StackedAgentsEnv, make_vec_env


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# ---------------------------------------------------------------------- config
def test_overrides_are_yaml_typed_and_nested() -> None:
    base = load_train_config("demo")
    cfg = load_train_config(
        "demo",
        [
            "ppo.target_kl=1e-2",
            "n_envs=3",
            "normalize_obs=false",
            "env.num_drones=4",
            "env.reward_weights.tracking=2",
            "eval_baselines=[zero, greedy]",
            "ppo.policy_kwargs.net_arch=[32, 32]",
            "vec_env=dummy",
            "seed=7",
        ],
    )
    assert cfg.ppo["target_kl"] == 1e-2 and isinstance(cfg.ppo["target_kl"], float)
    assert cfg.n_envs == 3 and isinstance(cfg.n_envs, int)
    assert cfg.normalize_obs is False
    assert cfg.env == {"action_mode": "offset", "num_drones": 4, "reward_weights": {"tracking": 2}}
    assert cfg.eval_baselines == ("zero", "greedy")
    assert cfg.ppo["policy_kwargs"] == {"net_arch": [32, 32], "log_std_init": -1.6}  # merged
    assert cfg.vec_env == "dummy" and cfg.seed == 7
    # everything not overridden is demo.yaml's
    assert cfg.ppo["n_steps"] == base.ppo["n_steps"] == 128
    assert cfg.ppo["gamma"] == base.ppo["gamma"] == 0.99
    assert cfg.total_timesteps == base.total_timesteps == 400_000
    assert cfg.mode == "shared" and cfg.normalize_reward is True
    assert "target_kl" not in base.ppo and base.n_envs == 4  # the file is untouched


def test_override_order_prefix_and_sources(tmp_path: Path) -> None:
    assert load_train_config("demo", ["n_envs=3", "n_envs=5"]).n_envs == 5  # the last wins
    # the spelling of the error messages ("train.n_envs") is accepted too
    assert load_train_config("demo", ["train.n_envs=3"]) == load_train_config("demo", ["n_envs=3"])
    # a mapping source, with or without "train:", is not modified by the overrides
    raw = {"train": {"mode": "shared", "ppo": {"gamma": 0.9}}}
    cfg = load_train_config(raw, ["ppo.n_steps=16", "n_envs=3"])
    assert cfg.ppo == {"gamma": 0.9, "n_steps": 16} and cfg.n_envs == 3
    assert raw == {"train": {"mode": "shared", "ppo": {"gamma": 0.9}}}
    assert load_train_config(raw["train"], ["ppo.n_steps=16", "n_envs=3"]) == cfg
    # a path, and a file without the "train:" level
    path = tmp_path / "flat.yaml"
    path.write_text("mode: shared\nppo: {gamma: 0.9}\n")
    assert load_train_config(path, ["ppo.n_steps=16", "n_envs=3"]) == cfg
    assert resolve_path("demo").name == "demo.yaml"


def test_parse_overrides_values() -> None:
    assert parse_overrides(["a=1", "b=1.5", "c=1e-3", "d=-2E+2", "e=x", "f=[1, 2]", "g=null"]) == [
        ("a", 1),
        ("b", 1.5),
        ("c", 1e-3),
        ("d", -200.0),
        ("e", "x"),
        ("f", [1, 2]),
        ("g", None),
    ]
    assert parse_overrides(["expr=a=b"]) == [("expr", "a=b")]  # split at the first '='
    with pytest.raises(ConfigError, match="key=value"):
        parse_overrides(["n_envs"])
    with pytest.raises(ConfigError, match=r"train\.n_envs: unreadable value"):
        parse_overrides(["n_envs=[1"])


@pytest.mark.parametrize(
    ("overrides", "path", "message"),
    [
        (["nonsense=1"], "train.nonsense", "unknown key"),
        (["ppo.nonsense=1"], "train.ppo.nonsense", "unknown key"),
        (["n_envs=two"], "train.n_envs", "integer"),
        (["n_envs=0"], "train.n_envs", ">= 1"),
        (["total_timesteps=true"], "train.total_timesteps", "integer"),
        (["seed=1.5"], "train.seed", "integer"),
        (["mode=both"], "train.mode", "single"),
        (["vec_env=ray"], "train.vec_env", "subproc"),
        (["eval_episodes=-1"], "train.eval_episodes", ">= 0"),
        (["ppo=3"], "train.ppo", "mapping"),
        (["env=[1]"], "train.env", "mapping"),
        (["ppo.gamma.x=1"], "train.ppo.gamma.x", "not a mapping"),
        (["normalize_obs=maybe"], "train.normalize_obs", "true or false"),
        (["eval_episodes=true"], "train.eval_episodes", "integer >= 0"),
        (["ppo.gamma=2"], "train.ppo.gamma", "(0, 1]"),
        (["ppo.n_steps=0"], "train.ppo.n_steps", "[1,"),
        (["ppo.learning_rate=inf"], "train.ppo.learning_rate", "finite"),
        (["device=foo"], "train.device", "cuda:N"),
        (["ppo.policy_kwargs={net_arch: [-1]}"], "train.ppo.policy_kwargs.net_arch", ">= 1"),
        (["eval_baselines=fixed-frame"], "train.eval_baselines", "list of names"),
        (["algo=[1, 2]"], "train.algo", "one of"),  # found by the CLI fuzz (was a TypeError)
        (["task=juggle"], "train.task", "'balance'"),
        (["engine=tune"], "train.engine", "'rllib'"),
        (["rllib.num_env_runners=2"], "train.rllib.num_env_runners", "engine is sb3"),
        (["engine=rllib", "mode=single"], "train.mode", "shared"),
        (["engine=rllib", "mode=shared", "algo=sac"], "train.algo", "ppo or mappo"),
        (
            ["engine=rllib", "mode=shared", "normalize_reward=false", "eval_episodes=3"],
            "train.eval_episodes",
            "0",
        ),
        (
            [
                *["engine=rllib", "mode=shared", "normalize_reward=false", "eval_episodes=0"],
                *["n_envs=3", "rllib.num_env_runners=2"],
            ],
            "train.n_envs",
            "multiple of rllib.num_env_runners (2)",
        ),
        (["engine=rllib", "rllib.policies=all"], "train.rllib.policies", "per_drone"),
        (["lr_schedule=cosine"], "train.lr_schedule", "'linear'"),
        (["best_payload_err_ratio=0"], "train.best_payload_err_ratio", "> 0"),
        (["best_payload_err_ratio=nan"], "train.best_payload_err_ratio", "finite"),
        (
            ["best_payload_err_ratio=1.5", "eval_baselines=[]"],
            "train.best_payload_err_ratio",
            "the first is the reference",
        ),
        (
            ["best_payload_err_ratio=1.5", "eval_episodes=0"],
            "train.best_payload_err_ratio",
            "eval_episodes > 0",
        ),
        (["engine=rlib", "best_payload_err_ratio=1.5"], "train.engine", "'rllib'"),
        (
            ["algo=sac", "sac.use_sde_at_warmup=maybe"],
            "train.sac.use_sde_at_warmup",
            "true or false",
        ),
        (
            ["pretrain={baseline: greedy}", "env.action_mode=polar_rate"],
            "train.pretrain.baseline",
            "not with action_mode: polar_rate",
        ),
        (
            [
                *["engine=rllib", "mode=shared", "normalize_reward=false", "eval_episodes=0"],
                "lr_schedule=linear",
            ],
            "train.lr_schedule",
            "must be constant with engine: rllib",
        ),
    ],
)
def test_bad_overrides_name_the_field(overrides, path, message) -> None:
    with pytest.raises(ConfigError) as info:
        load_train_config("demo", overrides)
    assert info.value.path == path
    assert message in str(info.value)
    assert isinstance(info.value, ValueError)  # the CLI turns it into exit status 2


def test_a_payload_error_bar_is_for_every_algorithm_that_keeps_best() -> None:
    """ars keeps best/ as the sb3 algorithms do (train/engines/ars.py evaluates during
    training); rllib evaluates nothing during training, so the bar is refused there."""
    judged = ["best_payload_err_ratio=1.5", "eval_baselines=[fixed-frame]", "eval_episodes=2"]
    for algo in ("ppo", "sac", "ars"):
        overrides = [*judged, f"algo={algo}", "mode=shared"]
        overrides += ["normalize_reward=false"] if algo == "ars" else []
        assert load_train_config("demo", overrides).best_payload_err_ratio == 1.5
    rllib = ["engine=rllib", "mode=shared", "normalize_reward=false", "eval_episodes=0"]
    with pytest.raises(ConfigError, match="needs eval_episodes > 0"):
        load_train_config("demo", [*judged, *rllib])


def test_shipped_rllib_configs_resolve() -> None:
    """The RLlib configs are the MAPPO ones with engine: rllib (checked without Ray)."""
    for task in ("balance", "formation", "gap"):
        cfg = load_train_config(f"{task}_rllib")
        mappo = load_train_config(f"{task}_mappo")
        assert (cfg.engine, cfg.algo, cfg.task) == ("rllib", "mappo", task)
        assert dict(cfg.ppo) == dict(mappo.ppo) and dict(cfg.env) == dict(mappo.env)
        assert cfg.rllib == {"num_env_runners": 2, "num_learners": 0, "policies": "shared"}


def test_missing_and_unreadable_config_files(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"'nope' not found; available: .*'demo'"):
        load_train_config("nope")
    with pytest.raises(FileNotFoundError):
        load_train_config(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("train: [unclosed\n")
    with pytest.raises(ConfigError, match="unreadable YAML"):
        load_train_config(bad)
    bad.write_text("- a list\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_train_config(bad)


def test_resolved_config_round_trips_through_yaml() -> None:
    cfg = load_train_config("balance_single", ["env.num_drones=4", "ppo.learning_rate=1e-4"])
    text = yaml.safe_dump({"train": cfg.to_dict()}, sort_keys=False)
    assert train_config_from_dict(yaml.safe_load(text)) == cfg
    assert train_config_from_dict(yaml.safe_load(text)["train"]) == cfg
    assert TrainConfig() == train_config_from_dict({})


# ---------------------------------------------------------------------- atomic writes
def test_atomic_write_replaces_the_target(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "file.bin"
    seen: list[Path] = []

    def write(p: Path) -> None:
        seen.append(p)
        assert p.parent == target.parent and p != target and p.suffix == ".bin"
        assert not target.exists()  # nothing is visible under the name before the rename
        p.write_bytes(b"new")

    atomic_write(target, write)
    assert target.read_bytes() == b"new"
    assert os.listdir(target.parent) == ["file.bin"]  # the temporary file was renamed
    assert not seen[0].exists()
    assert (target.stat().st_mode & 0o777) == 0o666 & ~_umask()  # not mkstemp's 0600
    atomic_write_text(target, "text")
    assert target.read_text() == "text"


@pytest.mark.parametrize("error", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_failed_atomic_write_keeps_the_old_file(error: BaseException, tmp_path: Path) -> None:
    target = tmp_path / "config.yaml"
    target.write_text("old contents\n")
    stat = target.stat()

    def write(p: Path) -> None:
        p.write_text("half of the new")
        raise error

    with pytest.raises(type(error)):
        atomic_write(target, write)
    assert target.read_text() == "old contents\n"
    assert target.stat().st_mtime_ns == stat.st_mtime_ns and target.stat().st_ino == stat.st_ino
    assert os.listdir(tmp_path) == ["config.yaml"]  # no temporary file left behind

    fresh = tmp_path / "new.yaml"
    with pytest.raises(type(error)):
        atomic_write(fresh, write)
    assert not fresh.exists()
    assert os.listdir(tmp_path) == ["config.yaml"]


class _FakeModel:
    """What save_checkpoint needs of a PPO model."""

    def __init__(self, step: int, fail: bool = False) -> None:
        self.num_timesteps, self.fail = step, fail

    def save(self, path: Path) -> None:
        Path(path).write_bytes(f"model {self.num_timesteps}".encode())
        if self.fail:
            raise OSError("no space left on device")


class _FakeVecNorm:
    def save(self, path: str) -> None:
        Path(path).write_bytes(b"vecnorm")


def test_checkpoints_prune_and_latest_json(tmp_path: Path) -> None:
    cfg = load_train_config("demo")
    for step in (100, 200, 300, 400, 500):
        save_checkpoint(tmp_path, _FakeModel(step), _FakeVecNorm(), cfg)
    folder = tmp_path / "checkpoints"
    kept = [100 * k for k in range(6 - KEEP_CHECKPOINTS, 6)]
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        ["latest.json"] + [f"step_{s}.zip" for s in kept] + [f"step_{s}.vecnorm.pkl" for s in kept]
    )
    assert json.loads((folder / "latest.json").read_text()) == {
        "step": 500,
        "model": "step_500.zip",
        "vecnorm": "step_500.vecnorm.pkl",
        "trained_with": cfg.training_settings(),
    }
    model, norm, step = latest_checkpoint(tmp_path)
    assert (model.name, norm.name if norm else None, step) == (
        "step_500.zip",
        "step_500.vecnorm.pkl",
        500,
    )
    # a checkpoint whose save fails leaves the previous one current and no temporaries
    with pytest.raises(OSError):
        save_checkpoint(tmp_path, _FakeModel(600, fail=True), _FakeVecNorm(), cfg)
    assert latest_checkpoint(tmp_path)[2] == 500
    assert not list(folder.glob(".*")) and not (folder / "step_600.zip").exists()
    # without normalisation
    save_checkpoint(tmp_path / "plain", _FakeModel(7), None, cfg)
    assert latest_checkpoint(tmp_path / "plain")[1:] == (None, 7)


@pytest.mark.parametrize(
    ("index", "message"),
    [
        (None, "no checkpoint to resume from"),
        ("{torn", "corrupt checkpoint index"),
        ('{"model": "step_1.zip"}', "corrupt checkpoint index"),
        ('{"step": 1, "model": "step_1.zip"}', "step_1.zip is missing"),
        ('{"step": -100000, "model": "step_-100000.zip"}', "step must be an integer >= 0"),
        ('{"step": 1e12, "model": "step_1e12.zip"}', "step must be an integer >= 0"),
        ('{"step": 1, "model": "../../../model.zip"}', "model must be 'step_1.zip'"),
        ('{"step": 1, "model": "/tmp/step_1.zip"}', "model must be 'step_1.zip'"),
        ('{"step": 1, "model": "step_1.zip", "vecnorm": "../x.pkl"}', "vecnorm must be"),
    ],
)
def test_latest_checkpoint_errors(index: str | None, message: str, tmp_path: Path) -> None:
    if index is not None:
        (tmp_path / "checkpoints").mkdir()
        (tmp_path / "checkpoints" / "latest.json").write_text(index)
    with pytest.raises(CheckpointError, match=message):
        latest_checkpoint(tmp_path)


def test_obs_norm_file_round_trip(tmp_path: Path) -> None:
    vecnorm = SimpleNamespace(
        norm_obs=True,
        obs_rms=SimpleNamespace(mean=np.array([1.0, -2.0]), var=np.array([4.0, 0.25])),
        clip_obs=5.0,
        epsilon=1e-8,
    )
    save_obs_norm(tmp_path / "obs_norm.npz", vecnorm)
    norm = read_obs_norm(tmp_path / "obs_norm.npz")
    assert norm is not None
    np.testing.assert_allclose(norm[0], [1.0, -2.0])
    np.testing.assert_allclose(norm[1], [2.0, 0.5])
    assert norm[2] == 5.0
    save_obs_norm(tmp_path / "off.npz", None)
    assert read_obs_norm(tmp_path / "off.npz") is None
    assert read_obs_norm(tmp_path / "absent.npz") is None
    torn = tmp_path / "torn.npz"
    torn.write_bytes((tmp_path / "obs_norm.npz").read_bytes()[:50])
    with pytest.raises(PolicyLoadError, match="unreadable normalisation"):
        read_obs_norm(torn)


# ---------------------------------------------------------------------- vec env adapter
def _stacked(n_envs: int, overrides: dict) -> DummyVecEnv:
    venv = DummyVecEnv([lambda: StackedAgentsEnv("balance", overrides) for _ in range(n_envs)])
    venv.seed(0)
    return venv


def test_agents_as_envs_maps_slots_and_replicates_team_data() -> None:
    overrides = {"num_drones": 4, "max_episode_steps": 3}  # 3 steps, then truncation
    n_envs, m = 2, 4
    wrapped = AgentsAsEnvs(_stacked(n_envs, overrides))
    reference = _stacked(n_envs, overrides)  # the same envs and seeds, unwrapped
    try:
        assert wrapped.num_envs == n_envs * m
        assert wrapped.observation_space.shape == (36,)
        assert wrapped.action_space.shape == (2,)
        assert reference.observation_space.shape == (m, 36)
        obs, ref = wrapped.reset(), reference.reset()
        assert obs.shape == (n_envs * m, 36)
        np.testing.assert_array_equal(obs, ref.reshape(n_envs * m, 36))  # slot = env * m + agent
        assert wrapped.env_is_wrapped(gym.Wrapper) == [False] * (n_envs * m)

        rng = np.random.default_rng(3)
        for step in range(1, 4):
            actions = rng.uniform(-1, 1, (n_envs * m, 2)).astype(np.float32)
            obs, rewards, dones, infos = wrapped.step(actions)
            ref_obs, ref_rewards, ref_dones, ref_infos = reference.step(
                actions.reshape(n_envs, m, 2)
            )
            assert obs.shape == (n_envs * m, 36)
            assert rewards.shape == dones.shape == (n_envs * m,) and len(infos) == n_envs * m
            np.testing.assert_array_equal(obs, ref_obs.reshape(n_envs * m, 36))
            np.testing.assert_array_equal(rewards, np.repeat(ref_rewards, m))
            np.testing.assert_array_equal(dones, np.repeat(ref_dones, m))
            assert [info["agent_index"] for info in infos] == list(range(m)) * n_envs
            for k, info in enumerate(infos):
                env = k // m
                assert info["time"] == ref_infos[env]["time"]
                assert terms_from_info(info) == terms_from_info(ref_infos[env])
            assert len({id(info) for info in infos}) == n_envs * m  # one dict per slot
            assert bool(dones.all()) is (step == 3)
        # at the episode end each slot gets its own drone's row of the terminal observation
        for k, info in enumerate(infos):
            env, agent = divmod(k, m)
            terminal = ref_infos[env]["terminal_observation"]
            assert terminal.shape == (m, 36)
            np.testing.assert_array_equal(info["terminal_observation"], terminal[agent])
            assert info["TimeLimit.truncated"]
    finally:
        wrapped.close()
        reference.close()


def test_make_vec_env_in_both_modes() -> None:
    env = {"num_drones": 4, "max_episode_steps": 3}
    shared = make_vec_env(TrainConfig(mode="shared", n_envs=2, vec_env="dummy", env=env))
    single = make_vec_env(TrainConfig(mode="single", n_envs=2, vec_env="dummy", env=env))
    try:
        assert isinstance(shared, AgentsAsEnvs) and shared.num_envs == 8
        assert shared.observation_space.shape == (36,) and shared.action_space.shape == (2,)
        assert single.num_envs == 2
        assert single.observation_space.shape == (4 * 36,) and single.action_space.shape == (8,)
        shared.reset()
        for _ in range(3):
            _, _, dones, infos = shared.step(np.zeros((8, 2), np.float32))
        assert dones.all()
        assert all(info["episode"]["l"] == 3 for info in infos)  # VecMonitor under the adapter
    finally:
        shared.close()
        single.close()
    with pytest.raises(ConfigError, match=r"task\.nonsense"):
        make_vec_env(TrainConfig(mode="shared", n_envs=2, vec_env="subproc", env={"nonsense": 1}))


# ---------------------------------------------------------------------- info logging
class _RecordingLogger:
    def __init__(self) -> None:
        self.records: dict[str, float] = {}

    def record(self, key: str, value: float, *args: object) -> None:
        self.records[key] = value


def test_episode_info_logger_counts_each_env_once() -> None:
    callback = EpisodeInfoLogger()
    logger = _RecordingLogger()
    callback.model = SimpleNamespace(logger=logger)
    m = 4

    def slots(env_infos: list[dict]) -> list[dict]:
        return [{**info, "agent_index": j} for info in env_infos for j in range(m)]

    steps = [
        (
            [{"reward_alive": 1.0, "reward_tracking": -0.5, "termination_code": 0}] * 2,
            [False, False],
        ),
        (
            [
                {"reward_alive": 1.0, "reward_tracking": -1.5, "termination_code": 2},
                {"reward_alive": 0.0, "reward_tracking": -0.5, "termination_code": 0},
            ],
            [True, True],
        ),
    ]
    for env_infos, env_dones in steps:
        callback.locals = {"infos": slots(env_infos), "dones": np.repeat(env_dones, m)}
        assert callback._on_step()
    callback._on_rollout_end()
    assert logger.records == {
        "reward_terms/alive": pytest.approx(0.75),
        "reward_terms/tracking": pytest.approx(-0.75),
        "termination/cable_slack": 1,  # per env, not per drone slot
        "termination/time_limit": 1,
    }
    logger.records.clear()
    callback._on_rollout_end()  # the counts start again for every rollout
    assert logger.records == {}


# ---------------------------------------------------------------------- LearnedPolicy
class _FakePPO:
    def __init__(self, obs_shape: tuple[int, ...], act_shape: tuple[int, ...]) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, obs_shape, np.float32)
        self.action_space = gym.spaces.Box(-1, 1, act_shape, np.float32)
        self.seen: list[np.ndarray] = []

    def predict(self, x: np.ndarray, deterministic: bool = False) -> tuple[np.ndarray, None]:
        assert deterministic
        self.seen.append(x)
        n = x.shape[0]
        return np.linspace(-3, 3, n * self.action_space.shape[0]).reshape(n, -1), None


def test_check_spaces_messages() -> None:
    shared = LearnedPolicy(_FakePPO((36,), (2,)), name="runs/shared")
    assert shared.shared
    shared.check_spaces(8, 36)
    shared.check_spaces(4, 36)  # a shared policy fits any team size
    with pytest.raises(PolicyLoadError) as info:
        shared.check_spaces(8, 50)
    assert str(info.value) == (
        "runs/shared: policy observes shape (36,), the environment needs (50,) "
        "(8 drones x 50 per drone, shared policy)"
    )
    team = LearnedPolicy(_FakePPO((144,), (8,)), name="runs/team")
    assert not team.shared
    team.check_spaces(4, 36)
    with pytest.raises(PolicyLoadError) as info:
        team.reset(SimpleNamespace(num_agents=8, obs_dim=36), seed=0)
    assert str(info.value) == (
        "runs/team: policy observes shape (144,), the environment needs (288,) "
        "(8 drones x 36 per drone, team policy)"
    )
    assert isinstance(info.value, ValueError)  # the CLI turns it into exit status 2


def test_act_normalises_reshapes_and_clips() -> None:
    obs = np.arange(8, dtype=np.float32).reshape(4, 2)
    team = LearnedPolicy(_FakePPO((8,), (8,)))
    actions = team.act(obs, core=None)
    assert actions.shape == (4, 2) and np.all(np.abs(actions) <= 1.0)
    np.testing.assert_array_equal(team.model.seen[0], obs.reshape(1, 8))
    np.testing.assert_allclose(actions, np.clip(np.linspace(-3, 3, 8).reshape(4, 2), -1, 1))

    mean, std = np.array([1.0, 2.0]), np.array([2.0, 0.5])
    shared = LearnedPolicy(_FakePPO((2,), (2,)), norm=(mean, std, 3.0))
    shared.act(obs, core=None)
    expected = np.clip((obs - mean) / std, -3.0, 3.0)
    np.testing.assert_allclose(shared.model.seen[0], expected, rtol=1e-6)
    assert shared.model.seen[0].dtype == np.float32


def test_load_errors(tmp_path: Path) -> None:
    with pytest.raises(PolicyLoadError, match="no model found"):
        LearnedPolicy.load(tmp_path)
    with pytest.raises(PolicyLoadError, match="no model found"):
        LearnedPolicy.load(tmp_path / "absent.zip")
    (tmp_path / "model.zip").write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(PolicyLoadError, match="cannot load policy"):
        LearnedPolicy.load(tmp_path)


def test_every_committed_train_config_is_valid() -> None:
    """Each ``configs/train/*.yaml`` builds a TrainConfig (every field checked at
    construction: an evaluation baseline its task cannot run, say, would fail here)."""
    folder = Path(__file__).resolve().parents[2] / "configs" / "train"
    names = sorted(p.stem for p in folder.glob("*.yaml"))
    assert {"demo", "balance_mappo", "formation_mappo", "gap_mappo"} <= set(names)
    for name in names:
        load_train_config(resolve_path(name))


def test_a_baseline_the_task_cannot_run_is_refused_at_construction() -> None:
    """radius-feedback reads a radius goal: not an evaluation baseline or a teacher on gap,
    nor a name that is no baseline at all; each error names its field."""
    with pytest.raises(ConfigError, match=r"train\.eval_baselines.*radius-feedback"):
        load_train_config(resolve_path("gap_mappo"), ["eval_baselines=[radius-feedback]"])
    with pytest.raises(ConfigError, match=r"train\.pretrain\.baseline.*radius-feedback"):
        load_train_config(resolve_path("formation_radius"), ["task=gap", "eval_baselines=[]"])
    with pytest.raises(ConfigError, match=r"train\.pretrain\.baseline.*'nonsense'"):
        load_train_config(resolve_path("formation_radius"), ["pretrain.baseline=nonsense"])
    assert load_train_config(resolve_path("formation_radius")).pretrain["baseline"] == (
        "radius-feedback"
    )
