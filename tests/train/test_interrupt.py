"""Stop requests (rcdpr_train.interrupt): a signal sets a flag, even during compiled code."""

from __future__ import annotations

import math
import os
import signal
import threading
import time

import numba
import numpy as np
import pytest

from rcdpr_train.interrupt import stop_on_signals, stop_requested


@numba.njit
def _spin(iterations: int) -> tuple[float, np.ndarray]:
    """Busy compiled code that returns an array, as the compiled env tick does (boxing it
    runs a pending handler: a raising one then leaves an exception set under the result);
    a recurrence through ``sqrt`` that the compiler cannot fold away."""
    x = 1.0
    for i in range(iterations):
        x = math.sqrt(x + i)
    return x, np.zeros(3)


def _spin_for(seconds: float) -> int:
    """Iterations of :func:`_spin` that take about ``seconds`` here."""
    _spin(10)
    start = time.perf_counter()
    _spin(1_000_000)
    return int(1_000_000 * seconds / max(time.perf_counter() - start, 1e-6))


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_compiled_code_requests_a_stop_and_is_not_lost(signum: int) -> None:
    """Raising from the handler there surfaces as a SystemError when the compiled call
    returns (the run then ends without its checkpoint); the request instead waits, as a
    flag, for the training loop to read it. A second signal raises at once."""
    iterations = _spin_for(0.4)
    fired: list[float] = []

    def send() -> None:
        fired.append(time.perf_counter())
        os.kill(os.getpid(), signum)

    before = signal.getsignal(signum)
    with stop_on_signals():
        assert not stop_requested()
        timer = threading.Timer(0.1, send)
        timer.start()
        began = time.perf_counter()
        _spin(iterations)
        ended = time.perf_counter()
        timer.join()
        assert began < fired[0] < ended  # the signal came during the compiled call
        assert stop_requested()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signum)
            time.sleep(1.0)
    assert signal.getsignal(signum) is before
    assert not stop_requested()
