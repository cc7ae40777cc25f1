"""qvision: combinatorial problems of computer vision, declared once, solved by name.

>>> import numpy as np, qvision
>>> from qvision.problems import BalancedKMeans
>>> problem = BalancedKMeans(np.random.default_rng(0).normal(size=(6, 2)), sizes=(3, 3))
>>> qvision.solve(problem, solver="exhaustive").best.sizes
(3, 3)
"""

from .dispatch import Resolve
from .errors import (BudgetError, LicenceError, MissingDependencyError, MissingExtraError, PluginError,
                     QvisionError, SolverUnavailableError, StateBudgetError, UnknownNameError,
                     UnknownParameterError, UnknownSolverError, UnsupportedProblemError,
                     ValidationError)
from .hookspecs import hookimpl
from .params import ParameterError
from .posterior import Posterior
from .problem import Problem, load
from .program import BinaryProgram
from .registry import (get_postprocessor, get_solver, postprocessors, problem_kinds,
                       register_plugin, solvers, unregister_plugin)
from .result import PartitionFunction, Result
from .solution import Solution
from .solve import solve
from .solver import PostProcessor, Solver

__version__ = "0.1.0"

__all__ = [
    "BinaryProgram", "Result", "Solution", "Problem", "Solver", "PostProcessor", "Resolve",
    "Posterior", "PartitionFunction",
    "solve", "load", "solvers", "postprocessors", "problem_kinds", "get_solver",
    "get_postprocessor", "register_plugin", "unregister_plugin", "hookimpl",
    "QvisionError", "ValidationError", "ParameterError", "UnknownNameError", "UnknownSolverError",
    "UnknownParameterError", "UnsupportedProblemError", "MissingDependencyError",
    "BudgetError", "StateBudgetError", "LicenceError", "SolverUnavailableError", "PluginError",
    "MissingExtraError", "__version__",
]
