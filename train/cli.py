"""Console scripts: ``rcdpr-reproduce``, ``rcdpr-train``, ``rcdpr-eval``, ``rcdpr-export``
and ``rcdpr-bench``.

Bad input (unknown config key, wrong type, missing file, a checkpoint from another task or
a corrupt one, a policy whose spaces do not fit) ends with a one-line message on stderr
and exit status 2; nothing already saved is overwritten.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rcdpr_env.validation import ConfigError
from rcdpr_train.checkpoints import CheckpointError
from rcdpr_train.engines.interrupt import is_interrupt, stop_on_signals
from rcdpr_train.errors import fail

if TYPE_CHECKING:
    from rcdpr_train.config import TrainConfig


def add_override_option(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``-o/--override KEY=VALUE``, repeatable: config overrides in the dotted syntax of
    :func:`rcdpr_env.validation.parse_override`."""
    parser.add_argument(
        "-o", "--override", action="append", default=[], metavar="KEY=VALUE", help=help_text
    )


def output_name(scenario: str) -> str:
    """The folder name of a scenario's outputs: its file stem, reduced to safe characters."""
    stem = Path(scenario).stem
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", stem).lstrip(".")
    return safe or "scenario"


def output_dirs(scenarios: Sequence[str], out: Path) -> list[Path]:
    """Each scenario's output folder: ``out`` itself for one scenario, ``out/NAME`` for
    several (:func:`output_name`: a name given as a path, relative with '..' or absolute,
    never reaches outside ``out``). ``OutputError`` where two would share a folder, the
    second writing over the first: the same scenario twice, two files with one stem, or
    names that differ only in unsafe characters or in case (one folder on a
    case-insensitive file system)."""
    if len(scenarios) == 1:
        return [out]
    first: dict[str, str] = {}
    for scenario in scenarios:
        name = output_name(scenario)
        if name.casefold() in first:
            raise OutputError(
                f"{first[name.casefold()]} and {scenario} would both write {out / name}; "
                "reproduce them in separate calls, each with its own --out"
            )
        first[name.casefold()] = scenario
    return [out / output_name(scenario) for scenario in scenarios]


def reproduce_main(argv: Sequence[str] | None = None) -> int:
    """Run one or more paper scenarios and write their time series, metrics and plots."""
    parser = argparse.ArgumentParser(
        prog="rcdpr-reproduce",
        description="Reproduce the paper's scenarios (configs/scenarios/NAME.yaml) on MuJoCo.",
    )
    parser.add_argument(
        "scenarios", nargs="+", help="scenario names, e.g. paper_sim1 paper_sim2 paper_experiment"
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--video", action="store_true", help="also render an MP4 (EGL)")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="run for this many seconds instead of the scenario's duration",
    )
    add_override_option(parser, "system config override, e.g. -o tension.solver=dual_newton")
    args = parser.parse_args(argv)
    if args.video:
        # Headless by default; must be set before MuJoCo is first imported.
        os.environ.setdefault("MUJOCO_GL", "egl")
    from rcdpr_train.apps.reproduce import reproduce

    try:
        check_writable(args.out, "--out")
        out_dirs = output_dirs(args.scenarios, args.out)
    except OutputError as err:
        return fail("rcdpr-reproduce", err)
    for name, out_dir in zip(args.scenarios, out_dirs, strict=True):
        try:
            metrics = reproduce(
                name,
                out_dir,
                video=args.video,
                overrides=tuple(args.override),
                duration=args.duration,
            )
        except USER_ERRORS as err:
            return fail("rcdpr-reproduce", ValueError(f"{name}: {err}"))
        summary = ", ".join(
            f"{k}={v:.4g}"
            for k, v in metrics.items()
            if k
            in (
                "payload_task_pos_rms_cm",
                "payload_rot_rms_deg",
                "tension_cmd_min",
                "tension_no_td_min",
                "tension_meas_min",
            )
        )
        print(f"{name}: wrote {out_dir} ({summary})")
    return 0


