"""spherejax uses other libraries through their public API only, read from its source (an AST walk).

Nothing in spherejax/ imports another library's private module or private name, reads a private
attribute of another library's module or of an object one of its functions returned, or assigns
to an attribute of an imported module (monkeypatching).
"""

import ast
import os
import pathlib
import subprocess
import sys

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "spherejax"
OWN = "spherejax"
DOCUMENTED_HOOKS = {("warnings", "showwarning")}
"""Module attributes that their library documents as meant to be replaced by assignment
("You may replace this function with any callable by assigning to warnings.showwarning")."""


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _root(node: ast.AST) -> ast.AST:
    """The name an attribute chain, call or subscript starts from: `a` in `a.b(c)[d].e`."""
    while isinstance(node, ast.Attribute | ast.Call | ast.Subscript):
        node = node.func if isinstance(node, ast.Call) else node.value
    return node


def _imported(tree: ast.AST) -> tuple[set[str], set[str]]:
    """(names bound by importing another library, names bound by any import)."""
    foreign, every = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                name = alias.asname or alias.name.split(".")[0]
                every.add(name)
                if alias.name.split(".")[0] != OWN:
                    foreign.add(name)
        elif isinstance(node, ast.ImportFrom):
            own = node.level > 0 or (node.module or "").split(".")[0] == OWN
            for alias in node.names:
                every.add(alias.asname or alias.name)
                if not own:
                    foreign.add(alias.asname or alias.name)
    return foreign, every


def _foreign_objects(tree: ast.AST, foreign: set[str]) -> set[str]:
    """Names assigned what an expression on another library's names returns (`sol` in
    `sol = diffrax.diffeqsolve(...)`), so that their private attributes count as that library's."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and isinstance(_root(node.value), ast.Name):
            if _root(node.value).id in foreign:
                for target in node.targets:
                    elements = target.elts if isinstance(target, ast.Tuple) else [target]
                    names |= {e.id for e in elements if isinstance(e, ast.Name)}
    return names


def _import_violations(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Import):
        return [
            f"imports the private module {alias.name}"
            for alias in node.names
            if alias.name.split(".")[0] != OWN and any(map(_private, alias.name.split(".")))
        ]
    if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module.split(".")[0] != OWN:
        if any(map(_private, node.module.split("."))):
            return [f"imports from the private module {node.module}"]
        return [
            f"imports the private name {node.module}.{alias.name}"
            for alias in node.names
            if _private(alias.name)
        ]
    return []


def _patched(target: ast.AST, imported: set[str]) -> str | None:
    """The module attribute that assigning to (or deleting) `target` replaces, if any."""
    root = _root(target)
    if isinstance(target, ast.Subscript):  # module.__dict__[name] = ..., vars(module)[name] = ...
        inner = target.value
        if isinstance(inner, ast.Call) and ast.unparse(inner.func) == "vars" and inner.args:
            target, root = inner, _root(inner.args[0])
        elif isinstance(inner, ast.Attribute) and inner.attr == "__dict__":
            target = inner
        else:
            return None
    elif not isinstance(target, ast.Attribute):
        return None
    if not (isinstance(root, ast.Name) and root.id in imported):
        return None
    written = ast.unparse(target)
    return None if tuple(written.split(".")) in DOCUMENTED_HOOKS else written


def _patch_violations(node: ast.AST, imported: set[str]) -> list[str]:
    if isinstance(node, ast.Assign | ast.Delete):
        targets = node.targets
    elif isinstance(node, ast.AugAssign | ast.AnnAssign):
        targets = [node.target]
    elif (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id in ("setattr", "delattr")
        and node.args
    ):
        targets = [ast.Attribute(node.args[0], "<setattr>", ast.Store())]
    else:
        return []
    elements = [e for t in targets for e in (t.elts if isinstance(t, ast.Tuple) else [t])]
    found = [_patched(element, imported) for element in elements]
    return [
        f"assigns to {written}, an attribute of an imported module" for written in found if written
    ]


def violations(source: str) -> list[str]:
    """Every use of another library's private parts, and every monkeypatch, in `source`, as
    "line N: what" strings."""
    tree = ast.parse(source)
    foreign, imported = _imported(tree)
    objects = _foreign_objects(tree, foreign)
    found = []
    for node in ast.walk(tree):
        messages = _import_violations(node) + _patch_violations(node, imported)
        if isinstance(node, ast.Attribute) and _private(node.attr):
            root = _root(node)
            if isinstance(root, ast.Name) and root.id in foreign | objects:
                messages.append(f"reads the private attribute {ast.unparse(node)}")
        found += [f"line {node.lineno}: {message}" for message in messages]
    return found


def test_spherejax_uses_other_libraries_through_their_public_api_only():
    found = {
        str(path.relative_to(PACKAGE.parent)): violations(path.read_text())
        for path in sorted(PACKAGE.rglob("*.py"))
    }
    assert len(found) > 50  # the walk sees the whole package, every folder
    assert not {path: lines for path, lines in found.items() if lines}


PLANTED = [
    ("import diffrax._integrate\n", "private module diffrax._integrate"),
    ("from optimistix._ad import lx\n", "private module optimistix._ad"),
    ("from jax import _src\n", "private name jax._src"),
    ("import equinox as eqx\neqx._errors.EQX_ON_ERROR\n", "private attribute eqx._errors"),
    ("import optimistix as optx\ns = optx.Bisection(1, 1)\nx = s._state\n", "attribute s._state"),
    ("from diffrax import diffeqsolve\nsol = diffeqsolve()\nsol._y\n", "attribute sol._y"),
    ("import lineax as lx\na, b = lx.solve()\na._x\n", "attribute a._x"),
    ("import diffrax\ndiffrax.diffeqsolve = None\n", "assigns to diffrax.diffeqsolve"),
    ("import diffrax as dfx\ndfx._integrate.eqxi = 1\n", "assigns to dfx._integrate.eqxi"),
    ("import diffrax as dfx\ndfx._integrate.eqxi = 1\n", "attribute dfx._integrate"),
    ("import jax\nsetattr(jax, 'jit', None)\n", "assigns to jax.<setattr>"),
    ("import jax\ndelattr(jax.numpy, 'sin')\n", "assigns to jax.numpy.<setattr>"),
    ("import jax\nvars(jax)['jit'] = None\n", "assigns to vars(jax)"),
    ("import jax\njax.__dict__['jit'] = None\n", "assigns to jax.__dict__"),
    ("def f():\n    import numpy as np\n    np.pi, y = 3, 4\n", "assigns to np.pi"),
    ("from .trace_cache import persistent_jit\npersistent_jit.cache = {}\n", "assigns to"),
    ("import os\ndel os.environ\n", "assigns to os.environ"),
]


@pytest.mark.parametrize("source, expected", PLANTED)
def test_the_checker_finds_each_planted_violation(source, expected):
    found = violations(source)
    assert len(found) == sum(s == source for s, _ in PLANTED), found
    assert [line for line in found if expected in line], found


ALLOWED = """
import functools
import warnings
from importlib import metadata as _metadata

