"""PettingZoo face of the cable transport environment (one agent per drone)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from rcdpr_env import MAX_EPISODE_STEPS
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.observations import OBS_LIMIT
from rcdpr_env.envs.spaces import (
    ACTION_DIM,
    RENDER_MODES,
    CoreFace,
    agent_name,
    agent_spaces,
    check_render_mode,
    check_seed,
    real_actions,
)
from rcdpr_env.validation import ConfigError, integer

AgentID = str
Observation = NDArray[np.float32]
Action = NDArray[np.float32]


class CableTransportParallelEnv(CoreFace, ParallelEnv[AgentID, Observation, Action]):
    r"""## Description

    The multi-agent face of the cable transport environment: one agent per drone,
    ``"drone_0"`` … ``"drone_{m-1}"``, all acting at once (PettingZoo Parallel API).
    The physics, the paper's controller running inside each step, the tasks, the
    action basis, the observation layout, the reward terms, the starting state and the
    termination reasons are exactly those of the Gymnasium face: see
    :class:`rcdpr_env.envs.gym_env.CableTransportEnv`, whose env card this one only
    complements. Both faces run the same :class:`rcdpr_env.envs.core.TransportCore`.

    ```python
    import rcdpr_env

    env = rcdpr_env.parallel_env(task="formation", num_drones=8)
    observations, infos = env.reset(seed=0)
    actions = {agent: env.action_space(agent).sample() for agent in env.agents}
    observations, rewards, terminations, truncations, infos = env.step(actions)
    ```

    ## Action Space

    Per agent ``Box(-1, 1, (2,), float32)``: drone ``i``'s ``(a_i0, a_i1)``, the
    azimuth and elevation rates of its cable in the tangent basis of the action frame
    (see the Gymnasium env card; the zero action is the paper's eq. 29 when
    ``action_frame`` is ``payload``). Values outside ``[-1, 1]`` are clipped. A missing
    agent, an unknown agent, a wrong shape or a NaN / inf action raise ``ValueError``
    naming the agent.

    ## Observation Space

    Per agent ``Box(-10, 10, (obs_dim,), float32)`` with ``obs_dim = 30 + 3k``
    (``k = neighbours``, 2 by default: 36): the agent's own row of the observation
    table of the Gymnasium env card (shared payload error and twist, own cable, own
    tension, goal, own rate, own last action, k nearest neighbours). Every agent gets its own array.

    ``state()`` is the global observation, the concatenation of every agent's row,
    drone 0 first: ``state_space = Box(-10, 10, (m · obs_dim,), float32)``, equal to
    the Gymnasium face's observation.

    ## Rewards

    With ``agent_reward: team`` (the default) every agent receives the team reward, the
    weighted sum of the terms ``infos[agent]["reward_<term>"]`` (table in the Gymnasium
    env card). With ``agent_reward: local`` drone i receives its own share
    (``infos[agent]["agent_rewards"][i]``): its own summand of the terms that are means
    over cables (tension balance, smoothness), its half of the pair penalties it is part
    of, and the shared terms; the mean over agents is the team reward.

    ## Starting State

    As in the Gymnasium face. ``reset(seed=s)`` draws everything random from
    ``np.random.default_rng(s)``: the same seed gives the same trajectory bit for bit.
    ``reset()`` without a seed continues the env's generator (seeded by the last seeded
    reset, or fresh OS entropy when the env was never seeded), like Gymnasium.

    ## Episode End

    On a termination (reasons in the Gymnasium env card) every agent's termination is
    True; every agent's truncation is True when the episode reaches
    ``max_episode_steps`` (400 by default, 20 s), as with Gymnasium's ``TimeLimit``.
    After either, ``agents`` is empty until the next ``reset``.

    ## Info

    ``infos[agent]`` is the core info dict of the Gymnasium face (each agent gets its
    own copy) plus ``"agent_index"`` (``i`` for ``"drone_i"``).

    ## Arguments

    ```python
    rcdpr_env.parallel_env(task="balance", render_mode=None, max_episode_steps=400, **overrides)
    rcdpr_env.env(task="balance", **same)  # the AEC face: agents act in turn
    ```

    ``task``, ``render_mode`` and ``overrides`` as in the Gymnasium env card
    (every :class:`rcdpr_env.envs.tasks.TaskConfig` field); ``max_episode_steps``: the
    episode length before truncation (400), also accepted as ``max_cycles``, PettingZoo's
    name for it. ``rcdpr_env.env`` is this env through PettingZoo's ``parallel_to_aec``:
    the drones act one after another and the physics step runs once the last has acted.

    ## Version History

    * v0: initial version. Since 0.1.0 the info is flat and tensor-friendly
      (``reward_<term>`` floats and an integer ``termination_code`` replace the
      ``reward_terms`` dict and the ``termination_reason`` string); observations, rewards
      and dynamics are unchanged, so results stay comparable.
    """

    # Each instance sets its own render_fps: an overridable attribute, not a ClassVar.
    metadata: dict[str, Any] = {  # noqa: RUF012
        "name": "rcdpr_cable_transport_v0",
        "render_modes": list(RENDER_MODES),
        "is_parallelizable": True,
        "render_fps": 20,
    }

    def __init__(
        self,
        task: str | None = None,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        max_cycles: int | None = None,
        **overrides: Any,
    ) -> None:
        check_render_mode(render_mode)
        if max_cycles is not None:  # PettingZoo's usual name for the episode limit
            if max_episode_steps is not None and max_episode_steps != max_cycles:
                raise ConfigError(
                    "max_cycles",
                    f"is an alias of max_episode_steps; got both ({max_cycles!r} and "
                    f"{max_episode_steps!r})",
                )
            max_episode_steps = max_cycles
        if max_episode_steps is None:
            max_episode_steps = MAX_EPISODE_STEPS
        steps = integer(max_episode_steps, "max_episode_steps", 1)
        self.core = TransportCore(task, render_mode, **overrides)
        self.render_mode = render_mode
        self.max_episode_steps = steps
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.core.step_dt)}
        m, obs_dim = self.core.num_agents, self.core.obs_dim
        self.possible_agents = [agent_name(i) for i in range(m)]
        self.agents: list[AgentID] = []
        boxes = {agent: agent_spaces(obs_dim) for agent in self.possible_agents}
        self._act_boxes = {agent: act for agent, (act, _) in boxes.items()}
        self._obs_boxes = {agent: obs for agent, (_, obs) in boxes.items()}
        # PettingZoo's optional dicts, holding the very same space objects.
        self.observation_spaces = dict[AgentID, spaces.Space](self._obs_boxes)
        self.action_spaces = dict[AgentID, spaces.Space](self._act_boxes)
        self.state_space = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (m * obs_dim,), np.float32)
        self._rng = np.random.default_rng()
        self._steps = 0

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: AgentID) -> spaces.Box:
        """``Box(-10, 10, (obs_dim,), float32)`` (the same object on every call)."""
        return self._obs_boxes[agent]

    def action_space(self, agent: AgentID) -> spaces.Box:
        """``Box(-1, 1, (2,), float32)`` (the same object on every call)."""
        return self._act_boxes[agent]

    def state(self) -> NDArray[np.float32]:
        """The global observation: every agent's latest row concatenated, drone 0 first."""
        return self.core.last_obs.reshape(-1).astype(np.float32, copy=True)

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[AgentID, Observation], dict[AgentID, dict[str, Any]]]:
        """Start an episode; ``seed`` reseeds the env's generator (``default_rng(seed)``)."""
        seed = check_seed(seed)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        obs, info = self.core.reset(self._rng)
        self.agents = self.possible_agents[:]
        self._steps = 0
        if self.render_mode == "human":
            self.core.render()
        return self._observations(obs), self._infos(info)

    def step(
        self, actions: dict[AgentID, Any]
    ) -> tuple[
        dict[AgentID, Observation],
        dict[AgentID, float],
        dict[AgentID, bool],
        dict[AgentID, bool],
        dict[AgentID, dict[str, Any]],
    ]:
        """Advance one env step with one ``(2,)`` action per live agent."""
        if not self.agents:
            raise RuntimeError("no live agents: call reset() before step()")
        if not isinstance(actions, Mapping):
            raise ValueError(
                f"actions must be a dict of agent name -> action, got {type(actions).__name__}"
            )
        unknown = sorted(set(actions) - set(self.agents), key=str)
        if unknown:
            raise ValueError(f"actions given for unknown or finished agents: {unknown}")
        rows = []
        for agent in self.possible_agents:
            if agent not in actions:
                raise ValueError(f"no action for {agent}")
            a = real_actions(actions[agent], f"action for {agent}")
            if a.shape != (ACTION_DIM,):
                raise ValueError(
                    f"action for {agent} must have shape {(ACTION_DIM,)}, got {a.shape}"
                )
            rows.append(a)
        out = self.core.step(np.stack(rows))
        self._steps += 1
        truncated = self._steps >= self.max_episode_steps
        agents = self.agents
        rewards = {agent: float(out.info["agent_rewards"][i]) for i, agent in enumerate(agents)}
        terminations = dict.fromkeys(agents, out.terminated)
        truncations = dict.fromkeys(agents, truncated)
        observations, infos = self._observations(out.observations), self._infos(out.info)
        if out.terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.core.render()
        return observations, rewards, terminations, truncations, infos

    # ------------------------------------------------------------------ helpers
    def _observations(self, obs: NDArray[np.float32]) -> dict[AgentID, Observation]:
        return {agent: obs[i].copy() for i, agent in enumerate(self.possible_agents)}

    def _infos(self, info: dict[str, Any]) -> dict[AgentID, dict[str, Any]]:
        """One independent copy of the team's info per agent. The info holds only arrays,
        numbers and strings: copying the arrays is a deep copy, at a fraction of
        ``copy.deepcopy``'s cost."""

        def own(value: Any) -> Any:
            return value.copy() if isinstance(value, np.ndarray) else value

        return {
            agent: {**{key: own(value) for key, value in info.items()}, "agent_index": i}
            for i, agent in enumerate(self.possible_agents)
        }