def _train_rllib(cfg: TrainConfig, run_dir: Path, resuming: bool, address: str | None) -> bool:
    """The RLlib engine (``engine: rllib``), which needs Ray in this venv."""
    try:
        from rcdpr_train.engines import rllib
    except ImportError as err:
        raise ValueError(
            f"engine: rllib needs Ray RLlib ({err}); `make install-rllib` sets up .venv-rllib"
        ) from None
    return rllib.resume(run_dir, address) if resuming else rllib.train(cfg, run_dir, address)


USER_ERRORS: tuple[type[BaseException], ...] = (ConfigError, FileNotFoundError, ValueError)


class OutputError(ValueError):
    """An output folder that cannot be written (checked before any work)."""


def check_writable(folder: Path, option: str) -> None:
    """Refuse an output folder that cannot be made or written, before any work and without
    creating anything: the nearest existing ancestor must be a writable folder."""
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{option} {folder}: cannot write there ({existing} is not a folder)")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {folder}: cannot write there ({existing} is read-only)")


def train_main(argv: Sequence[str] | None = None) -> int:
    """Train PPO from a config (``--config``), or continue a run (``--resume RUN_DIR``)."""
    parser = argparse.ArgumentParser(
        prog="rcdpr-train",
        description="Train PPO on the cable-transport task (configs/train/NAME.yaml).",
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--config", help="configs/train name or path to a YAML file")
    source.add_argument(
        "--resume", type=Path, metavar="RUN_DIR", help="continue a run from its latest checkpoint"
    )
    add_override_option(parser, "config override, e.g. -o ppo.learning_rate=1e-4 -o n_envs=4")
    parser.add_argument(
        "--run-dir", type=Path, default=None, help="run folder (default: runs/<config>-<time>)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--address",
        default=None,
        help="engine: rllib: the Ray cluster to join (default: RAY_ADDRESS, else a local Ray)",
    )
    args = parser.parse_args(argv)
    from rcdpr_train.checkpoints import load_run_config

    try:
        if args.resume is not None:
            if args.override:
                raise ValueError(
                    "--override cannot be combined with --resume: a run "
                    "continues with its saved config"
                )
            cfg = load_run_config(args.resume)
            run_dir = args.resume
        else:
            from rcdpr_train.config import load_train_config

            cfg = load_train_config(args.config, args.override)
            stamp = time.strftime("%Y%m%d-%H%M%S")
            run_dir = args.run_dir or Path("runs") / f"{Path(args.config).stem}-{stamp}"
            if not (run_dir / "config.yaml").exists():  # else train() names the run it holds
                check_writable(run_dir, "--run-dir")
        if cfg.engine == "rllib":  # it holds the signals once Ray is up (engines.rllib._run)
            done = _train_rllib(cfg, run_dir, args.resume is not None, args.address)
        else:
            from rcdpr_train.engines.ppo import resume, train

            progress = not args.no_progress
            with stop_on_signals():
                done = resume(run_dir, progress) if args.resume else train(cfg, run_dir, progress)
    except (ConfigError, FileNotFoundError, ValueError, CheckpointError) as err:
        return fail("rcdpr-train", err)
    status = "finished" if done else "interrupted (checkpoint saved; continue with --resume)"
    print(f"rcdpr-train: {status}: {run_dir}")
    return 0 if done else 130


def eval_main(argv: Sequence[str] | None = None) -> int:
    """Evaluate baselines and trained policies side by side on the same seeds, in the
    trained policies' training configuration (``-e`` goes on top, and is reported)."""
    from rcdpr_agents.baselines import BASELINES
    from rcdpr_env.envs.scenes import DEFAULT_TASK, task_names

    parser = argparse.ArgumentParser(
        prog="rcdpr-eval",
        description=f"Evaluate policies: the baselines ({', '.join(BASELINES)}; each on the "
        "tasks it applies to), the privileged shape-oracle, or a trained run folder / .zip. "
        "Several --policy put them side by side. A trained run is evaluated with the env "
        "overrides it was trained with, and the baselines beside it with the same ones.",
    )
    parser.add_argument(
        "--policy",
        action="append",
        required=True,
        help="baseline name or RUN_DIR_OR_ZIP (repeatable)",
    )
    parser.add_argument("--task", default=DEFAULT_TASK, help=f"one of {', '.join(task_names())}")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1000, help="first evaluation seed")
    parser.add_argument("--out", type=Path, default=Path("results/eval"))
    parser.add_argument("--video", action="store_true", help="MP4 of each policy's episode 1")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "-e",
        "--env-override",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="task override on top of a trained policy's own (a change to its training "
        "configuration is noted under the table), e.g. -e num_drones=4 -e goal.changes=3",
    )
    args = parser.parse_args(argv)
    if args.video:
        os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        from rcdpr_train.config import MAX_SEED, nested_overrides
        from rcdpr_train.report.evaluate import run_evaluation

        if args.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
        if not 0 <= args.seed <= MAX_SEED:
            raise ValueError(f"--seed must be in 0..{MAX_SEED}, got {args.seed}")
        check_writable(args.out, "--out")
        env = nested_overrides(args.env_override, "task")
        table = run_evaluation(
            args.policy,
            args.task,
            env,
            args.episodes,
            args.seed,
            args.out,
            video=args.video,
            progress=not args.no_progress,
        )
    except USER_ERRORS as err:
        return fail("rcdpr-eval", err)
    print(table)
    print(f"rcdpr-eval: wrote {args.out}/results.{{md,json,csv}} and plots")
    return 0