import diffrax
import jax.numpy as jnp

from . import trace_cache as _trace_cache
from .._models import rolling as _rolling


class Watch:
    def __init__(self, value):
        self.solution = diffrax.diffeqsolve()
        self._value = value
        setattr(self, "value", value)

    def twice(self):
        return 2 * self._value


sol = diffrax.diffeqsolve()
print(sol.ys, jnp.__name__, diffrax.__version__, _rolling._private_helper)
_trace_cache.use_directory("x")
warnings.showwarning = print  # the documented hook
environment = {}
environment["a"] = 1
"""


def test_the_checker_allows_public_names_dunders_own_modules_and_documented_hooks():
    assert violations(ALLOWED) == []


def test_the_suite_runs_with_equinoxs_checks_off():
    # conftest turns them off before anything imports equinox, as the command does.
    import equinox as eqx
    import jax

    text = str(jax.make_jaxpr(lambda x: eqx.error_if(x, x < 0, "negative"))(1.0))
    assert "callback" not in text, text


def test_import_spherejax_loads_neither_jax_nor_equinox_and_start_turns_their_checks_off():
    env = {k: v for k, v in os.environ.items() if k != "EQX_ON_ERROR"}
    program = (
        "import sys, os, warnings; warnings.filterwarnings('error', '.*checks stay on'); "
        "import spherejax as sj; "
        "assert not {'jax', 'equinox'} & set(sys.modules), sorted(sys.modules); "
        "sj.runtime.start(compilation_cache=False); import equinox as eqx, jax; "
        "assert os.environ['EQX_ON_ERROR'] == 'off'; "
        "text = str(jax.make_jaxpr(lambda x: eqx.error_if(x, x < 0, 'negative'))(1.0)); "
        "assert 'callback' not in text, text; "
        "assert sorted(sj.__all__) == sorted(set(sj.__all__)) and set(sj.__all__) <= set(dir(sj)); "
        "assert all(getattr(sj, name) is not None for name in sj.__all__)"
    )
    subprocess.run([sys.executable, "-c", program], env=env, check=True, timeout=300)


def test_start_warns_once_when_equinox_came_first():
    env = {k: v for k, v in os.environ.items() if k != "EQX_ON_ERROR"}
    program = (
        "import warnings, equinox, spherejax as sj\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    sj.runtime.skip_equinox_checks(); sj.runtime.skip_equinox_checks()\n"
        "assert len(caught) == 1 and 'checks stay on' in str(caught[0].message), caught\n"
    )
    subprocess.run([sys.executable, "-c", program], env=env, check=True, timeout=300)
