"""Sphinx configuration of the rcdpr-env documentation site (``make docs``)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import rcdpr_env  # noqa: E402

project = "rcdpr-env"
author = "rcdpr-env developers"
release = version = rcdpr_env.__version__
copyright = "the rcdpr-env developers"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "rcdpr_docs",  # docs/_ext: the task pages and the env card, from the code
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["results", "figures", "media", "benchmark"]  # data, not pages

html_theme = "furo"
html_title = f"rcdpr-env {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
html_copy_source = False

myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
# The stacks that run in venvs of their own (make install-benchmarl, install-rllib) or
# come with the interop extra: their adapters are documented without them.
autodoc_mock_imports = ["benchmarl", "ray", "torchrl", "tensordict"]
napoleon_google_docstring = False
napoleon_numpy_docstring = False

suppress_warnings = [
    # Docstrings name their types in the maths' terms (Array, (m, 3)), which Sphinx does
    # not resolve; the site is not nitpicky about references.
    "ref.python",
]


def _card_docstring(
    app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """The env card docstrings are Markdown (Gymnasium's style), not reST: in the API
    reference they point to their page instead."""
    if lines and lines[0].startswith("## Description"):
        page = "env-card-pettingzoo" if "Parallel" in name else "env-card"
        lines[:] = [f"The env card: :doc:`/{page}` (its Markdown, rendered there)."]


def setup(app: Any) -> None:
    app.connect("autodoc-process-docstring", _card_docstring)
