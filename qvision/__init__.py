"""qvision: combinatorial problems of computer vision, declared once, solved by name.

>>> import numpy as np, qvision
>>> from qvision.problems import BalancedKMeans
>>> problem = BalancedKMeans(np.random.default_rng(0).normal(size=(6, 2)), sizes=(3, 3))
>>> qvision.solve(problem, solver="exhaustive").best.sizes
(3, 3)
"""

from .errors import (LicenceError, MissingDependencyError, SolverUnavailableError, QvisionError, StateBudgetError, UnknownNameError,
                     UnknownParameterError, UnknownSolverError, UnsupportedProblemError,
                     ValidationError)
from .hookspecs import hookimpl
from .problem import Problem, load
from .program import BinaryProgram
from .registry import (get_postprocessor, get_solver, postprocessors, problem_kinds,
                       register_plugin, solvers)
from .result import Result
from .solution import Solution
from .solve import solve
from .solver import PostProcessor, Solver

__version__ = "0.1.0"

__all__ = [
    "BinaryProgram", "Result", "Solution", "Problem", "Solver", "PostProcessor",
    "solve", "load", "solvers", "postprocessors", "problem_kinds", "get_solver",
    "get_postprocessor", "register_plugin", "hookimpl",
    "QvisionError", "ValidationError", "UnknownNameError", "UnknownSolverError",
    "UnknownParameterError", "UnsupportedProblemError", "MissingDependencyError",
    "StateBudgetError", "LicenceError", "SolverUnavailableError", "__version__",
]
