"""Batched Gymnasium vector env: K teams in one process, controller batched, physics threaded.

``gymnasium.make_vec("rcdpr_env/CableTransport-v0", num_envs=K,
vectorization_mode="vector_entry_point", task=..., **overrides)`` builds this class.
It runs K :class:`~rcdpr_env.envs.core.TransportCore` (one MuJoCo model each); every
control tick of the K teams is one batched controller call and one threaded round of
physics (:func:`rcdpr_env.sim.batch.run_ticks_together`). Env k is the single env
``gymnasium.make(..., **same overrides)`` reset with seed ``seed + k``: the same
observations, rewards, terminations and infos bit for bit (tested against
:class:`gymnasium.vector.SyncVectorEnv`).

Autoreset follows Gymnasium's vector API (``autoreset_mode``: an ``AutoresetMode``
or its name): ``next_step`` by default (the step after an
episode ends resets that env, ignores its action and returns reward 0), ``same_step``
(the final observation and info in ``info["final_obs"]`` / ``info["final_info"]``) or
``disabled`` (reset with ``options={"reset_mask": mask}``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from rcdpr_env.core.geometry import Array
from rcdpr_env.envs.core import StepOutcome, TransportCore
from rcdpr_env.envs.spaces import ACTION_DIM, check_seed, real_actions, team_spaces
from rcdpr_env.sim.batch import PhysicsPool, run_ticks_together
from rcdpr_env.validation import integer

EnvStep = tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]


def _step_core(job: tuple[TransportCore, Array]) -> StepOutcome:
    core, actions = job
    return core.step(actions)


def _autoreset_mode(mode: str | AutoresetMode) -> AutoresetMode:
    """An :class:`AutoresetMode` from itself, its value (``"NextStep"``) or its name in
    any case (``"next_step"``)."""
    if isinstance(mode, AutoresetMode):
        return mode
    for candidate in AutoresetMode:
        if mode in (candidate.value, candidate.name, candidate.name.lower()):
            return candidate
    allowed = [m.name.lower() for m in AutoresetMode]
    raise ValueError(f"autoreset_mode must be one of {allowed}, got {mode!r}")


class CableTransportVectorEnv(VectorEnv):
    """K cable-transport teams stepped together (see the module docstring)."""

    metadata: dict[str, Any] = {  # noqa: RUF012 - per-instance copy below
        "render_modes": ["rgb_array"],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        task: str | None = None,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        **overrides: Any,
    ) -> None:
        num_envs = integer(num_envs, "num_envs", 1)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if max_episode_steps is not None:
            max_episode_steps = integer(max_episode_steps, "max_episode_steps", 1)
        if num_threads is not None:
            num_threads = integer(num_threads, "num_threads", 1)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.max_episode_steps = max_episode_steps
        self.cores = [TransportCore(task, render_mode, **overrides) for _ in range(self.num_envs)]
        first = self.cores[0]
        self.num_agents = first.num_agents
        self.metadata = {
            **type(self).metadata,
            "autoreset_mode": self.autoreset_mode,
            "render_fps": round(1.0 / first.step_dt),
        }
        single_action, single_observation = team_spaces(first.num_agents, first.obs_dim)
        self.single_action_space, self.single_observation_space = single_action, single_observation
        self._action_shape = single_action.shape
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.pool = PhysicsPool(num_threads)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(self.num_envs, dtype=np.bool_)
        self._observations = np.zeros(
            (self.num_envs, *self.single_observation_space.shape), dtype=np.float32
        )
        self._started = False

    @property
    def dt(self) -> float:
        """Duration of one env step (s)."""
        return self.cores[0].step_dt

    # ------------------------------------------------------------------ one env at a time
    def reset_env(
        self, k: int, seed: int | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset env k alone, as ``CableTransportEnv.reset(seed=seed)`` would."""
        seed = check_seed(seed)
        if seed is not None or self._rngs[k] is None:
            self._rngs[k], _ = seeding.np_random(seed)
        rng = self._rngs[k]
        assert rng is not None
        obs, info = self.cores[k].reset(rng)
        self._elapsed[k] = 0
        self._needs_reset[k] = False
        return obs.reshape(-1).copy(), info

    def step_envs(self, actions: Any, indices: Sequence[int]) -> list[EnvStep]:
        """Step the envs ``indices`` with rows of ``actions`` ``(len(indices), 2m)``, no
        autoreset: ``(obs, reward, terminated, truncated, info)`` per env, as the
        single env (under its time limit) returns them. Bad actions raise before any
        env moves."""
        a = real_actions(actions)
        expected = (len(indices), *self._action_shape)
        if a.shape != expected:
            raise ValueError(f"actions must have shape {expected}, got {a.shape}")
        per_env = a.reshape(len(indices), self.num_agents, ACTION_DIM)
        for row, k in enumerate(indices):
            try:
                self.cores[k].validate(per_env[row])
            except ValueError as exc:
                raise ValueError(f"env {k}: {exc}") from exc
        results: list[EnvStep] = []
        for k, step in zip(indices, self._step_cores(per_env, indices), strict=True):
            self._elapsed[k] += 1
            limit = self.max_episode_steps
            truncated = limit is not None and bool(self._elapsed[k] >= limit)
            results.append(
                (
                    step.observations.reshape(-1).copy(),
                    step.reward,
                    step.terminated,
                    truncated,
                    step.info,
                )
            )
            self._needs_reset[k] = step.terminated or truncated
        return results

    def _step_cores(self, per_env: Array, indices: Sequence[int]) -> list[StepOutcome]:
        """``TransportCore.step`` of the envs ``indices`` with validated actions. Cores with
        compiled ticks (``loop.compiled_ticks``) step whole on the pool's
        threads, which overlap one core's Python with another's compiled ticks; otherwise
        the ticks go together, one batched controller call per tick."""
        cores = [self.cores[k] for k in indices]
        if all(core.loop.compiled_ticks for core in cores):
            return self.pool.map(_step_core, list(zip(cores, per_env, strict=True)))
        applied = [core.begin_step(row) for core, row in zip(cores, per_env, strict=True)]
        first = cores[0]
        runs = run_ticks_together(
            [core.loop for core in cores],
            first.task.control_ticks_per_step,
            first.limits,
            self.pool,
        )
        return [
            core.finish_step(run, actions)
            for core, run, actions in zip(cores, runs, applied, strict=True)
        ]

    # ------------------------------------------------------------------ Gymnasium vector API
    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every env (or those of ``options["reset_mask"]``); env k gets ``seed + k``."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (list, tuple)):
            seeds = [check_seed(s) for s in seed]
        else:
            first = check_seed(seed)
            assert first is not None
            seeds = [first + k for k in range(self.num_envs)]
        if len(seeds) != self.num_envs:
            raise ValueError(
                f"seed list must have length num_envs={self.num_envs}, got {len(seeds)}"
            )
        mask = np.ones(self.num_envs, dtype=np.bool_)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) "
                    f"with at least one True, got {mask!r}"
                )
        self._started = True
        infos: dict[str, Any] = {}
        for k in np.flatnonzero(mask):
            self._observations[k], info = self.reset_env(int(k), seeds[k])
            infos = self._add_info(infos, info, int(k))
        return self._observations.copy(), infos

    def step(
        self, actions: Any
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, Any],
    ]:
        """Step every env with ``actions`` ``(K, 2m)``, autoresetting as configured."""
        a = real_actions(actions)
        if a.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {a.shape}")
        if not self._started:
            raise RuntimeError("call reset() before step()")
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=np.bool_)
        truncated = np.zeros(self.num_envs, dtype=np.bool_)
        infos: dict[str, Any] = {}
        restart = self._needs_reset.copy()
        if self.autoreset_mode == AutoresetMode.DISABLED and restart.any():
            raise RuntimeError(
                f"envs {np.flatnonzero(restart).tolist()} ended: reset them with "
                "options={'reset_mask': mask} before stepping (autoreset_mode=disabled)"
            )
        moving = [k for k in range(self.num_envs) if not restart[k]]
        results = dict(zip(moving, self.step_envs(a[moving], moving), strict=True))
        for k in range(self.num_envs):
            if restart[k]:  # next-step autoreset: this step only resets env k
                self._observations[k], info = self.reset_env(k)
            else:
                self._observations[k], rewards[k], terminated[k], truncated[k], info = results[k]
                if self.autoreset_mode == AutoresetMode.SAME_STEP and self._needs_reset[k]:
                    final = {"final_obs": self._observations[k].copy(), "final_info": info}
                    infos = self._add_info(infos, final, k)
                    self._observations[k], info = self.reset_env(k)
            infos = self._add_info(infos, info, k)
        return self._observations.copy(), rewards, terminated, truncated, infos

    def render(self) -> tuple[Any, ...] | None:
        """One ``rgb_array`` frame per env (``render_mode="rgb_array"``), else None."""
        if self.render_mode is None:
            return None
        return tuple(core.render() for core in self.cores)

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the physics threads and release the renderers."""
        pool = getattr(self, "pool", None)  # absent when __init__ failed before making it
        if pool is not None:
            pool.close()
        for core in getattr(self, "cores", ()):
            core.close()
