"""system.backend: the numba control tick gives the numpy closed loop back (numba is a
dependency of the package: the whole core imports it)."""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr_env.sim.scenario import load_scenario, run_scenario

pytestmark = pytest.mark.equivalence


def _run(overrides: list[str], duration: float) -> dict[str, np.ndarray]:
    return run_scenario(load_scenario("paper_sim1", overrides, duration=duration))


def test_numba_backend_reproduces_numpy_closed_loop() -> None:
    slow = _run(["tension.solver=dual_newton", "backend=numpy"], 10.0)
    fast = _run(["backend=numba"], 10.0)
    assert bool(fast["stable"]) and bool(slow["stable"])
    assert fast["payload_pos"].shape == slow["payload_pos"].shape == (1000, 3)
    np.testing.assert_allclose(fast["payload_pos"], slow["payload_pos"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(fast["payload_quat"], slow["payload_quat"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(fast["tension_cmd"], slow["tension_cmd"], rtol=0, atol=1e-5)
    np.testing.assert_array_equal(fast["td_feasible"], slow["td_feasible"])


def test_numba_backend_with_near_hover_uses_numpy_attitude() -> None:
    overrides = ["drone_controller=near_hover", "tension.solver=dual_newton"]
    slow = _run([*overrides, "backend=numpy"], 1.0)
    fast = _run([*overrides, "backend=numba"], 1.0)
    np.testing.assert_allclose(fast["payload_pos"], slow["payload_pos"], rtol=0, atol=1e-8)
