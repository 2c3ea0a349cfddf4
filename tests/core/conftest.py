"""Shared fixtures for the maths-core tests.

Hypothesis strategies and the independent oracles live in ``core_testlib.py`` beside
this file (strategies are needed at decoration time, so they cannot be fixtures).
"""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator for the deterministic (non-hypothesis) tests."""
    return np.random.default_rng(20240611)
