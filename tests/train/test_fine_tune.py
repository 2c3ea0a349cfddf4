"""``init_from``: a new run that starts from another run's weights (fine-tuning)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import torch
from stable_baselines3 import PPO

from rcdpr_agents.learned import LearnedPolicy
from rcdpr_env.validation import ConfigError
from rcdpr_train.config import load_train_config
from rcdpr_train.engines.ppo import train
from tests.train.train_cli_testlib import TINY_SHARED_CONFIG


def _tiny(**changes: Any) -> dict[str, Any]:
    ppo = {**TINY_SHARED_CONFIG["ppo"], **changes.pop("ppo", {})}
    return {**TINY_SHARED_CONFIG, **changes, "ppo": ppo}


def _weights(run_dir: Path) -> dict[str, torch.Tensor]:
    return LearnedPolicy.load(run_dir).model.policy.state_dict()


def _largest_difference(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> float:
    assert a.keys() == b.keys()
    return max(float((a[k] - b[k]).abs().max()) for k in a)


@pytest.mark.parametrize("algo", ["ppo", "mappo"])
def test_a_fine_tuned_run_starts_from_the_source_weights(tmp_path: Path, algo: str) -> None:
    source = tmp_path / "source"
    assert train(load_train_config(_tiny(algo=algo)), source, progress_bar=False)
    # A learning rate of 1e-9 keeps the weights where the run started: at the source's
    # when fine-tuning, at a fresh initialisation otherwise (which is far from them).
    still = {"learning_rate": 1e-9}
    tuned, fresh = tmp_path / "tuned", tmp_path / "fresh"
    assert train(
        load_train_config(_tiny(algo=algo, seed=1, init_from=str(source), ppo=still)),
        tuned,
        progress_bar=False,
    )
    assert train(load_train_config(_tiny(algo=algo, seed=1, ppo=still)), fresh, progress_bar=False)
    assert _largest_difference(_weights(source), _weights(tuned)) < 1e-6
    assert _largest_difference(_weights(source), _weights(fresh)) > 1e-2
    # The fine-tuned run counts its own steps and records where it started.
    assert (
        PPO.load(tuned / "model.zip", device="cpu").num_timesteps
        == TINY_SHARED_CONFIG["total_timesteps"]
    )
    assert f"init_from: {source}" in (tuned / "config.yaml").read_text()


def test_a_source_that_does_not_fit_is_refused_before_the_run_folder_is_made(
    tmp_path: Path,
) -> None:
    source = tmp_path / "source"
    assert train(load_train_config(_tiny()), source, progress_bar=False)
    wider = load_train_config(
        _tiny(init_from=str(source), ppo={"policy_kwargs": {"net_arch": [32]}})
    )
    with pytest.raises(ConfigError, match=r"train\.init_from.*do not fit"):
        train(wider, tmp_path / "wider", progress_bar=False)
    missing = load_train_config(_tiny(init_from=str(tmp_path / "nowhere")))
    with pytest.raises(ConfigError, match=r"train\.init_from.*no run folder"):
        train(missing, tmp_path / "missing", progress_bar=False)
    assert not (tmp_path / "wider").exists() and not (tmp_path / "missing").exists()


def test_a_source_with_observation_normalisation_is_refused(tmp_path: Path) -> None:
    source = tmp_path / "normalised"
    assert train(load_train_config(_tiny(normalize_obs=True)), source, progress_bar=False)
    with pytest.raises(ConfigError, match=r"train\.init_from.*normalize_obs"):
        train(load_train_config(_tiny(init_from=str(source))), tmp_path / "t", progress_bar=False)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"init_from": ""}, "must be a run folder"),
        ({"init_from": 3}, "must be a run folder"),
        (
            {"init_from": "policies/x", "pretrain": {"baseline": "tension-feedback"}},
            "one warm start at a time",
        ),
    ],
)
def test_bad_init_from_names_the_field(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=rf"train\.init_from.*{message}"):
        load_train_config(_tiny(**changes))
