"""The house rules of DESIGN.md, read from the source: the core knows no plugin or family."""

import ast
import re
from pathlib import Path

import qvision

ROOT = Path(__file__).resolve().parent.parent


def imported_modules(path: Path) -> set[str]:
    """Every module a file imports, relative imports resolved against its package."""
    package = {"qvision": "qvision", "plugins": "qvision.plugins",
               "problems": "qvision.problems"}[path.relative_to(ROOT).parts[0]]
    parts = path.relative_to(ROOT).parts[1:-1]
    here = ".".join([package, *parts])
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = here.rsplit(".", node.level - 1)[0] if node.level else ""
            module = ".".join(p for p in (base, node.module or "") if p)
            found.add(module)
            found.update(f"{module}.{alias.name}" for alias in node.names)
    return found


def string_literals(path: Path) -> list[tuple[int, str]]:
    """String constants that are not docstrings."""
    tree = ast.parse(path.read_text())
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef))
                  and node.body and isinstance(node.body[0], ast.Expr)
                  and isinstance(node.body[0].value, ast.Constant)}
    return [(node.lineno, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and id(node) not in docstrings]


def test_no_core_module_imports_a_family_or_a_plugin():
    for path in sorted((ROOT / "qvision").rglob("*.py")):
        bad = {m for m in imported_modules(path)
               if m.startswith(("qvision.problems", "qvision.plugins"))}
        assert not bad, f"{path.name} imports {sorted(bad)}"


def test_no_plugin_imports_another_plugin_and_no_family_imports_a_plugin():
    for path in sorted((ROOT / "plugins").glob("*.py")) + sorted((ROOT / "problems").rglob("*.py")):
        own = f"qvision.plugins.{path.stem}"
        bad = {m for m in imported_modules(path)
               if m.startswith("qvision.plugins") and not m.startswith(own)}
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


def test_families_import_only_themselves_and_the_core():
    for family in sorted(p for p in (ROOT / "problems").iterdir() if p.is_dir() and p.name != "__pycache__"):
        for path in family.rglob("*.py"):
            bad = {m for m in imported_modules(path) if m.startswith("qvision.problems.")
                   and not m.startswith(f"qvision.problems.{family.name}")}
            assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


def test_no_core_module_names_a_solver_post_processor_or_family():
    names = (set(qvision.solvers()) | set(qvision.postprocessors()) | set(qvision.problem_kinds())
             | {p.name for p in (ROOT / "problems").iterdir() if p.is_dir()} - {"__pycache__"})
    assert {"exhaustive", "boltzmann", "kmeans"} <= names
    for path in sorted((ROOT / "qvision").rglob("*.py")):
        for line, text in string_literals(path):
            words = set(re.findall(r"[a-z][a-z_-]*", text))
            assert not words & names, f"{path.name}:{line} names {sorted(words & names)}: {text!r}"


def test_every_package_folder_is_installed_without_a_list_to_edit():
    text = (ROOT / "pyproject.toml").read_text()
    assert "packages = [" not in text  # setup.py discovers them
    assert "find_packages" in (ROOT / "setup.py").read_text()


def test_every_error_class_lives_in_qvision_errors():
    # One module to read for what qvision raises; private control-flow exceptions aside.
    sources = sorted((ROOT / "qvision").rglob("*.py")) + sorted((ROOT / "plugins").glob("*.py")) \
        + sorted((ROOT / "problems").rglob("*.py"))
    for path in sources:
        if path == ROOT / "qvision" / "errors.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                bases = {getattr(b, "id", getattr(b, "attr", "")) for b in node.bases}
                assert not any(b.endswith(("Error", "Exception", "Interrupt", "Interrupted"))
                               for b in bases), f"{path.relative_to(ROOT)} defines {node.name}"
    assert issubclass(qvision.WindowError, qvision.QvisionError)


def test_no_core_module_names_a_parameter_only_a_plugin_declares():
    # Capabilities are declared (time_limit_parameter, profiles, supplied_arguments), so the
    # core never reads a plugin's parameter by its name. Names with an underscore only: a
    # plain word ("polish", "method") also says other things in a message.
    from qvision.annealing import ANNEALING_PARAMETERS
    from qvision.miqp import MIQPSolver

    dimod_names = {"num_samples"}  # dimod samplers' own convention, which the adapter reads
    core = set(ANNEALING_PARAMETERS) | set(MIQPSolver.parameters) | {"multipliers"} | dimod_names
    own = {name for solver in qvision.solvers()
           for name in qvision.get_solver(solver).declared_parameters()} - core
    own = {name for name in own if "_" in name}
    assert {"warm_share", "chain_strength"} <= own
    for path in sorted((ROOT / "qvision").rglob("*.py")):
        for line, text in string_literals(path):
            named = set(re.findall(r"[a-z][a-z_]*", text)) & own
            assert not named, f"{path.name}:{line} names {sorted(named)}: {text!r}"


# The layers of DESIGN.md, lowest first, covering every core module; a module imports only
# modules of lower layers or its own, at module level (an import deferred with
# ``lazy_module("qvision.x")`` counts as one). A function-level import of qvision's own
# modules would hide a cycle, so there is none, but for the listed exception.
LAYERS = [
    {"errors", "lazy", "jsonable", "sparse", "interrupt", "hookspecs", "moves", "posterior", "spaces"},
    {"boxes"},
    {"params", "options", "files", "budget", "validate", "executors"},
    {"evaluation", "penalties"},
    {"conversions"},
    {"program"},
    {"builder", "chain", "result", "slack", "interchange", "deferred"},
    {"problem", "solver", "solution", "multipliers"},
    {"registry"},
    {"annealing", "miqp", "dimod_adapter", "loading", "solver_call"},
    {"samplers", "composite"},
    {"dispatch"},
    {"solve"},
    {"__init__", "testing", "bench", "cli"},
]
LAYER_OF = {name: depth for depth, names in enumerate(LAYERS) for name in names}
DEFERRED = {("solution", "registry"): "a post-processor's accessors are looked up by name"}


def _own_modules(node: ast.ImportFrom, package_depth: int) -> list[str]:
    """The core modules a relative import names (``from .x import y``, ``from . import x``);
    one within a subpackage (level below its depth) names none."""
    if node.level < package_depth:
        return []
    if node.module:
        return [node.module.split(".")[0]]
    return [a.name for a in node.names if a.name in LAYER_OF] or ["__init__"]


def _imports(path: Path, package_depth: int) -> tuple[set[str], set[str]]:
    """(module-level, function-level) core modules that ``path`` imports."""
    tree = ast.parse(path.read_text())
    top = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            top.update(_own_modules(node, package_depth))
    for node in ast.walk(tree):  # lazy_module("qvision.x") stands for an import of x
        if (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "lazy_module"
                and isinstance(node.args[0], ast.Constant) and node.args[0].value.startswith("qvision.")):
            top.add(node.args[0].value.split(".")[1])
    inner = set()
    for function in ast.walk(tree):
        if isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(function):
                if isinstance(node, ast.ImportFrom):
                    inner.update(_own_modules(node, package_depth))
    return top, inner


def _core_files():
    """(layer name, path, package depth) of every core module; a subpackage is one name."""
    for path in sorted((ROOT / "qvision").rglob("*.py")):
        inside = path.relative_to(ROOT / "qvision").parts
        yield (inside[0] if len(inside) > 1 else path.stem), path, len(inside)


def test_every_core_module_sits_in_a_layer_and_imports_only_downwards():
    found = {name for name, _, _ in _core_files()}
    assert found == set(LAYER_OF), f"unlayered {sorted(found - set(LAYER_OF))}, gone {sorted(set(LAYER_OF) - found)}"
    for name, path, depth in _core_files():
        top, inner = _imports(path, depth)
        for other in top - {name}:
            assert LAYER_OF[other] <= LAYER_OF[name], f"{path.name} (layer {LAYER_OF[name]}) imports {other}"
        for other in inner - {name}:
            assert (name, other) in DEFERRED, f"{path.name} imports {other} inside a function: a hidden cycle"


def test_the_layer_check_sees_function_level_deferred_and_upward_imports(tmp_path):
    planted = tmp_path / "params.py"
    planted.write_text("from .errors import X\nfrom .registry import Y\nz = lazy_module('qvision.cli')\n"
                       "def f():\n    from .solve import solve\n    from . import __version__\n")
    top, inner = _imports(planted, 1)
    assert top == {"errors", "registry", "cli"} and inner == {"solve", "__init__"}
    assert LAYER_OF["registry"] > LAYER_OF["params"]


def test_every_public_callable_documents_its_parameters_and_shows_an_example():
    """numpydoc on the public API: a Parameters (or, for data classes, Attributes) section
    wherever there is an argument, and an Examples section, which runs as a doctest."""
    import inspect

    lacking = []
    for name in qvision.__all__:
        obj = getattr(qvision, name)
        if not (inspect.isclass(obj) or inspect.isfunction(obj)) or (
                inspect.isclass(obj) and issubclass(obj, BaseException)):
            continue
        doc = inspect.getdoc(obj) or ""
        target = obj.__init__ if inspect.isclass(obj) else obj
        try:
            arguments = [p for p in inspect.signature(target).parameters if p not in ("self", "args", "kwargs")]
        except (TypeError, ValueError):
            arguments = []
        if arguments and "Parameters\n---" not in doc and "Attributes\n---" not in doc:
            lacking.append(f"{name}: Parameters")
        if "Examples\n---" not in doc and ">>>" not in doc:
            lacking.append(f"{name}: Examples")
    assert not lacking, lacking
