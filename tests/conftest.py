"""Suite-wide settings: headless rendering unless the caller chose a GL backend, and
reproducible property tests.

Hypothesis runs a fixed, derandomised example sequence by default ("reproducible"), so
that ``make test`` and CI pass or fail the same way on every run. Exploring fresh random
examples is a separate, deliberate run: ``pytest --hypothesis-profile=explore`` (see
``make test-explore``); a failure it finds is fixed and the example kept where useful.
"""

import os

from hypothesis import settings

os.environ.setdefault("MUJOCO_GL", "egl")

settings.register_profile("reproducible", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile("reproducible")
