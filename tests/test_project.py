"""What a newcomer's clone must hold: its own references, project files, prose, a working cache."""

import ast
import os
import pathlib
import re
import subprocess
import sys

import nbformat
import pytest

ROOT = pathlib.Path(__file__).parent.parent
TEXT = [*ROOT.glob("*.md"), *ROOT.glob("docs/*.md"), *ROOT.glob("spherejax/**/*.py")]
TEXT += [*ROOT.glob("notebooks/*.ipynb"), *ROOT.glob("examples/*"), *ROOT.glob("tests/*.py")]


@pytest.mark.parametrize("path", TEXT, ids=[str(p.relative_to(ROOT)) for p in TEXT])
def test_nothing_points_outside_the_clone(path):
    text = path.read_text()
    if path.name == "test_project.py":
        return
    assert "../shared" not in text and "PARAMETERS.md" not in text and "DESIGN.md" not in text


def test_the_paper_is_cited_by_title_authors_and_journal():
    for path in (ROOT / "README.md", ROOT / "docs" / "paper.md", ROOT / "CITATION.cff"):
        text = " ".join(path.read_text().split())
        assert "Marín Quiroz" in text and "Revista Mexicana de Física" in text, path
        assert "Motion of a rolling sphere on an azimuthally symmetric surface" in text, path


def test_project_files():
    assert "MIT License" in (ROOT / "LICENSE").read_text()
    assert "cff-version" in (ROOT / "CITATION.cff").read_text()
    assert "## Unreleased" in (ROOT / "CHANGELOG.md").read_text()


def test_every_page_of_the_site_exists():
    nav = re.findall(r":\s+([\w/.-]+\.(?:md|ipynb))\s*$", (ROOT / "mkdocs.yml").read_text(), re.M)
    assert len(nav) >= 10
    for page in nav:  # a notebook's page is its executed copy, in build/notebooks
        assert (ROOT / ("" if page.startswith("notebooks/") else "docs") / page).exists(), page
    assert os.readlink(ROOT / "docs" / "notebooks") == "../build/notebooks"


def test_docstrings_hold_no_markdown_reference_links():
    """The API page renders docstrings as Markdown, where `[a][b]` is a cross-reference that
    `mkdocs build --strict` refuses when b names nothing: optional entries go in code spans."""
    for path in sorted((ROOT / "spherejax").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef):
                prose = re.sub(r"`[^`]*`", "", ast.get_docstring(node) or "")
                assert not re.search(r"\]\[", prose), (path.name, getattr(node, "name", ""))


@pytest.mark.parametrize("path", sorted((ROOT / "notebooks").glob("*.ipynb")), ids=lambda p: p.stem)
def test_notebooks_read_as_research_notes(path):
    book = nbformat.read(path, as_version=4)
    prose = "\n".join(cell.source for cell in book.cells if cell.cell_type == "markdown")
    for part in ("**Question.**", "**Method.**", "**Result", "**What it means.**"):
        assert part in prose, (path.name, part)
    assert len(prose) > 1200


def test_the_command_uses_the_persistent_compilation_cache(tmp_path):
    env = dict(os.environ, JAX_COMPILATION_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("EQX_ON_ERROR", None)  # the command turns equinox's checks off itself
    argv = [sys.executable, "-m", "spherejax.cli", "simulate", "--case", "1", "--t1", "1"]
    out = subprocess.run(argv + ["--num-points", "11"], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    # The solve itself is cached (a compiled function with a host callback would not be).
    assert [p for p in (tmp_path / "cache").iterdir() if p.name.startswith("jit_solve_batch")]


def test_the_default_cache_is_a_user_cache_directory(monkeypatch, tmp_path):
    from spherejax import runtime

    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert runtime.default_cache_dir() == tmp_path / "spherejax" / "jax"
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "elsewhere"))
    assert runtime.default_cache_dir() == tmp_path / "elsewhere"
