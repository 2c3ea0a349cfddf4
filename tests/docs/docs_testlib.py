"""Helpers of the documentation tests: the repository's paths, and its docs scripts (which
live outside the packages) loaded by path."""

from __future__ import annotations

import importlib.util
import runpy
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def docs_tool() -> ModuleType:
    """``docs/_ext/rcdpr_docs.py``, the generator of the docs' generated parts."""
    name = "rcdpr_docs"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, DOCS / "_ext" / "rcdpr_docs.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def tutorial(name: str) -> Callable[[Sequence[str]], int]:
    """The ``main`` of ``docs/tutorials/NAME.py``."""
    main = runpy.run_path(str(DOCS / "tutorials" / f"{name}.py"), run_name="tutorial")["main"]
    return main  # type: ignore[no-any-return]
