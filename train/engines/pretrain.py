"""Imitation warm start of a PPO policy from a baseline (``pretrain:`` in the config).

PPO from scratch spends most of a short budget learning not to crash the team (random
cable rates quickly collide drones or make the tension distribution infeasible). A warm
start copies a baseline first:

1. ``episodes`` seeded episodes of the baseline (seeds ``seed, seed + 1, ...``, disjoint
   from training and evaluation seeds) give ``(observation, action)`` pairs; the
   observation normaliser is initialised with their statistics and the actor's mean is
   fitted to the actions by least squares (Adam, ``epochs`` passes).
2. ``dagger_rounds`` rounds of DAgger (Ross, Gordon, Bagnell 2011): the fitted policy
   flies ``episodes`` new episodes, the baseline labels every state it visits (a
   stateful baseline such as the greedy optimiser, whose ``action`` attribute is where
   its search starts, is re-anchored at the action actually taken before), the pairs
   join the data set and the actor is fitted again. Plain cloning drifts off the
   baseline's state distribution within seconds here (drones collide); DAgger teaches
   the recovery.
3. The action log-std is set to ``log_std``; PPO then improves on the copy.

With ``action_mode: offset`` the baseline (which commands rates) flies the same task
through the rate interface, and each step is labelled with the offset action of the
cable direction the baseline reaches ``lead`` later (the offset law's and the filter's
lag, :func:`offset_lead_steps`), and the labels replayed in the offset interface give
the observations: the clone then steers where the baseline goes. DAgger needs a
baseline that can label the learner's states in its own interface, so it is refused
there. With ``action_mode: polar_rate`` the baseline's rate actions are converted
exactly into that interface (:func:`polar_rate_actions`), so cloning and DAgger work as
in the rate interface (not for the greedy optimiser, whose search starts from its own last
rate action, which DAgger re-anchors and the relabelling cannot).

4. For the first ``critic_rollouts`` rollouts of PPO only the critic learns
   (:class:`FrozenActor`): a fresh critic's advantages are noise, and PPO steps on
   them would walk the cloned policy away from the baseline before the critic can
   tell better from worse.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from rcdpr_agents.base import Policy, run_episode
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.validation import ConfigError

PRETRAIN_KEYS = {
    "baseline",
    "episodes",
    "epochs",
    "batch_size",
    "learning_rate",
    "log_std",
    "seed",
    "dagger_rounds",
    "critic_rollouts",
    "baseline_options",
}
DEFAULTS: dict[str, Any] = {
    "episodes": 8,
    "epochs": 40,
    "batch_size": 512,
    "learning_rate": 1e-3,
    "log_std": -2.0,
    "seed": 20_000,
    "dagger_rounds": 0,
    "critic_rollouts": 0,
    "baseline_options": {},
}


def check_pretrain(spec: Mapping[str, Any]) -> None:
    """Validate a ``pretrain:`` mapping (empty means no warm start)."""
    for key in spec:
        if key not in PRETRAIN_KEYS:
            raise ConfigError(
                f"train.pretrain.{key}", f"unknown key; allowed: {sorted(PRETRAIN_KEYS)}"
            )
    if spec and "baseline" not in spec:
        raise ConfigError("train.pretrain.baseline", "missing (e.g. greedy)")
    if not isinstance(spec.get("baseline_options", {}), Mapping):
        raise ConfigError("train.pretrain.baseline_options", "must be a mapping")
    for key in ("episodes", "epochs", "batch_size", "dagger_rounds", "critic_rollouts"):
        value = spec.get(key, DEFAULTS.get(key, 1))
        smallest = 0 if key in ("dagger_rounds", "critic_rollouts") else 1
        if not isinstance(value, int) or isinstance(value, bool) or value < smallest:
            raise ConfigError(
                f"train.pretrain.{key}", f"must be an integer >= {smallest}, got {value!r}"
            )


class _Recorder:
    """Wraps a policy and keeps every (observations, actions) pair it produces."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self.observations: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []

    def reset(self, core: TransportCore, seed: int | None) -> None:
        self.policy.reset(core, seed)

    def act(self, observations: np.ndarray, core: TransportCore) -> np.ndarray:
        actions = self.policy.act(observations, core)
        self.observations.append(np.array(observations, dtype=np.float32))
        self.actions.append(np.array(actions, dtype=np.float32))
        return actions


