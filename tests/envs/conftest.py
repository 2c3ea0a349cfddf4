"""Shared helpers of the environment tests (both faces).

The helpers are plain functions in ``env_testlib.py`` beside this file, imported through
the ``tests`` package. Rendering is headless (``MUJOCO_GL=egl`` unless set).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
