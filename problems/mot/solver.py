"""``linear-assignment``: track stitching (eq. 6.21) solved exactly, as a solver by name."""

from __future__ import annotations

from typing import TYPE_CHECKING

from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import Solver
from qvision.program import BinaryProgram

if TYPE_CHECKING:
    from .window_stitching import TrackStitching


class LinearAssignmentSolver(Solver):
    """The exact optimum of a track-stitching problem by a linear sum assignment (one sample).

    ``qvision track`` stitches every pair of windows through it, so that stitching is solved
    as every problem is, and a user can swap in a sampler to compare.
    """

    name = "linear-assignment"
    consumes = "problem"
    problem_types = ("track-stitching",)  # by kind: listing solvers loads no scipy
    summary = "exact track stitching by a linear sum assignment"
    parameters = {}

    def run(self, problem: TrackStitching, program: BinaryProgram) -> Result:
        return Result.from_samples(program, problem.optimum()[None, :], info={"status": "optimal"})
