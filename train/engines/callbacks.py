"""stable-baselines3 callbacks: reward-term and termination logging, checkpoints, evaluation."""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from rcdpr_env.envs.rewards import TERMS as REWARD_TERMS
from rcdpr_env.envs.rewards import info_key
from rcdpr_env.envs.terminations import termination_reason
from rcdpr_train.checkpoints import save_checkpoint
from rcdpr_train.config import TrainConfig
from rcdpr_train.engines.interrupt import stop_requested


class EpisodeInfoLogger(BaseCallback):
    """Logs the mean of every reward term and counts of termination reasons per rollout.

    In shared mode every drone slot repeats its env's info; only slot 0 of each env
    (``agent_index == 0``) is counted, so the numbers are per env.
    """

    def __init__(self) -> None:
        super().__init__()
        self.terms: defaultdict[str, list[float]] = defaultdict(list)
        self.reasons: Counter[str] = Counter()

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if info.get("agent_index", 0) != 0:
                continue
            for name in REWARD_TERMS:
                if info_key(name) in info:
                    self.terms[name].append(float(info[info_key(name)]))
            if done:
                self.reasons[termination_reason(info) or "time_limit"] += 1
        return True

    def _on_rollout_end(self) -> None:
        for name, values in self.terms.items():
            self.logger.record(f"reward_terms/{name}", float(np.mean(values)))
        for reason, count in self.reasons.items():
            self.logger.record(f"termination/{reason}", count)
        self.terms.clear()
        self.reasons.clear()


class StopOnRequest(BaseCallback):
    """Ends ``learn`` at the next env step once a signal asked for a stop
    (:mod:`rcdpr_train.engines.interrupt`): SB3 stops when a callback's step returns False."""

    def _on_step(self) -> bool:
        return not stop_requested()


class PeriodicCheckpoint(BaseCallback):
    """Atomic checkpoint (model + VecNormalize) of the run ``cfg`` every
    ``cfg.checkpoint_every`` env steps."""

    def __init__(self, run_dir: Path, cfg: TrainConfig, vecnorm: Any | None) -> None:
        super().__init__()
        self.run_dir, self.cfg, self.vecnorm = run_dir, cfg, vecnorm
        self.every = cfg.checkpoint_every
        self._next = self.every

    def _on_training_start(self) -> None:
        self._next = (self.model.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self._next:
            save_checkpoint(self.run_dir, self.model, self.vecnorm, self.cfg)
            self._next += self.every
        return True


class PeriodicEvaluation(BaseCallback):
    """Every ``every`` env steps, ``evaluate(model)`` the current policy and log its summary."""

    def __init__(self, every: int, evaluate: Callable[[Any], dict[str, dict[str, Any]]]) -> None:
        super().__init__()
        self.every, self.evaluate = every, evaluate
        self._next = every

    def _on_training_start(self) -> None:
        self._next = (self.model.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self._next:
            for policy, summary in self.evaluate(self.model).items():
                for key, value in summary.items():
                    if isinstance(value, (int, float)):
                        self.logger.record(f"eval/{policy}/{key}", value)
            self._next += self.every
        return True
