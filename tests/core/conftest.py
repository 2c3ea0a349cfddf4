"""Shared fixtures for the maths-core tests.

Hypothesis strategies and the independent oracles live in ``core_testlib.py`` beside
this file (strategies are needed at decoration time, so they cannot be fixtures). The
directory is put on ``sys.path`` here so the import works under any pytest import mode.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator for the deterministic (non-hypothesis) tests."""
    return np.random.default_rng(20240611)
