"""qvision: combinatorial problems of computer vision, declared once, solved by name.

>>> import numpy as np, qvision
>>> from qvision.problems import BalancedKMeans
>>> problem = BalancedKMeans(np.random.default_rng(0).normal(size=(6, 2)), sizes=(3, 3))
>>> qvision.solve(problem, solver="exhaustive").best.sizes
(3, 3)
"""

from importlib import metadata as _metadata

from qvision.lazy import lazy_exports

try:
    __version__ = _metadata.version("qvision")
except _metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0.0.0+unknown"

# Where each public name lives. They load on first use (PEP 562), so that `import qvision`,
# `qvision --version` and `qvision --help` do not pay for dimod and scipy up front.
_HOMES = {
    "Resolve": "qvision.solving.resolve", "Posterior": "posterior",
    "Problem": "qvision.plugins_api.problem", "load": "qvision.solving.loading", "BinaryProgram": "program",
    "ProgramBuilder": "qvision.program.builder", "Chain": "qvision.program.chain",
    "viterbi_many": "qvision.program.chain",
    "PartitionFunction": "qvision.plugins_api.result", "Result": "qvision.plugins_api.result",
    "Solution": "qvision.plugins_api.solution",
    "PostProcessor": "qvision.plugins_api.solver", "Solver": "qvision.plugins_api.solver",
    "hookimpl": "qvision.plugins_api.hookspecs",
    "sampler": "qvision.ocean.samplers", "SolverSampler": "qvision.ocean.samplers",
    "dimod_solver": "qvision.ocean.dimod_adapter",
    "PenaltyComposite": "qvision.ocean.composite",
    "from_bqm": "qvision.program.dimod_models", "from_cqm": "qvision.program.dimod_models",
    "read_program": "qvision.program.formats", "write_program": "qvision.program.formats",
    **{name: "qvision.plugins_api.registry" for name in ("get_postprocessor", "get_solver", "postprocessors",
                                     "problem_kinds", "register_plugin", "solvers",
                                     "unregister_plugin")},
    **{name: "errors" for name in (
        "BudgetError", "LicenceError", "MissingDependencyError", "MissingExtraError",
        "PluginError", "QvisionError", "SolverUnavailableError", "StateBudgetError",
        "UnknownNameError", "UnknownParameterError", "UnknownSolverError",
        "UnsupportedProblemError", "ValidationError", "OutputError", "ParameterError",
        "WorkerDiedError", "BenchInterrupted", "EmbeddingError", "WindowError")},
}

# Bound now, not lazily: the submodule of the same name would otherwise shadow the function
# once anything imports it (numpy is all it loads).
from qvision.solving.solve import solve  # noqa: E402

__all__ = [
    "BinaryProgram", "ProgramBuilder", "Chain", "viterbi_many", "Result", "Solution", "Problem", "Solver", "PostProcessor", "Resolve",
    "Posterior", "PartitionFunction",
    "sampler", "SolverSampler", "dimod_solver", "PenaltyComposite",
    "from_bqm", "from_cqm", "read_program", "write_program",
    "solve", "load", "solvers", "postprocessors", "problem_kinds", "get_solver",
    "get_postprocessor", "register_plugin", "unregister_plugin", "hookimpl",
    "QvisionError", "ValidationError", "ParameterError", "UnknownNameError", "UnknownSolverError",
    "UnknownParameterError", "UnsupportedProblemError", "MissingDependencyError",
    "BudgetError", "StateBudgetError", "LicenceError", "SolverUnavailableError", "PluginError",
    "MissingExtraError", "OutputError", "WorkerDiedError", "BenchInterrupted", "EmbeddingError",
    "WindowError", "__version__",
]

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
