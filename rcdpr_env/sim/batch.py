"""K closed loops of one system design ticked together: batched controller, threaded physics.

:func:`run_ticks_together` is :meth:`ClosedLoop.run_ticks` for every loop, with the same
limits and the same end-of-tick check (:mod:`rcdpr_env.sim.ticks`). With the compiled
backend the controller of all K loops is one call
(:meth:`~rcdpr_env.sim.compiled_controller.CompiledController.call_batch`); the physics
steps of the K ``MjData`` are spread over a :class:`PhysicsPool` of threads (``mj_step``
releases the GIL). Each loop's arithmetic and its sequence of ``mj_step`` calls are
exactly those of its Python ticks, so the result is the same bit for bit whatever K and
the number of threads.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

from rcdpr_env.sim.compiled_controller import CompiledController
from rcdpr_env.sim.loop import ClosedLoop, NextDirections
from rcdpr_env.sim.simulator import Simulator
from rcdpr_env.sim.ticks import (
    INFEASIBLE_TIMER,
    SLACK_TIMER,
    TICK_REASONS,
    TickLimits,
    TickOutput,
    TickRun,
    end_of_tick,
)

_Item = TypeVar("_Item")
_Result = TypeVar("_Result")


def default_threads() -> int:
    """Physics threads by default: the CPUs this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class PhysicsPool:
    """Steps many simulators at once, split over worker threads.

    The workers only call ``mj_step`` (which releases the GIL); every Python-side check
    runs in the calling thread afterwards, so the workers never wait for the GIL while
    Python code holds it. Each simulator is stepped by one thread, in order: the result
    does not depend on the number of threads.
    """

    def __init__(self, num_threads: int | None = None) -> None:
        threads = default_threads() if num_threads is None else num_threads
        if threads < 1:
            raise ValueError(f"num_threads must be >= 1, got {threads}")
        self.num_threads = threads
        self._executor = ThreadPoolExecutor(threads) if threads > 1 else None

    def step(self, sims: Sequence[Simulator], substeps: int) -> list[bool]:
        """``sim.step(substeps)`` for every simulator; their stability flags, in order."""
        self.map(lambda sim: sim.advance(substeps), sims)
        return [sim.is_stable() for sim in sims]

    def map(self, fn: Callable[[_Item], _Result], items: Sequence[_Item]) -> list[_Result]:
        """``[fn(item) for item in items]``, the items split over the threads (each item
        by one thread, in order). Pays off where ``fn`` spends its time in code that
        releases the GIL, e.g. the envs' compiled steps."""
        if self._executor is None or len(items) < 2:
            return [fn(item) for item in items]
        chunks = [items[i :: self.num_threads] for i in range(self.num_threads)]
        futures = [self._executor.submit(_map_all, fn, chunk) for chunk in chunks if chunk]
        results: list[_Result | None] = [None] * len(items)
        for i, future in enumerate(futures):
            results[i :: self.num_threads] = future.result()
        return results  # type: ignore[return-value]  # every slot is filled

    def close(self) -> None:
        """Stop the threads (safe to call twice)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None


def _map_all(fn: Callable[[_Item], _Result], items: Sequence[_Item]) -> list[_Result]:
    return [fn(item) for item in items]


def _control_and_actuate(
    loops: Sequence[ClosedLoop],
) -> list[tuple[TickOutput, NextDirections]]:
    """The controller part of a tick for loops of one design (one compiled call), actuated."""
    plans = [loop.begin_tick() for loop in loops]
    controllers = [loop.controller for loop in loops]
    if all(c is not None for c in controllers):
        compiled = [c for c in controllers if c is not None]
        inputs = [
            c.inputs(loop.sim, loop.addresses, plan, loop.n_ref)
            for c, loop, plan in zip(compiled, loops, plans, strict=True)
        ]
        results = CompiledController.call_batch(compiled, inputs)
        outs = [
            loop.compiled_output(plan, result)
            for loop, plan, result in zip(loops, plans, results, strict=True)
        ]
    else:
        outs = [loop.control(plan) for loop, plan in zip(loops, plans, strict=True)]
    for loop, (out, _) in zip(loops, outs, strict=True):
        loop.sim.apply(out.command)
    return outs


def run_ticks_together(
    loops: Sequence[ClosedLoop], n: int, limits: TickLimits, pool: PhysicsPool
) -> list[TickRun]:
    """:meth:`ClosedLoop.run_ticks` ``(n, limits)`` of every loop (all of one design and
    backend), each stopping at its own first reason; their runs, in order."""
    if n < 1:
        raise ValueError(f"n must be >= 1 tick, got {n}")
    watches = [limits.watch(loop.timers) for loop in loops]
    last: list[TickOutput | None] = [None] * len(loops)
    codes, ticks = [0] * len(loops), [0] * len(loops)
    running = list(range(len(loops)))
    dt = loops[0].cfg.timing.control_dt
    for k in range(n):
        if not running:
            break
        group = [loops[i] for i in running]
        outs = _control_and_actuate(group)
        stable = pool.step([loop.sim for loop in group], group[0].cfg.timing.substeps)
        still = []
        for i, (out, next_dirs), ok in zip(running, outs, stable, strict=True):
            done = loops[i].finish_tick(out, next_dirs, ok)
            last[i], ticks[i] = done, k + 1
            code = end_of_tick(
                done.stable, done.tension_meas, done.tension.feasible, watches[i], dt
            )
            if code:
                codes[i] = code
            else:
                still.append(i)
        running = still
    runs = []
    for loop, ran, watch, code, count in zip(loops, last, watches, codes, ticks, strict=True):
        loop.timers = watch[[SLACK_TIMER, INFEASIBLE_TIMER]]
        assert ran is not None
        runs.append(TickRun(ran, TICK_REASONS.get(code), count))
    return runs
