"""Property-based fuzz of the CLIs' arguments: a clear error before any work, or a run.

Each example is an ``rcdpr-train`` or ``rcdpr-eval`` command line with one setting drawn
from the keys the CLIs accept (and a few they do not) and a value drawn from numbers,
non-numbers, YAML that does not parse, and YAML of the wrong shape. The CLI is called
in-process, as its console script does. Allowed outcomes: exit status 2 with a one-line
``PROG: error: ...`` naming the setting, and nothing written; or a finished run (every
training run here is tiny: ``TINY`` plus 64 drone slots, an evaluation of one
episode of the zero policy). Never a traceback, another exit status, or a folder a rerun cannot use.
"""

from __future__ import annotations

import json
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rcdpr_train.cli import eval_main, train_main
from tests.train.train_cli_testlib import TINY, assert_one_line_error

VALUES = [
    "-1",
    "0",
    "1",
    "0.5",
    "2.5",
    "1e999",
    ".inf",
    "-.inf",
    ".nan",
    "nan",
    "abc",
    "true",
    "null",
    "",
    "[",
    "{",
    "[1, 2]",
    "[-1]",
    "{a: 1}",
    "'0.5'",
    "5e-1",
]
TRAIN_KEYS = [
    "task",
    "engine",
    "rllib.policies",
    "n_envs",
    "seed",
    "mode",
    "algo",
    "vec_env",
    "normalize_obs",
    "normalize_reward",
    "checkpoint_every",
    "eval_episodes",
    "eval_seed",
    "eval_baselines",
    "device",
    "torch_threads",
    "ppo.gamma",
    "ppo.learning_rate",
    "ppo.n_steps",
    "ppo.clip_range",
    "ppo.ent_coef",
    "ppo.policy_kwargs.net_arch",
    "ppo.policy_kwargs",
    "ppo.unknown",
    "env.max_rate",
    "env.num_drones",
    "env.neighbours",
    "env.action_mode",
    "env.max_offset",
    "env.reward_weights.alive",
    "env.reward_weights",
    "env.system_overrides",
    "env.unknown",
    "unknown",
]
ENV_KEYS = [
    "max_rate",
    "num_drones",
    "neighbours",
    "action_time_constant",
    "control_ticks_per_step",
    "action_delay_steps",
    "reward_weights.tracking",
    "goal.changes",
    "reference.ramp_time",
    "wind_force_std",
    "unknown",
]
# A soak run sets RCDPR_FUZZ_EXAMPLES (make test-explore) with --hypothesis-profile=explore.
EXAMPLES = int(os.environ.get("RCDPR_FUZZ_EXAMPLES", "40"))


def _outcome(main, argv: list[str], capsys) -> tuple[int, str]:
    """Exit status and stderr of ``main(argv)`` (argparse exits through SystemExit)."""
    try:
        code = main(argv)
    except SystemExit as stop:
        code = int(stop.code or 0)
    return code, capsys.readouterr().err


def _check(code: int, err: str, prog: str, needle: str) -> None:
    """Success, or exit 2 with one error line naming ``needle`` (argparse's own errors
    put their usage lines before it, as every argparse program does)."""
    if code == 0:
        return
    lines = err.strip().splitlines()
    if lines and lines[0].startswith("usage:"):
        lines = [line for line in lines if not line.startswith(("usage:", " "))]
    assert_one_line_error((code, "\n".join(lines)), prog, needle)


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(key=st.sampled_from(TRAIN_KEYS), value=st.sampled_from(VALUES))
def test_train_arguments(key: str, value: str, tmp_path_factory, capsys) -> None:
    run_dir = tmp_path_factory.mktemp("fuzz") / "run"
    argv = ["--config", "demo", "--run-dir", str(run_dir), "--no-progress", *TINY]
    argv += ["-o", "total_timesteps=64", "-o", f"{key}={value}"]
    code, err = _outcome(train_main, argv, capsys)
    _check(code, err, "rcdpr-train", key.split(".")[-1])
    if code == 0:
        assert json.loads((run_dir / "checkpoints" / "latest.json").read_text())["step"] >= 64
    else:
        assert not run_dir.exists(), "a refused run left a folder behind"


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    option=st.sampled_from(["-e"] * 3 + ["--seed", "--episodes", "--task"]),
    key=st.sampled_from(ENV_KEYS),
    value=st.sampled_from(VALUES),
)
def test_eval_arguments(option: str, key: str, value: str, tmp_path_factory, capsys) -> None:
    out = tmp_path_factory.mktemp("fuzz") / "eval"
    argv = ["--policy", "zero", "--task", "formation", "--episodes", "1", "--out", str(out)]
    argv += [option, f"{key}={value}" if option == "-e" else value]
    code, err = _outcome(eval_main, argv, capsys)
    _check(code, err, "rcdpr-eval", key.split(".")[-1] if option == "-e" else option.strip("-"))
    if code == 0:
        assert (out / "results.json").is_file()
    else:
        assert not (out / "results.json").exists(), "a refused evaluation wrote results"
