"""MuJoCo's C ``mj_step``, callable from compiled (numba) code.

The Python bindings ship the MuJoCo shared library next to their modules and expose
each ``MjModel``/``MjData``'s C address (``_address``). Loading that same library with
``ctypes`` (the dynamic loader hands back the instance the bindings already use) gives
a function that numba calls in nopython mode, so a control tick's controller and its
physics steps run in one compiled call, without the GIL. The function is passed to the
compiled code as an argument: its address is not baked into numba's on-disk cache.
"""

from __future__ import annotations

import ctypes
import functools
import sys
from pathlib import Path
from typing import Any

import mujoco

_LIBRARY_PATTERNS = {
    "linux": ("libmujoco.so.*", "libmujoco.so"),
    "darwin": ("libmujoco.*.dylib", "libmujoco.dylib"),
    "win32": ("mujoco.dll",),
}


def _library_path() -> Path | None:
    """The MuJoCo shared library shipped with the ``mujoco`` package, if one is there."""
    root = Path(mujoco.__file__).parent
    for pattern in _LIBRARY_PATTERNS.get(sys.platform, ()):
        found = sorted(root.glob(pattern))
        if found:
            return found[0]
    return None


@functools.cache
def mj_step_function() -> Any | None:
    """``mj_step(const mjModel*, mjData*)`` as a ctypes function, or None where the
    package ships no shared library that defines it (then the envs tick in Python)."""
    path = _library_path()
    if path is None:
        return None
    try:
        library = ctypes.CDLL(str(path))
        step = library.mj_step
        version = library.mj_version
    except (OSError, AttributeError):
        return None
    version.restype = ctypes.c_int
    if version() != mujoco.mj_version():  # another build than the bindings': not theirs
        return None
    step.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    step.restype = None
    return step