class _Labeller:
    """Flies ``learner`` and records, for every state, what ``expert`` would do there."""

    def __init__(self, learner: Policy, expert: Policy) -> None:
        self.learner, self.expert = learner, expert
        self.observations: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.previous: np.ndarray | None = None

    def reset(self, core: TransportCore, seed: int | None) -> None:
        self.learner.reset(core, seed)
        self.expert.reset(core, seed)
        self.previous = None

    def act(self, observations: np.ndarray, core: TransportCore) -> np.ndarray:
        if self.previous is not None and hasattr(self.expert, "action"):
            self.expert.action = self.previous.copy()  # re-anchor a stateful expert
        label = self.expert.act(observations, core)
        actions = self.learner.act(observations, core)
        self.observations.append(np.array(observations, dtype=np.float32))
        self.actions.append(np.array(label, dtype=np.float32))
        self.previous = np.array(actions, dtype=float)
        return actions


def offset_coordinates(core: TransportCore, max_offset: float) -> np.ndarray:
    """The offset action ``(m, 2)`` that targets each cable's current reference direction.

    The inverse of the offset interface's target (see ``ActionInterface.offset_rates``):
    polar angle and azimuth arc from the rest direction, in the action frame, divided by
    ``max_offset`` and clipped to [−1, 1]. ``core`` may run either interface.
    """
    n = core.frame_directions()
    polar0, azimuth0 = core.actions.rest_polar, core.actions.rest_azimuth
    polar = np.arccos(np.clip(n[:, 2], -1.0, 1.0))
    turn = np.angle(np.exp(1j * (np.arctan2(n[:, 1], n[:, 0]) - azimuth0)))
    arc = turn * np.maximum(np.sin(polar0), 0.1)
    return np.clip(np.stack([arc, polar - polar0], axis=1) / max_offset, -1.0, 1.0)


def check_labeller(baseline: str, task: str, env_overrides: Mapping[str, Any]) -> None:
    """Refuse a baseline that cannot label ``task`` in ``env_overrides``' interface: one
    ``task`` cannot run (:func:`~rcdpr_agents.baselines.baselines_for`), and the greedy
    optimiser with ``action_mode: polar_rate`` (module docstring)."""
    from rcdpr_agents.baselines import baselines_for

    allowed = baselines_for(task)
    if baseline not in allowed:
        raise ConfigError(
            "train.pretrain.baseline", f"{baseline!r} is not one of {task}'s {allowed}"
        )
    if env_overrides.get("action_mode") == "polar_rate" and baseline == "greedy":
        raise ConfigError(
            "train.pretrain.baseline",
            "greedy's search starts from its own last rate action, which the polar_rate "
            "relabelling cannot re-anchor: not with action_mode: polar_rate",
        )


def polar_rate_actions(core: TransportCore, rate_actions: np.ndarray) -> np.ndarray:
    """The ``polar_rate`` actions ``(m, 2)`` whose target ω, at ``core``'s state, is the
    one ``rate_actions`` command through the rate interface.

    The polar channel is the rate interface's v channel already; the azimuth speed
    ``max_rate · a_0`` along u becomes the azimuth offset whose error, times
    ``offset_gain · sin θ``, gives that speed (``ActionInterface._polar_rate_rates``).
    Exact while that offset is within ±``max_offset`` (clipped beyond) and the cable is
    off the vertical; ``core`` may run either interface.
    """
    task = core.task
    n = core.frame_directions()
    sin_polar = np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-9)
    error = task.max_rate * rate_actions[:, 0] / (task.offset_gain * sin_polar)
    turn = np.angle(np.exp(1j * (np.arctan2(n[:, 1], n[:, 0]) + error - core.actions.rest_azimuth)))
    arc = turn * np.maximum(np.sin(core.actions.rest_polar), 0.1) / task.max_offset
    return np.stack([np.clip(arc, -1.0, 1.0), rate_actions[:, 1]], axis=1)


