"""``docs/tutorials/rllib_ppo.py``, RLlib's own PPO on the registered env, for one
iteration of a tiny budget. Runs in ``.venv-rllib`` (``make test-rllib``); the main venv,
which has no Ray, skips it."""

from __future__ import annotations

import pytest

pytest.importorskip("ray", reason="RLlib runs in its own venv: make test-rllib")

from tests.docs.docs_testlib import tutorial


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::UserWarning")
def test_the_rllib_tutorial_trains_an_iteration(capsys: pytest.CaptureFixture) -> None:
    args = ["--iterations", "1", "--fragment", "50", "--episode-steps", "25", "--drones", "3"]
    assert tutorial("rllib_ppo")(args) == 0
    assert "iteration 1: episode return" in capsys.readouterr().out
