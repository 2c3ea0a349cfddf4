"""Stop requests (rcdpr_train.engines.interrupt): a signal sets a flag, even during compiled
code."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from collections.abc import Callable
from types import FrameType

import numba
import numpy as np
import pytest

from rcdpr_train.engines.interrupt import is_interrupt, stop_on_signals, stop_requested


@numba.njit
def _spin(iterations: int) -> tuple[float, np.ndarray]:
    """Busy compiled code that returns an array, as the compiled env tick does (boxing it
    runs Python code, and with it a pending signal handler); a recurrence through
    ``sqrt`` that the compiler cannot fold away."""
    x = 1.0
    for i in range(iterations):
        x = math.sqrt(x + i)
    return x, np.zeros(3)


def _iterations_for(seconds: float) -> int:
    """Iterations of :func:`_spin` that take about ``seconds`` here."""
    _spin(10)
    start = time.perf_counter()
    _spin(2_000_000)
    return int(2_000_000 * seconds / max(time.perf_counter() - start, 1e-6))


def _spin_while_signalled(signum: int) -> float:
    """Run :func:`_spin` for about 1 s while another process sends ``signum`` to this one
    0.2 s in (a thread could not: the compiled call holds the GIL); its duration."""
    iterations = _iterations_for(1.0)
    sender = subprocess.Popen(["sh", "-c", f"sleep 0.2; kill -{int(signum)} {os.getpid()}"])
    try:
        began = time.perf_counter()
        _spin(iterations)
        elapsed = time.perf_counter() - began
        assert sender.wait(timeout=10) == 0
    finally:
        if sender.poll() is None:
            sender.kill()
    time.sleep(0.05)  # the handler, had the signal come after the call
    return elapsed


def test_a_handler_that_raises_during_compiled_code_gives_a_system_error() -> None:
    """Why the handlers only set a flag: what the old one raised comes out of the
    compiled call as a SystemError caused by the KeyboardInterrupt (the control case of
    the test below; :func:`is_interrupt` recognises it)."""

    def raising(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous: Callable[..., object] | int | None = signal.signal(signal.SIGTERM, raising)
    try:
        with pytest.raises(SystemError) as err:
            _spin_while_signalled(signal.SIGTERM)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert isinstance(err.value.__cause__, KeyboardInterrupt)
    assert is_interrupt(err.value) and not is_interrupt(SystemError("other"))


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_compiled_code_requests_a_stop_and_is_not_lost(signum: int) -> None:
    """The request waits, as a flag, for the training loop to read it; a second signal
    raises at once; outside, the previous handler is back and no request stands."""
    before = signal.getsignal(signum)
    with stop_on_signals():
        assert not stop_requested()
        assert _spin_while_signalled(signum) > 0.5  # the signal came during the call
        assert stop_requested()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signum)
            time.sleep(1.0)
    assert signal.getsignal(signum) is before
    assert not stop_requested()
