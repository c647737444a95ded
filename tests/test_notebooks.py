"""The research notebooks run top to bottom, and are committed without outputs."""

import pathlib
import time

import nbformat
import pytest
from nbclient import NotebookClient

# Subprocesses (kernels, interpreters) share one worker, so they never compete for the cores.
pytestmark = pytest.mark.xdist_group("subprocesses")


NOTEBOOKS = sorted((pathlib.Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


def test_there_are_seven_notebooks():
    assert [p.name[:2] for p in NOTEBOOKS] == ["01", "02", "03", "04", "05", "06", "07"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path):
    book = nbformat.read(path, as_version=4)
    code = [cell for cell in book.cells if cell.cell_type == "code"]
    assert all(not cell.outputs and cell.execution_count is None for cell in code)
    start = time.perf_counter()
    NotebookClient(book, timeout=600, resources={"metadata": {"path": str(path.parent)}}).execute()
    seconds = time.perf_counter() - start
    # The budget is 90 s on a quiet 2-core machine; the suite runs two workers at once. Notebook
    # 07 fits four trajectories, and each fit compiles its own Levenberg-Marquardt step and
    # covariance Jacobian (about a minute each here): it takes about 6 minutes until fits share
    # their compiled functions.
    budget = 600 if path.name.startswith("07") else 240
    assert seconds < budget, f"{path.name} took {seconds:.0f} s"
