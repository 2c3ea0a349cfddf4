"""K closed loops of one system design ticked together: batched controller, threaded physics.

:func:`run_ticks` runs the control ticks of every loop. With the compiled backend the
controller of all K loops is one call (:func:`rcdpr_env.sim.compiled_tick.tick_batch`);
the physics steps of the K ``MjData`` are spread over a :class:`PhysicsPool` of
threads (``mj_step`` releases the GIL). Each loop's arithmetic and its sequence of
``mj_step`` calls are exactly those of :meth:`ClosedLoop.tick`, so the result is the
same bit for bit whatever K and the number of threads.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numpy as np

from rcdpr_env.sim.loop import ClosedLoop, TickOutput, TickPlan
from rcdpr_env.sim.simulator import Simulator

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
) -> tuple[list[TickPlan], list[TickOutput]]:
    """The controller part of a tick for loops of one design (one compiled call), actuated."""
    plans = [loop.begin_tick() for loop in loops]
    first = loops[0]
    if first.cfg.backend == "numba":
        from rcdpr_env.sim.compiled_tick import PER_SYSTEM_INPUTS  # numba: compiled backend only

        fast = first.fast
        per_loop = [loop.fast_inputs(plan) for loop, plan in zip(loops, plans, strict=True)]
        inputs = per_loop[0]._replace(  # one design: only the per-system inputs are stacked
            **{name: np.stack([getattr(p, name) for p in per_loop]) for name in PER_SYSTEM_INPUTS}
        )
        warm = [loop.td_warm_start for loop in loops]
        outputs = fast.batch(
            *inputs,
            fast.constants,
            np.stack([lam for lam, _ in warm]),
            np.stack([t_relaxed for _, t_relaxed in warm]),
        )
        outs = [
            loop.wrap_fast(plan, fast.result._make([o[k] for o in outputs]), measure=False)
            for k, (loop, plan) in enumerate(zip(loops, plans, strict=True))
        ]
    else:
        outs = [loop.control(plan, measure=False) for loop, plan in zip(loops, plans, strict=True)]
    for loop, out in zip(loops, outs, strict=True):
        loop.sim.apply(out.command)
    return plans, outs


def run_ticks(
    loops: Sequence[ClosedLoop],
    ticks: int,
    pool: PhysicsPool,
    stop: Callable[[int, TickOutput], bool],
) -> list[TickOutput | None]:
    """Up to ``ticks`` :meth:`ClosedLoop.tick` of every loop (all of one design and backend).

    Loop i stops after the first tick for which ``stop(i, out)`` is true. Returns each
    loop's last output (None if it ran no tick).
    """
    last: list[TickOutput | None] = [None] * len(loops)
    running = list(range(len(loops)))
    for _ in range(ticks):
        if not running:
            break
        group = [loops[i] for i in running]
        plans, outs = _control_and_actuate(group)
        stable = pool.step([loop.sim for loop in group], group[0].cfg.timing.substeps)
        still = []
        for i, plan, out, ok in zip(running, plans, outs, stable, strict=True):
            done = loops[i].end_tick(plan, out, ok)
            last[i] = done
            if not stop(i, done):
                still.append(i)
        running = still
    return last