def export_main(argv: Sequence[str] | None = None) -> int:
    """Export a run folder's policy as one self-contained ONNX actor and its JSON sidecar
    (:mod:`rcdpr_train.apps.export`)."""
    parser = argparse.ArgumentParser(
        prog="rcdpr-export",
        description="Export a trained run (a run folder of rcdpr-train) as an ONNX actor: "
        "observations in, the run's deterministic actions out, the observation "
        "normalisation and any residual law folded in; OUT.json beside it describes the "
        "input, the action interface and the env settings it was trained in.",
    )
    parser.add_argument(
        "run", type=Path, metavar="RUN", help="a run folder, e.g. policies/gap_mappo"
    )
    parser.add_argument(
        "--onnx", type=Path, required=True, metavar="OUT", help="the ONNX file to write (*.onnx)"
    )
    args = parser.parse_args(argv)
    errors: tuple[type[BaseException], ...] = (*USER_ERRORS, OSError)  # OSError: the files
    try:
        check_writable(args.onnx.parent, "--onnx")
        from rcdpr_train.apps.export import export, sidecar_path

        described = export(args.run, args.onnx)
    except errors as err:
        return fail("rcdpr-export", err)
    checked = described["check"]
    print(
        f"rcdpr-export: wrote {args.onnx} and {sidecar_path(args.onnx)} (within "
        f"{checked['max_abs_diff']:.2g} of the run's actions on {checked['steps']} steps)"
    )
    return 0


