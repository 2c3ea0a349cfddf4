"""Vectorised environments for stable-baselines3, in both training modes.

* ``single``: ``gymnasium.make("rcdpr_env/CableTransport-v0")`` in SB3's Subproc/Dummy
  VecEnv, or all envs in one batched vector env (``vec_env: batched``,
  :class:`BatchedVecEnv`); one policy outputs every drone's command.
* ``shared``: parameter sharing over the PettingZoo API. Each parallel env becomes a
  :class:`StackedAgentsEnv` (``(m, obs_dim)`` observations, ``(m, 2)`` actions), those
  run in Subproc/Dummy VecEnv, and :class:`AgentsAsEnvs` presents every drone as one env
  slot, so a single PPO policy acts for all drones (each drone's experience is a
  separate trajectory with the shared team reward). With ``vec_env: batched`` the
  teams run in one batched vector env presented with stacked per-agent arrays.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecEnvWrapper,
    VecMonitor,
)
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from rcdpr_agents.base import Policy
from rcdpr_agents.mappo import own_and_state
from rcdpr_agents.residual import residual_actions, residual_law
from rcdpr_env.envs.rewards import terms_from_info
from rcdpr_env.envs.vector_env import CableTransportVectorEnv
from rcdpr_train.config import TrainConfig
from rcdpr_train.engines.interrupt import ignore_signals


class StackedAgentsEnv(gym.Env):
    """A PettingZoo parallel env as one Gymnasium env with stacked per-agent arrays."""

    def __init__(self, task: str, overrides: Mapping[str, Any] | None = None) -> None:
        self.metadata = {"render_modes": []}
        import rcdpr_env

        self.penv = rcdpr_env.parallel_env(task=task, **dict(overrides or {}))
        self.agent_names = list(self.penv.possible_agents)
        one_obs = self.penv.observation_space(self.agent_names[0])
        one_act = self.penv.action_space(self.agent_names[0])
        m = len(self.agent_names)
        self.observation_space = gym.spaces.Box(
            np.broadcast_to(one_obs.low, (m, *one_obs.shape)),
            np.broadcast_to(one_obs.high, (m, *one_obs.shape)),
            dtype=np.float32,
        )
        self.action_space = gym.spaces.Box(
            np.broadcast_to(one_act.low, (m, *one_act.shape)),
            np.broadcast_to(one_act.high, (m, *one_act.shape)),
            dtype=np.float32,
        )

    def _stack(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.stack([obs[a] for a in self.agent_names]).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the parallel env; the info is drone 0's (the team's shared info)."""
        super().reset(seed=seed)
        obs, infos = self.penv.reset(seed=seed, options=options)
        return self._stack(obs), infos[self.agent_names[0]]

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One parallel step with row i of ``action`` for drone i."""
        actions = {a: action[i] for i, a in enumerate(self.agent_names)}
        obs, _, terms, truncs, infos = self.penv.step(actions)
        first = self.agent_names[0]
        return (
            self._stack(obs),
            float(sum(terms_from_info(infos[first]).values())),  # the team reward, exactly
            bool(any(terms.values())),
            bool(any(truncs.values())),
            infos[first],
        )

    def close(self) -> None:
        """Close the parallel env."""
        self.penv.close()


class BatchedVecEnv(VecEnv):
    """stable-baselines3's ``VecEnv`` over one :class:`CableTransportVectorEnv`.

    SB3 semantics: an env whose episode ends is reset in the same step, its last
    observation in ``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]``
    set for time-limit ends; seeds given by :meth:`seed` apply to the next
    :meth:`reset`. ``stacked=True`` gives ``(m, obs_dim)`` observations and takes
    ``(m, 2)`` actions per env (for :class:`AgentsAsEnvs`).
    """

    def __init__(self, venv: CableTransportVectorEnv, stacked: bool = False) -> None:
        self.venv = venv
        self.stacked = stacked
        single_obs, single_act = venv.single_observation_space, venv.single_action_space
        assert isinstance(single_obs, gym.spaces.Box) and isinstance(single_act, gym.spaces.Box)
        m = venv.num_agents
        if stacked:
            obs_space = gym.spaces.Box(
                single_obs.low.reshape(m, -1), single_obs.high.reshape(m, -1), dtype=np.float32
            )
            act_space = gym.spaces.Box(
                single_act.low.reshape(m, -1), single_act.high.reshape(m, -1), dtype=np.float32
            )
        else:
            obs_space, act_space = single_obs, single_act
        super().__init__(venv.num_envs, obs_space, act_space)
        self._obs_shape = obs_space.shape
        self._actions: np.ndarray | None = None

    def _shape(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(self._obs_shape)

    def reset(self) -> np.ndarray:
        """Reset every env (with the seeds of :meth:`seed`, once)."""
        obs = [self.venv.reset_env(k, seed) for k, seed in enumerate(self._seeds)]
        self.reset_infos = [info for _, info in obs]
        self._reset_seeds()
        self._reset_options()
        return np.stack([self._shape(o) for o, _ in obs])

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions ``(n_envs, ...)`` for :meth:`step_wait`."""
        self._actions = np.asarray(actions).reshape(self.num_envs, -1)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env together; reset those that ended."""
        assert self._actions is not None, "step_async first"
        results = self.venv.step_envs(self._actions, list(range(self.num_envs)))
        obs = np.empty((self.num_envs, *self._obs_shape), dtype=np.float32)
        rewards = np.empty(self.num_envs, dtype=np.float32)
        dones = np.empty(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = []
        for k, (o, reward, terminated, truncated, info) in enumerate(results):
            info = dict(info)
            info["TimeLimit.truncated"] = truncated and not terminated
            dones[k], rewards[k] = terminated or truncated, reward
            if dones[k]:
                info["terminal_observation"] = self._shape(o)
                o, self.reset_infos[k] = self.venv.reset_env(k)
            obs[k] = self._shape(o)
            infos.append(info)
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def _cores(self, indices: VecEnvIndices) -> list[Any]:
        return [self.venv.cores[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of each env's transport core (``render_mode`` of the vector env)."""
        if attr_name == "render_mode":
            return [self.venv.render_mode for _ in self._get_indices(indices)]
        return [getattr(core, attr_name) for core in self._cores(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of each env's transport core."""
        for core in self._cores(indices):
            setattr(core, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        """Call a method of each env's transport core."""
        return [getattr(c, method_name)(*method_args, **kwargs) for c in self._cores(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """The batched envs carry no Gymnasium wrappers."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> list[np.ndarray | None]:
        """One frame per env (``render_mode="rgb_array"``)."""
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs


class AgentsAsEnvs(VecEnvWrapper):
    """``(n_envs, m, ·)`` → ``(n_envs · m, ·)``: every drone is one slot of a shared policy.

    Slot ``k = env · m + agent``. Each slot's reward is its drone's entry of
    ``info["agent_rewards"]`` (the team reward unless the task's ``agent_reward`` is
    ``local``); dones are the team's, repeated per drone;
    each slot's info is a copy of its env's info with ``agent_index`` and, at episode
    end, that drone's row of ``terminal_observation``.

    ``with_state=True`` (``algo: mappo``, a centralised critic): each slot observes
    ``[own obs | state]``, the state being all m rows of its env flattened (drone 0
    first, the PettingZoo ``state()``), in ``terminal_observation`` too; see
    :func:`rcdpr_agents.mappo.own_and_state`. ``own_obs_dim`` is the per-drone size either way.
    """

    def __init__(self, venv: VecEnv, with_state: bool = False) -> None:
        obs, act = venv.observation_space, venv.action_space
        assert isinstance(obs, gym.spaces.Box) and isinstance(act, gym.spaces.Box)
        self.m = obs.shape[0]
        self.own_obs_dim = int(np.prod(obs.shape[1:]))
        self.with_state = with_state
        low, high = self._slots(obs.low)[0], self._slots(obs.high)[0]
        super().__init__(
            venv,
            observation_space=gym.spaces.Box(low, high, dtype=np.float32),
            action_space=gym.spaces.Box(act.low[0], act.high[0], dtype=np.float32),
        )
        self.num_envs = venv.num_envs * self.m

    def _slots(self, obs: Any) -> np.ndarray:
        """``(..., m, ·)`` per env → one row per slot (``[own | state]`` with_state)."""
        rows = np.asarray(obs).reshape(*np.shape(obs)[:-2], self.m, -1)
        if self.with_state:
            rows = own_and_state(rows)
        return rows.reshape(-1, rows.shape[-1])

    def reset(self) -> np.ndarray:
        """Reset every env; one observation row per drone slot."""
        return self._slots(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        """Group the slots' actions back per env."""
        self.venv.step_async(np.asarray(actions).reshape(self.venv.num_envs, self.m, -1))

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Spread each env's step over its drones' slots."""
        obs, rewards, dones, infos = self.venv.step_wait()
        slot_infos: list[dict[str, Any]] = []
        for info in infos:
            end = info.get("terminal_observation")
            last = None if end is None else self._slots(end)
            for j in range(self.m):
                slot = dict(info)
                slot["agent_index"] = j
                if last is not None:
                    slot["terminal_observation"] = last[j]
                slot_infos.append(slot)
        per_agent = [info.get("agent_rewards") for info in infos]
        slot_rewards = (
            np.concatenate([np.asarray(r) for r in per_agent]).astype(np.float32)
            if all(r is not None for r in per_agent)
            else np.repeat(rewards, self.m)
        )
        return (
            self._slots(obs),
            slot_rewards,
            np.repeat(dones, self.m),
            slot_infos,
        )

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """Per slot: whether its env is wrapped (used by SB3's evaluation helpers)."""
        per_env = self.venv.env_is_wrapped(wrapper_class)
        return [w for w in per_env for _ in range(self.m)]


class LawResidual(VecEnvWrapper):
    """Team-level actions as corrections to a feedback law (``train.residual``).

    Each env's action becomes :func:`~rcdpr_agents.residual.residual_actions` of the
    policy's and the law's on that env's last observation, so the policy learns what to
    add to the law. The law sees the raw observations (this wrapper sits below any
    normalisation) and each env's transport core (``cores``, for its task settings); the
    residual laws are stateless, so episode resets need nothing here.
    """

    def __init__(self, venv: VecEnv, law: Policy, cores: Sequence[Any]) -> None:
        super().__init__(venv)
        self.law, self.cores = law, list(cores)
        self.m = cores[0].num_agents
        self._obs: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        """Reset every env and keep the observations the law acts on."""
        self._obs = np.asarray(self.venv.reset())
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        """The law's actions plus the policy's, per env."""
        assert self._obs is not None, "reset first"
        own = np.asarray(actions, dtype=float).reshape(self.num_envs, self.m, -1)
        rows = self._obs.reshape(self.num_envs, self.m, -1)
        total = np.stack(
            [
                residual_actions(own[k], self.law.act(rows[k], core))
                for k, core in enumerate(self.cores)
            ]
        )
        self.venv.step_async(total.reshape(np.shape(actions)))

    def step_wait(self) -> VecEnvStepReturn:
        """Step; an env that ended was reset, so its observation is the new episode's."""
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = np.asarray(obs)
        return obs, rewards, dones, infos


def _single_env(task: str, overrides: Mapping[str, Any]) -> Callable[[], gym.Env]:
    def make() -> gym.Env:
        import rcdpr_env  # noqa: F401 - registers the env in the worker process

        return gym.make("rcdpr_env/CableTransport-v0", task=task, **dict(overrides))

    return make


def _stacked_env(task: str, overrides: Mapping[str, Any]) -> Callable[[], gym.Env]:
    def make() -> gym.Env:
        return StackedAgentsEnv(task, overrides)  # the parallel env truncates by itself

    return make


def _ignoring_signals(make: Callable[[], gym.Env]) -> Callable[[], gym.Env]:
    """``make`` for a ``SubprocVecEnv`` worker that leaves SIGINT and SIGTERM to the
    training process (:func:`rcdpr_train.engines.interrupt.ignore_signals`)."""

    def build() -> gym.Env:
        ignore_signals()
        return make()

    return build


def _per_agent(venv: VecEnv, cfg: TrainConfig) -> VecEnv:
    """Shared mode: drone slots (with the global state for mappo's critic)."""
    if cfg.mode != "shared":
        return venv
    return AgentsAsEnvs(venv, with_state=cfg.algo == "mappo")


def make_vec_env(cfg: TrainConfig, n_envs: int | None = None) -> VecEnv:
    """The training VecEnv of a config (monitored; normalisation is added by the caller)."""
    n = cfg.n_envs if n_envs is None else n_envs
    if cfg.vec_env == "batched":
        from rcdpr_env import MAX_EPISODE_STEPS

        kwargs = {"max_episode_steps": MAX_EPISODE_STEPS, **dict(cfg.env)}
        batched = CableTransportVectorEnv(n, cfg.task, **kwargs)
        venv: VecEnv = BatchedVecEnv(batched, stacked=cfg.mode == "shared")
        venv.seed(cfg.seed)
        venv = VecMonitor(venv)
        if cfg.residual is not None:
            venv = LawResidual(venv, residual_law(cfg.residual, cfg.task), batched.cores)
        return _per_agent(venv, cfg)
    factory = _single_env if cfg.mode == "single" else _stacked_env
    fns = [factory(cfg.task, cfg.env) for _ in range(n)]
    if cfg.vec_env == "subproc" and n > 1:
        # Build one env here first: bad task settings then raise their ConfigError in
        # this process instead of crashing a worker (a broken pipe and two tracebacks).
        fns[0]().close()
        venv = SubprocVecEnv([_ignoring_signals(fn) for fn in fns])
    else:
        venv = DummyVecEnv(fns)
    venv.seed(cfg.seed)
    venv = VecMonitor(venv)
    return _per_agent(venv, cfg)
