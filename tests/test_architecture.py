"""The model contract, read from the source by an AST walk (not a text search).

Outside spherejax/_models no module checks a concrete model type (isinstance, issubclass,
`type(x) is`), indexes a state by a literal position, or calls getattr/hasattr on a model; and no
module imports another folder's underscore name. The checker is tested on planted sources too.
"""

import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "spherejax"
MODELS = PACKAGE / "_models"
ONE_STATE = {"y", "y0", "y_end"}
"""Names (and attributes, but for "y", a surface's coordinate) of one state (d,): any literal
index into them reads a component by position."""
MANY_STATES = {"ys", "y0s", "states", "final"}
"""Names and attributes of states (..., d): a literal last index reads a component."""
POLAR_ANALYSIS = ("orbit.py", "orbits.py", "orbit_quadrature.py", "orbit_roots.py")
"""The orbit analysis of the polar model in spherejax/_analysis: its y0 is (rho, rhodot, phi,
phidot[, spin]) by its public signature (`sj.analysis.turning_points(model, y0)`, ...), the
paper's order, so it may read that state by position (it checks the model's type nowhere)."""


def model_classes() -> set[str]:
    """The concrete models defined in spherejax/_models: the classes that derive from
    `AbstractModel`, the abstract ones (declared capabilities) left out."""
    bases = {}
    for path in MODELS.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                bases[node.name] = {_name(base) for base in node.bases}
    models, grown = {"AbstractModel"}, True
    while grown:
        new = {name for name, parents in bases.items() if parents & models} - models
        models, grown = models | new, bool(new)
    return {name for name in models if not name.startswith("Abstract")}


def _name(node) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    return None


def _types(node) -> list:
    """The classes named by isinstance's second argument: a name, a tuple or an `A | B`."""
    if isinstance(node, ast.Tuple):
        return [leaf for item in node.elts for leaf in _types(item)]
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.BitOr):
        return _types(node.left) + _types(node.right)
    return [node]


def _literal_index(node) -> bool:
    """Whether a subscript's index is a literal position: 0, -1, 0:4:2, (..., 0), (:, 1)."""
    if isinstance(node, ast.Tuple):
        return any(_literal_index(item) for item in node.elts)
    if isinstance(node, ast.Slice):
        bounds = (node.lower, node.upper, node.step)
        return any(isinstance(b, ast.Constant | ast.UnaryOp) for b in bounds if b is not None)
    if isinstance(node, ast.UnaryOp):
        return isinstance(node.operand, ast.Constant)
    return isinstance(node, ast.Constant) and isinstance(node.value, int)


def _positional(node: ast.Subscript) -> bool:
    """Whether a subscript reads a state component by a literal position."""
    name, index = _name(node.value), node.slice
    if name in ONE_STATE and (name != "y" or isinstance(node.value, ast.Name)):
        return _literal_index(index)
    if name in MANY_STATES and isinstance(index, ast.Tuple) and index.elts:
        return _literal_index(index.elts[-1])
    return False


def _is_model(node) -> bool:
    name = _name(node)
    return name is not None and (name == "model" or name.endswith("_model"))


def _folder(module: str) -> str:
    """The package folder of a dotted module name inside spherejax ("" for a public face)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 2 else ""


def _resolve(module: str, node: ast.ImportFrom) -> str:
    base = module.split(".")[: len(module.split(".")) - node.level]
    return ".".join(base + ([node.module] if node.module else []))


def violations(source: str, module: str, classes: set[str]) -> list[str]:
    """Every breach of the contract in one module's source (its dotted name `module`)."""
    found, aliases = [], set()
    for node in ast.walk(ast.parse(source)):
        line = getattr(node, "lineno", 0)
        if isinstance(node, ast.ImportFrom) and node.level:
            target = _resolve(module, node)
            other = _folder(target + ".x") != _folder(module) and target != "spherejax"
            for alias in node.names:
                if other and alias.name.startswith("_"):
                    found.append(f"{module}:{line} imports {target}.{alias.name}")
                if other and target.count(".") >= 1:
                    aliases.add(alias.asname or alias.name)
        elif isinstance(node, ast.Call) and _name(node.func) in ("isinstance", "issubclass"):
            if len(node.args) == 2:
                for leaf in _types(node.args[1]):
                    if _name(leaf) in classes:
                        found.append(f"{module}:{line} checks the model type {_name(leaf)}")
        elif isinstance(node, ast.Call) and _name(node.func) in ("getattr", "hasattr"):
            if isinstance(node.func, ast.Name) and node.args and _is_model(node.args[0]):
                found.append(f"{module}:{line} probes a model with {node.func.id}")
        elif isinstance(node, ast.Compare) and isinstance(node.left, ast.Call):
            call = node.left
            if _name(call.func) == "type" and any(_name(c) in classes for c in node.comparators):
                found.append(f"{module}:{line} compares type() with a model class")
        elif isinstance(node, ast.Subscript) and _positional(node):
            found.append(f"{module}:{line} reads {_name(node.value)} by position")
        elif isinstance(node, ast.Attribute) and node.attr.startswith("_"):
            if _name(node.value) in aliases and not node.attr.startswith("__"):
                found.append(f"{module}:{line} uses {_name(node.value)}.{node.attr}")
    return found


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        relative = path.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(relative.parts)
        yield path, name.removesuffix(".__init__")


def test_no_consumer_checks_a_model_type_reads_a_state_by_position_or_probes_a_model():
    classes = model_classes()
    assert {"RollingSphere", "RollingBall"} <= classes and "AbstractModel" not in classes
    found = []
    for path, module in _modules():
        inside_models = path.is_relative_to(MODELS) or path.name in POLAR_ANALYSIS
        breaches = violations(path.read_text(), module, classes)
        # The models' own folder (and the polar orbit analysis) may read states by position.
        found += [b for b in breaches if not inside_models or " imports " in b or " uses " in b]
    assert found == []


PLANTED = """
from .._models.ball import RollingBall, _private
from .._sweep import store

def consumer(model, traj, y):
    if isinstance(model, (RollingBall, int)):
        pass
    if isinstance(traj.model, int | RollingBall) or type(model) is RollingBall:
        pass
    rho, xy, first = y[0], traj.ys[:, 0:4:2], traj.ys[0]
    surface = getattr(model, "surface", None)
    return hasattr(traj.model, "rho"), store._hidden
"""


def test_the_checker_finds_every_planted_breach():
    found = violations(PLANTED, "spherejax._plot.figures", {"RollingBall"})
    expected = [
        "imports spherejax._models.ball._private",
        "checks the model type RollingBall",
        "checks the model type RollingBall",
        "compares type() with a model class",
        "reads y by position",
        "reads ys by position",
        "probes a model with getattr",
        "probes a model with hasattr",
        "uses store._hidden",
    ]
    assert sorted(f.split(" ", 1)[1] for f in found) == sorted(expected)


@pytest.mark.parametrize(
    "source",
    [
        "def f(model, y, names):\n    return y[..., names.index('x')], model.polar_state(y)",
        "from .abstract import AbstractModel\nisinstance(m, AbstractModel)",
        "from .._core.status import Status\nx = Status.SUCCESS",
    ],
)
def test_the_checker_accepts_declared_capabilities(source):
    assert violations(source, "spherejax._plot.figures", {"RollingBall"}) == []
