"""Execute the research notebooks into build/notebooks/, the copies the documentation site shows.

`make test` writes every copy (tests/test_notebooks.py runs `execute` on each notebook);
`make docs` runs this file, which executes only the notebooks whose copy is missing or older
than the notebook or any module of the library, and prints each one's time as JSON.
"""

import json
import pathlib
import sys
import time

import nbformat
from nbclient import NotebookClient

ROOT = pathlib.Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
EXECUTED = ROOT / "build" / "notebooks"


def execute(path: pathlib.Path, timeout: int = 900) -> float:
    """Run the notebook at `path` top to bottom, write the executed copy to build/notebooks/,
    and return the seconds it took (an error in a cell raises nbclient's CellExecutionError)."""
    book = nbformat.read(path, as_version=4)
    start = time.perf_counter()
    NotebookClient(
        book, timeout=timeout, resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    seconds = time.perf_counter() - start
    EXECUTED.mkdir(parents=True, exist_ok=True)
    nbformat.write(book, EXECUTED / path.name)
    return seconds


def is_current(path: pathlib.Path) -> bool:
    """Whether the executed copy of `path` is newer than it and than the library's modules."""
    copy = EXECUTED / path.name
    if not copy.exists():
        return False
    sources = [path, *(ROOT / "spherejax").rglob("*.py")]
    return copy.stat().st_mtime > max(source.stat().st_mtime for source in sources)


def main() -> int:
    seconds = {p.stem: round(execute(p), 1) for p in NOTEBOOKS if not is_current(p)}
    print(json.dumps({"executed_seconds": seconds, "reused": len(NOTEBOOKS) - len(seconds)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