class _PolarRateExpert:
    """A rate-commanding baseline's actions, relabelled for ``action_mode: polar_rate``
    (:func:`polar_rate_actions`): they fly the same target rates in that interface, so
    the learner's own states can be labelled (DAgger)."""

    def __init__(self, expert: Policy) -> None:
        self.expert = expert

    def reset(self, core: TransportCore, seed: int | None) -> None:
        self.expert.reset(core, seed)

    def act(self, observations: np.ndarray, core: TransportCore) -> np.ndarray:
        return polar_rate_actions(core, np.asarray(self.expert.act(observations, core)))


def offset_lead_steps(core: TransportCore) -> int:
    """Env steps by which an offset target leads the direction it produces: the offset
    law's time constant ``1 / offset_gain`` plus the rate filter's ``2τ``."""
    lag = 1.0 / core.task.offset_gain + 2.0 * core.task.action_time_constant
    return max(0, round(lag / core.step_dt))


def _collect_offset_labels(
    task: str,
    env_overrides: Mapping[str, Any],
    baseline: str,
    episodes: int,
    seed: int,
    options: Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray]:
    """Offset-interface demonstrations of a rate-commanding baseline (module docstring).

    Per episode: the baseline flies through the rate interface and every step is
    labelled with the offset of the direction its cables reach ``lead`` steps later;
    then the labels are replayed, open loop, in the offset interface on the same seed,
    and the observations recorded there are the ones paired with them. The learner is
    thus fitted on observations of its own interface (own rates, own last action), not
    on the baseline's.
    """
    from rcdpr_agents.baselines import make_baseline
    from rcdpr_train.report.evaluate import baseline_overrides

    expert = make_baseline(baseline, task, **options)
    learner_core = TransportCore(task, **dict(env_overrides))
    expert_core = TransportCore(task, **baseline_overrides(env_overrides))
    lead, reach = offset_lead_steps(learner_core), learner_core.task.max_offset
    observations, labels = [], []
    try:
        for k in range(episodes):
            reached: list[np.ndarray] = []

            def record(c: TransportCore, a: Any, o: Any, store: list[np.ndarray] = reached) -> None:
                store.append(offset_coordinates(c, reach))

            run_episode(expert_core, expert, seed + k, on_step=record)
            targets = np.stack(reached)
            episode_labels = targets[np.minimum(np.arange(len(targets)) + lead, len(targets) - 1)]
            obs, _ = learner_core.reset(np.random.default_rng(seed + k))
            for action in episode_labels:
                observations.append(obs)
                labels.append(action)
                outcome = learner_core.step(action)
                if outcome.terminated:
                    break
                obs = outcome.observations
    finally:
        expert_core.close()
        learner_core.close()
    return np.stack(observations).astype(np.float32), np.stack(labels).astype(np.float32)