def bench_main(argv: Sequence[str] | None = None) -> int:
    """Train recipes over training seeds, evaluate them beside the baselines and aggregate
    (:mod:`rcdpr_train.report.bench`); or (``--tables``) write a benchmark's tables."""
    from rcdpr_train.report import bench

    parser = argparse.ArgumentParser(
        prog="rcdpr-bench",
        description="Benchmark training recipes (configs/train/NAME.yaml) over training seeds "
        "against every baseline of their task, with rliable's aggregates (IQM, 95% "
        "stratified-bootstrap intervals, probability of improvement, performance profiles). "
        "Ctrl-C keeps what finished; the same command continues. With --tables only, write "
        "the tables of a benchmark.json into README.md, docs/benchmark.md and the "
        "benchmark.md beside it.",
    )
    parser.add_argument("recipes", nargs="*", help="configs/train names, e.g. balance_mappo")
    parser.add_argument(
        "--train-seeds",
        default="100000-100016:4",
        help="training seeds: a list and/or ranges A-B[:STEP] (default: %(default)s)",
    )
    parser.add_argument(
        "--eval-seeds", default="1000-1019", help="evaluation seeds A-B (default: %(default)s)"
    )
    parser.add_argument(
        "--runs", type=Path, default=Path("runs/bench"), help="run folders RUNS/RECIPE-seedK"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: results/bench; with --tables alone, the committed "
        f"{bench.DEFAULT_BENCHMARK.parent})",
    )
    add_override_option(parser, "config override for every recipe, e.g. -o total_timesteps=8000")
    parser.add_argument(
        "--bootstrap-reps", type=int, default=10_000, help="bootstrap samples per interval"
    )
    parser.add_argument(
        "--tables",
        action="store_true",
        help="write the tables of OUT/benchmark.json into README.md, docs/benchmark.md and "
        "OUT/benchmark.md (after the run, when recipes are given)",
    )
    parser.add_argument(
        "--ship",
        type=Path,
        default=None,
        metavar="DIR",
        help="copy each seed's policy folder to DIR/RECIPE-seedK (e.g. policies/bench)",
    )
    parser.add_argument(
        "--checkpoint",
        choices=bench.CHECKPOINTS,
        default="final",
        help="each seed's policy to evaluate and ship: the final one (default), or best/ "
        "(the checkpoint that scored best on the recipe's tuning seeds)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    try:
        if not args.recipes:
            if not args.tables:
                raise ValueError("name at least one recipe, or give --tables")
            source = (args.out or bench.DEFAULT_BENCHMARK.parent) / "benchmark.json"
            for path in bench.write_tables(source, Path.cwd()):
                print(f"rcdpr-bench: wrote the tables of {source} into {path}")
            return 0
        plan = _bench_plan(args, bench)
    except (*USER_ERRORS, CheckpointError) as err:
        return fail("rcdpr-bench", err)
    try:
        with stop_on_signals():
            data = bench.run_benchmark(plan)
    except (bench.BenchInterruptError, KeyboardInterrupt, SystemError) as err:
        if isinstance(err, SystemError) and not is_interrupt(err):  # a second Ctrl-C in numba
            raise
        print(
            f"rcdpr-bench: interrupted: what finished is kept in {plan.out / 'cache'} and the "
            "run folders; run the same command to continue",
            file=sys.stderr,
        )
        return 130
    except USER_ERRORS as err:
        return fail("rcdpr-bench", err)
    for name in (r.name for r in plan.recipes):
        print(bench.recipe_table(name, data["recipes"][name]))
    print(f"rcdpr-bench: wrote {plan.out}/benchmark.{{json,md}} and profile_*.png")
    if args.tables:
        for path in bench.write_tables(plan.out / "benchmark.json", Path.cwd()):
            print(f"rcdpr-bench: wrote the tables into {path}")
    return 0


def _bench_plan(args: argparse.Namespace, bench: Any) -> Any:
    """The checked plan of an ``rcdpr-bench`` call (``ValueError`` before any work)."""
    if args.bootstrap_reps < 100:
        raise ValueError(f"--bootstrap-reps must be >= 100, got {args.bootstrap_reps}")
    train_seeds = bench.parse_seeds(args.train_seeds, "--train-seeds")
    eval_seeds = bench.parse_seeds(args.eval_seeds, "--eval-seeds")
    if eval_seeds != list(range(eval_seeds[0], eval_seeds[-1] + 1)):
        raise ValueError(f"--eval-seeds {args.eval_seeds!r}: must be one range A-B")
    if len(set(args.recipes)) != len(args.recipes):
        raise ValueError("a recipe is named twice")
    args.out = args.out or Path("results/bench")
    if args.tables:
        bench.check_table_files(Path.cwd())  # before the run, not after it
    check_writable(args.out, "--out")
    check_writable(args.runs, "--runs")
    if args.ship is not None:
        check_writable(args.ship, "--ship")
    benchmark = args.out / "benchmark.json"
    if benchmark.is_file():
        bench.read_benchmark(benchmark)  # refuse to add to a file that is no benchmark
    recipes = [bench.load_recipe(name, args.override, train_seeds) for name in args.recipes]
    plan = bench.Plan(
        recipes,
        eval_seeds,
        args.runs,
        args.out,
        args.bootstrap_reps,
        not args.no_progress,
        args.ship,
        args.checkpoint,
    )
    bench.check_plan(plan)
    bench.require_rliable()
    return plan


if __name__ == "__main__":
    commands = {
        "reproduce": reproduce_main,
        "train": train_main,
        "eval": eval_main,
        "export": export_main,
        "bench": bench_main,
    }
    if len(sys.argv) > 1 and sys.argv[1] in commands:
        sys.exit(commands[sys.argv[1]](sys.argv[2:]))
    sys.exit(reproduce_main())
