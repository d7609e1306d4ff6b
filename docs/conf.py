"""Sphinx configuration of the hexaplan documentation.

Build (warnings are errors)::

    sphinx-build -W --keep-going -b html docs docs/_build/html

Pages are Markdown (MyST); the API reference is generated from the numpydoc docstrings of the
modules (autodoc + numpydoc). The code blocks of the guide are run, and their shown output
produced, by ``docs/regenerate.py`` (``--check`` compares instead of writing).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
if SRC.is_dir() and str(SRC) not in sys.path:
    sys.path.insert(0, str(SRC))          # document the source tree, installed or not

import hexaplan  # noqa: E402

project = "hexaplan"
author = "the hexaplan developers"
copyright = "the hexaplan developers"
release = hexaplan.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "regenerate.py"]

# MyST: ``{directive}`` fences, $math$, and heading anchors for in-page links (#the-model)
myst_enable_extensions = ["colon_fence", "dollarmath", "deflist"]
myst_heading_anchors = 3

# autodoc + numpydoc
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False,
                           "ignore-module-all": True}
# ignore-module-all: each object is documented once, in the module that defines it (packages
# and modules that re-export names through __all__ would otherwise document them twice)
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
autosummary_generate = False
numpydoc_show_class_members = False      # members are documented by autodoc itself
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

html_theme = "alabaster"
html_title = f"hexaplan {release}"
html_static_path: list[str] = []
html_theme_options = {"description": "multi-objective trajectory planning for hexapods",
                      "page_width": "1240px", "sidebar_width": "260px"}

# the top-level names of ``hexaplan`` (imported lazily by the package), listed on the API
# index page where it says ``<!-- toplevel-names -->``
TOPLEVEL_MARK = "<!-- toplevel-names -->"


def _toplevel_table() -> str:
    rows = ["| name | defined in |", "|---|---|"]
    for name in hexaplan.__all__:
        if name == "__version__":
            continue
        if name in hexaplan._SUBMODULES:
            rows.append(f"| `hexaplan.{name}` | {{py:mod}}`hexaplan.{name}` |")
            continue
        obj = getattr(hexaplan, name)
        # where it is defined (and documented): hexaplan.sim.run for hexaplan.simulate
        module = getattr(obj, "__module__", None) or f"hexaplan.{hexaplan._EXPORTS[name]}"
        role = "class" if isinstance(obj, type) else "func" if callable(obj) else "data"
        rows.append(f"| `hexaplan.{name}` | {{py:{role}}}`{module}.{name}` |")
    return "\n".join(rows)


def _source_read(app, docname, source):
    if TOPLEVEL_MARK in source[0]:
        source[0] = source[0].replace(TOPLEVEL_MARK, _toplevel_table())


def setup(app):
    app.connect("source-read", _source_read)
