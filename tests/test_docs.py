"""The documentation site builds with warnings as errors, and its pages' examples run."""

import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"


@pytest.mark.slow
@pytest.mark.needs("sphinx", "myst_parser")
@pytest.mark.parametrize("builder", ["html", "doctest"])
def test_the_docs_build_without_a_warning(builder, tmp_path):
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-E",
                           "-b", builder, str(DOCS), str(tmp_path / builder)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    if builder == "html":
        index = (tmp_path / "html" / "index.html").read_text()
        assert "Architecture" in index and "API reference" in index
        api = (tmp_path / "html" / "api.html").read_text()
        assert "BinaryProgram" in api and "PartialInjections" in api
    else:
        report = (tmp_path / "doctest" / "output.txt").read_text()
        assert "0 failures in tests" in report and " 0 tests" not in report


def test_every_family_has_a_tutorial_in_the_docs():
    families = {p.name for p in (DOCS.parent / "problems").iterdir() if (p / "__init__.py").exists()}
    pages = {p.stem for p in (DOCS / "tutorials").glob("*.rst")}
    named = {"kmeans": "kmeans", "mot": "tracking", "robots": "robots", "lanes": "lanes", "referee": "referee"}
    assert set(named) == families and set(named.values()) <= pages
    index = (DOCS / "index.rst").read_text()
    assert all(f"tutorials/{page}" in index for page in pages)
