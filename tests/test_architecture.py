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
        bad = {m for m in imported_modules(path) if m.split(".")[:2] in (["qvision", "problems"], ["qvision", "plugins"])}
        assert not bad, f"{path.name} imports {sorted(bad)}"


def test_no_plugin_imports_another_plugin_and_no_family_imports_a_plugin():
    for path in sorted((ROOT / "plugins").glob("*.py")) + sorted((ROOT / "problems").rglob("*.py")):
        own = f"qvision.plugins.{path.stem}"
        bad = {m for m in imported_modules(path)
               if m.split(".")[:2] == ["qvision", "plugins"] and not m.startswith(own)}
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
    from qvision.plugins_api.annealing import ANNEALING_PARAMETERS
    from qvision.plugins_api.miqp import MIQPSolver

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


# The layers of DESIGN.md, lowest first: each name is a module or a folder of qvision/. A
# module imports only modules of lower layers or of its own, at module level (an import
# deferred with ``lazy_module("qvision.x")`` counts as one); none imports qvision's own
# modules inside a function, which would hide a cycle, and there is no cycle at all.
LAYERS = [
    {"errors", "lazy", "jsonable", "progress", "interrupt", "moves", "posterior"},  # no qvision below them
    {"params", "options", "files", "validate", "executors", "boxes"},    # declarations, files
    {"program"},        # the binary program: data, evaluation, builder, slack, formats
    {"plugins_api"},    # contracts, hooks, the registry, the bases of solver plugins
    {"solving"},        # the one solve pipeline
    {"ocean"},          # dimod both ways, a thin layer over the pipeline
    {"__init__", "testing", "bench", "cli"},
]
LAYER_OF = {name: depth for depth, names in enumerate(LAYERS) for name in names}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(node: ast.ImportFrom | ast.Import, here: str, is_package: bool) -> list[str]:
    """The qvision modules an import statement names (relative ones resolved)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names if alias.name.split(".")[0] == "qvision"]
    if node.level:
        base = here.split(".")[: len(here.split(".")) - node.level + (1 if is_package else 0)]
        module = ".".join(base + ([node.module] if node.module else []))
    else:
        module = node.module or ""
    if module.split(".")[0] != "qvision":
        return []
    names = [f"{module}.{alias.name}" for alias in node.names]
    submodules = [n for n in names if (ROOT / (n.replace(".", "/") + ".py")).exists()
                  or (ROOT / n.replace(".", "/") / "__init__.py").exists()]
    return submodules if len(submodules) == len(names) else [module, *submodules]


def _imports(path: Path) -> tuple[set[str], set[str]]:
    """(module-level, function-level) qvision modules that ``path`` imports."""
    tree = ast.parse(path.read_text())
    here, is_package = _module_name(path), path.name == "__init__.py"
    top = {m for node in tree.body if isinstance(node, (ast.Import, ast.ImportFrom))
           for m in _imported(node, here, is_package)}
    top |= {node.args[0].value for node in ast.walk(tree)  # lazy_module("qvision.x") is an import of x
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "lazy_module"
            and isinstance(node.args[0], ast.Constant) and node.args[0].value.startswith("qvision.")}
    inner = {m for function in ast.walk(tree) if isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef))
             for node in ast.walk(function) if isinstance(node, (ast.Import, ast.ImportFrom))
             for m in _imported(node, here, is_package)}
    return top, inner


def _layer(module: str) -> str:
    """The layer name of a qvision module: its folder below qvision/, or its own name."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_every_core_module_sits_in_a_layer_and_imports_only_downwards():
    files = sorted((ROOT / "qvision").rglob("*.py"))
    found = {_layer(_module_name(path)) for path in files}
    assert found == set(LAYER_OF), f"unlayered {sorted(found - set(LAYER_OF))}, gone {sorted(set(LAYER_OF) - found)}"
    for path in files:
        name = _layer(_module_name(path))
        top, inner = _imports(path)
        for other in {_layer(m) for m in top} - {name}:
            assert LAYER_OF[other] <= LAYER_OF[name], f"{path.relative_to(ROOT)} ({name}) imports {other}"
        assert not inner, f"{path.relative_to(ROOT)} imports {sorted(inner)} inside a function: a hidden cycle"


def test_no_import_cycle_among_the_core_modules():
    graph = {_module_name(path): {m for m in _imports(path)[0] if m != "qvision"}
             for path in (ROOT / "qvision").rglob("*.py")}
    done, path = set(), []

    def visit(module: str) -> None:
        if module in path:
            raise AssertionError(f"import cycle: {' -> '.join(path[path.index(module):] + [module])}")
        if module in done or module not in graph:
            return
        path.append(module)
        for other in sorted(graph[module]):
            visit(other)
        path.pop()
        done.add(module)

    for module in sorted(graph):
        visit(module)


def test_the_layer_check_sees_function_level_deferred_and_upward_imports(tmp_path, monkeypatch):
    folder = tmp_path / "qvision" / "program"
    folder.mkdir(parents=True)
    planted = folder / "planted.py"
    planted.write_text("from qvision.errors import X\nfrom qvision.solving.run import Y\n"
                       "z = lazy_module('qvision.cli')\nfrom .builder import W\n"
                       "def f():\n    from qvision.solving.solve import solve\n")
    monkeypatch.setitem(globals(), "ROOT", tmp_path)
    top, inner = _imports(planted)
    assert top == {"qvision.errors", "qvision.solving.run", "qvision.cli", "qvision.program.builder"}
    assert inner == {"qvision.solving.solve"}
    assert LAYER_OF[_layer("qvision.solving.run")] > LAYER_OF[_layer("qvision.program.planted")]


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


def _function_lengths(path: Path):
    """(name, line, length) of every function, its docstring left out."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            documented = isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str)
            start = (body[1].lineno if len(body) > 1 else body[0].end_lineno + 1) if documented else body[0].lineno
            yield node.name, node.lineno, node.end_lineno - start + 1


def test_no_module_over_500_lines_and_no_function_over_60():
    """Small modules with one job each (issue 53): benchmarks aside."""
    too_long = []
    for folder in ("qvision", "plugins", "problems"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            lines = len(path.read_text().splitlines())
            if lines > 500:
                too_long.append(f"{path.relative_to(ROOT)}: {lines} lines")
            too_long += [f"{path.relative_to(ROOT)}:{line} {name}: {length} lines"
                         for name, line, length in _function_lengths(path) if length > 60]
    assert not too_long, too_long


def test_the_length_check_sees_a_long_function(tmp_path):
    planted = tmp_path / "long.py"
    planted.write_text('def f():\n    """Doc."""\n' + "    x = 1\n" * 61 + "\ndef g():\n    return 1\n")
    assert [(name, length) for name, _, length in _function_lengths(planted)] == [("f", 61), ("g", 1)]
