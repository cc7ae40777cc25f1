"""Problem families. Each lives in its own subpackage with its model, front end, baseline,
metrics and CLI commands, and registers itself through its own ``qvision`` entry point.

This package lists no family: ``from qvision.problems import BalancedKMeans`` finds any
registered problem class by its class name, and a family's other tools are imported from
its subpackage (``qvision.problems.kmeans``, ``qvision.problems.mot``).
"""




def __getattr__(name: str):
    if name.startswith("_"):
        raise AttributeError(name)
    import importlib.util

    if importlib.util.find_spec(f"{__name__}.{name}") is not None:  # a family's subpackage
        return importlib.import_module(f"{__name__}.{name}")
    from qvision.plugins_api.registry import get_problem_class, problem_kinds

    for kind in problem_kinds():
        cls = get_problem_class(kind)
        if cls.__name__ == name:
            return cls
    raise AttributeError(f"module 'qvision.problems' has no attribute {name!r}; registered "
                         f"problem classes: {', '.join(sorted(get_problem_class(k).__name__ for k in problem_kinds()))}"
                         ". Other tools are imported from the family's subpackage, e.g. "
                         "qvision.problems.kmeans")
