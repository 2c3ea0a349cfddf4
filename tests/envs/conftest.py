"""Shared helpers of the environment tests (both faces).

The helpers are plain functions in ``env_testlib.py`` beside this file; the directory
is put on ``sys.path`` here so the import works under any pytest import mode. Rendering
is headless (``MUJOCO_GL=egl`` unless set).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
