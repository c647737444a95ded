"""The package's layout (docs/architecture.md): public faces that only re-export, and folders
whose imports run one way, with no circle, lazy imports included."""

import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).parent.parent / "spherejax"
FACES = sorted(PACKAGE.glob("*.py"))


def folder_imports(source: str) -> set[str]:
    """The other folders of the package that a module in a folder imports (`from ..x import`,
    `from .. import x`), at the top or inside a function."""
    folders = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level == 2:
            if node.module:
                folders.add(node.module.split(".")[0])
            else:
                folders.update(alias.name for alias in node.names)
    return folders


def folder_graph() -> dict[str, set[str]]:
    graph = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).parts
        if len(parts) == 2:
            graph.setdefault(parts[0], set()).update(folder_imports(path.read_text()))
    return graph


def cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A circle of folders in `graph`, or None."""
    state: dict[str, str] = {}

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return path[path.index(nxt) :] + [nxt] if nxt in path else [node, nxt]
            if nxt not in state and (found := visit(nxt, path + [nxt])):
                return found
        state[node] = "done"
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start, [start])):
            return found
    return None


def test_the_checker_finds_a_planted_circle_and_lazy_imports():
    assert folder_imports("def f():\n    from .._sweep.store import x\n") == {"_sweep"}
    assert folder_imports("from .. import _core\nfrom .sibling import y\n") == {"_core"}
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) is None


def test_no_two_folders_import_each_other_in_a_circle():
    graph = folder_graph()
    assert {"_core", "_models", "_solve", "_sweep"} <= set(graph)
    assert cycle(graph) is None
    assert not graph["_core"] and not graph["_caching"] - {"_caching"}


@pytest.mark.parametrize("path", FACES, ids=lambda p: p.name)
def test_a_public_face_only_re_exports(path):
    """Only a docstring, imports and (for the command) its `__main__` guard; `__init__` may
    also hold `__all__`, `__version__` and the lazy loading of its submodules."""
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Expr | ast.Import | ast.ImportFrom):
            continue
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
            continue
        assert path.name == "__init__.py", (path.name, ast.unparse(node)[:80])


def module_imports(path: pathlib.Path) -> set[pathlib.Path]:
    """The package's modules that the module at `path` imports, at the top or lazily."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom) or node.level == 0:
            continue
        base = path.parent
        for _ in range(node.level - 1):
            base = base.parent
        names = [node.module] if node.module else [alias.name for alias in node.names]
        for name in names:
            target = base.joinpath(*name.split("."))
            for candidate in (target.with_suffix(".py"), target / "__init__.py"):
                if candidate.exists():
                    found.add(candidate)
    return found


def import_closure(path: pathlib.Path) -> set[pathlib.Path]:
    seen, todo = set(), [path]
    while todo:
        for nxt in module_imports(todo.pop()) - seen:
            seen.add(nxt)
            todo.append(nxt)
    return seen


def test_the_sweep_store_does_not_depend_on_orbit_analysis():
    closure = import_closure(PACKAGE / "_sweep" / "store.py")
    assert PACKAGE / "_sweep" / "axes.py" in closure
    assert not [p for p in closure if "_analysis" in p.parts]
    outcome = import_closure(PACKAGE / "_sweep" / "result.py")
    assert [p for p in outcome if "_analysis" in p.parts]  # the checker sees the dependency


def test_docs_architecture_lists_every_folder_and_what_it_may_import():
    """docs/architecture.md's table names each folder's dependencies, each from a lower row."""
    text = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    rows = [line.split("|")[1:3] for line in text.splitlines() if line.startswith("| `_")]
    order = [folder.strip().strip("`/") for folder, _ in rows]
    graph = folder_graph()
    assert set(order) == set(graph) | {"_caching", "_core"}
    for folder, allowed in rows:
        folder = folder.strip().strip("`/")
        below = order[order.index(folder) + 1 :]
        if "everything below" not in allowed:
            below = [name for name in below if f"`{name}`" in allowed]
        assert graph.get(folder, set()) - {folder} <= set(below), folder
