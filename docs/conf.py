"""Sphinx configuration: ``python -m sphinx -W -b html docs docs/_build`` (tests/test_docs.py)."""

from importlib import metadata

project = "qvision"
author = "the qvision authors"
release = metadata.version("qvision")
version = release

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.doctest", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
root_doc = "index"

# numpydoc-style docstrings (Parameters / Returns / Examples sections) through napoleon.
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True  # "Attributes" as fields: autodoc documents the members themselves
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
# Optional extras are imported where they are used, never at module import, so autodoc
# needs none of them.

html_theme = "alabaster"
html_title = f"qvision {release}"
myst_heading_anchors = 3

# The pages' `.. doctest::` blocks run under `-b doctest` (tests/test_docs.py); docstrings'
# examples run under pytest --doctest-modules, with their modules' globals. Those that need an
# optional extra are skipped where it is not installed.
doctest_global_setup = """
import importlib.util
HAVE_SCIP = importlib.util.find_spec("pyscipopt") is not None
HAVE_TRACKEVAL = importlib.util.find_spec("trackeval") is not None
"""
doctest_test_doctest_blocks = ""

# Tables generated from the one declaration of each set of options, so the manual can never
# list another default than the code (problems/mot/config.py).
exclude_patterns.append("_generated")


def _write_generated(app) -> None:
    from pathlib import Path

    from qvision.problems.mot.config import option_table

    folder = Path(app.srcdir) / "_generated"
    folder.mkdir(exist_ok=True)
    (folder / "tracking_options.md").write_text(option_table() + "\n")


def setup(app):
    app.connect("builder-inited", _write_generated)