def collect(
    task: str,
    env_overrides: Mapping[str, Any],
    baseline: str,
    episodes: int,
    seed: int,
    learner: Policy | None = None,
    options: Mapping[str, Any] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-step observations ``(N, m, obs_dim)`` and the baseline's actions ``(N, m, 2)``.

    Without ``learner`` the baseline flies; with one, the learner flies and the
    baseline labels the visited states (DAgger). With ``action_mode: offset`` the labels
    are offset actions (module docstring); with ``polar_rate``, the baseline's rates
    relabelled in that interface (:func:`polar_rate_actions`).
    """
    from rcdpr_agents.baselines import make_baseline

    if env_overrides.get("action_mode") == "offset":
        if learner is not None:
            raise ConfigError("train.pretrain.dagger_rounds", "must be 0 with action_mode: offset")
        return _collect_offset_labels(task, env_overrides, baseline, episodes, seed, options or {})

    check_labeller(baseline, task, env_overrides)
    expert: Policy = make_baseline(baseline, task, **dict(options or {}))
    if env_overrides.get("action_mode") == "polar_rate":
        expert = _PolarRateExpert(expert)
    recorder: _Recorder | _Labeller = (
        _Recorder(expert) if learner is None else _Labeller(learner, expert)
    )
    core = TransportCore(task, **dict(env_overrides))
    try:
        for k in range(episodes):
            run_episode(core, recorder, seed + k)
    finally:
        core.close()
    return np.stack(recorder.observations), np.stack(recorder.actions)


def _fit(model: Any, x: np.ndarray, y: np.ndarray, p: Mapping[str, Any], seed: int) -> float:
    """Least-squares fit of the actor's mean to ``y`` on (normalised) ``x``; final MSE."""
    policy = model.policy
    device = policy.device
    xt = torch.as_tensor(x, dtype=torch.float32, device=device)
    yt = torch.as_tensor(y, dtype=torch.float32, device=device)
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    if policy.share_features_extractor:
        params += list(policy.features_extractor.parameters())
    optimiser = torch.optim.Adam(params, lr=float(p["learning_rate"]))
    generator = torch.Generator().manual_seed(seed)
    batch = int(p["batch_size"])
    loss = torch.tensor(0.0)
    for _ in range(int(p["epochs"])):
        order = torch.randperm(len(xt), generator=generator)
        for start in range(0, len(xt), batch):
            idx = order[start : start + batch]
            features = policy.extract_features(xt[idx], policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
            loss = torch.mean((mean - yt[idx]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return float(loss.detach())


def warm_start(
    model: Any,
    vecnorm: Any | None,
    spec: Mapping[str, Any],
    task: str,
    env_overrides: Mapping[str, Any],
    shared: bool,
) -> dict[str, Any]:
    """Fit ``model``'s actor to the baseline (cloning, then DAgger); the fit's statistics."""
    from rcdpr_agents.learned import LearnedPolicy, norm_from_vecnormalize

    p = {**DEFAULTS, **dict(spec)}
    baseline, episodes, seed = str(p["baseline"]), int(p["episodes"]), int(p["seed"])

    def flatten(obs: np.ndarray, act: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if shared:
            return obs.reshape(-1, obs.shape[-1]), act.reshape(-1, 2)
        return obs.reshape(obs.shape[0], -1), act.reshape(act.shape[0], -1)

    options = dict(p["baseline_options"])
    x, y = flatten(*collect(task, env_overrides, baseline, episodes, seed, options=options))
    if vecnorm is not None and vecnorm.norm_obs:
        vecnorm.obs_rms.mean = x.mean(axis=0).astype(np.float64)
        vecnorm.obs_rms.var = x.var(axis=0).astype(np.float64)
        vecnorm.obs_rms.count = float(len(x))
    norm = norm_from_vecnormalize(vecnorm)

    def normalised(data: np.ndarray) -> np.ndarray:
        if norm is None:
            return data
        mean, std, clip = norm
        return np.clip((data - mean) / std, -clip, clip)

    history = [_fit(model, normalised(x), y, p, seed)]
    for r in range(int(p["dagger_rounds"])):
        learner = LearnedPolicy(model, norm, "dagger", task)
        round_seed = seed + (r + 1) * 1000
        xr, yr = flatten(
            *collect(task, env_overrides, baseline, episodes, round_seed, learner, options=options)
        )
        x, y = np.concatenate([x, xr]), np.concatenate([y, yr])
        history.append(_fit(model, normalised(x), y, p, round_seed))
    with torch.no_grad():
        model.policy.log_std.fill_(float(p["log_std"]))
    return {
        "samples": float(len(x)),
        "final_mse": history[-1],
        "mse_per_round": history,
        "action_var": float(np.var(y)),
    }


class FrozenActor(BaseCallback):
    """Freezes the actor (mean network and log-std) for the first ``rollouts`` PPO updates.

    Frozen parameters get no gradient, so the optimiser leaves them alone while the
    value loss trains the critic on returns of the cloned policy.
    """

    def __init__(self, rollouts: int) -> None:
        super().__init__()
        self.rollouts = int(rollouts)
        self._seen = 0

    def _actor_parameters(self) -> list[torch.nn.Parameter]:
        policy: Any = self.model.policy
        return [
            *policy.mlp_extractor.policy_net.parameters(),
            *policy.action_net.parameters(),
            policy.log_std,
        ]

    def _on_rollout_end(self) -> None:
        frozen = self._seen < self.rollouts
        for parameter in self._actor_parameters():
            parameter.requires_grad_(not frozen)
        self._seen += 1

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        for parameter in self._actor_parameters():
            parameter.requires_grad_(True)
