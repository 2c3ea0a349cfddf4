"""Stop requests for training: SIGINT and SIGTERM set a flag the loops read at safe points.

Why a flag and not ``KeyboardInterrupt`` from the handler: Python runs a signal handler
when control comes back to the interpreter, which during a compiled (numba) env tick is
the dispatcher's return. An exception raised there surfaces as ``SystemError: ...
returned a result with an exception set``, not as an interrupt, and the run ends without
its checkpoint. The flag is read between env steps (stable-baselines3: a callback,
:class:`rcdpr_train.engines.callbacks.StopOnRequest`), between rollouts (ARS) and between
iterations (RLlib, where an exception inside ``algo.train()`` can be lost in Ray's own
handling), where stopping loses nothing; a warm start's cloning does not read it and
finishes first. A second
signal raises ``KeyboardInterrupt`` at once, which the loops catch, also in the
``SystemError`` it becomes during compiled code (:func:`is_interrupt`). Worker processes
(SB3's ``SubprocVecEnv``, ARS's pool) ignore both signals (:func:`ignore_signals`): a
Ctrl-C reaches the whole process group, and a worker that died of it would break the
pipe the run's last checkpoint is saved after.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

_STOP = threading.Event()


def stop_requested() -> bool:
    """Whether a signal asked the training under way to stop."""
    return _STOP.is_set()


def is_interrupt(err: BaseException) -> bool:
    """A ``KeyboardInterrupt``, or the ``SystemError`` a compiled call turns one raised
    by a signal handler into (``…returned a result with an exception set``, caused by
    it)."""
    if isinstance(err, KeyboardInterrupt):
        return True
    return isinstance(err, SystemError) and isinstance(err.__cause__, KeyboardInterrupt)


def ignore_signals() -> None:
    """For worker processes: leave SIGINT and SIGTERM to the process that runs them (a
    Ctrl-C reaches the whole process group), so only it decides when to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """While inside, the first SIGINT or SIGTERM (a Ctrl-C, ``kill``, a scheduler's stop)
    requests a stop, even where the shell started the process with SIGINT ignored (a
    background job); a second one raises ``KeyboardInterrupt``. The previous handlers come
    back after, and the request is cleared; outside the main thread nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def request(signum: int, frame: FrameType | None) -> None:
        if _STOP.is_set():
            raise KeyboardInterrupt(f"signal {signum}")
        _STOP.set()

    _STOP.clear()
    previous = {s: signal.signal(s, request) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _STOP.clear()
