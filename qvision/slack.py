"""Inequality rows as equalities over slack bits, so that samplers of BQMs can take them.

A row ``a·z <= e`` with integer coefficients becomes ``a·z + Σ_k c_k s_k = e`` over new
binary slack variables ``s``, whose weights ``c = 1, 2, 4, …`` (the last one cut so that
they sum to exactly ``e − min a·z``) reach every slack the row can have and no other. The
quadratic penalty of that equality then holds the row. Samples read back on the original
program drop the slack columns (:meth:`~qvision.Result.from_sampleset` keeps only the
program's variables), and their feasibility is judged on the original rows.

>>> from qvision.program import BinaryProgram
>>> program = BinaryProgram(["a", "b", "c"], linear=[-1, -1, -1], ineq_matrix=[[1, 1, 1]], ineq_rhs=[2])
>>> slacked = with_slack_variables(program)
>>> slacked.variables[3:], slacked.eq_names
([('slack', 'ineq0', 0), ('slack', 'ineq0', 1)], ['ineq0'])
"""

from __future__ import annotations

import numpy as np

from .errors import ValidationError
from .lazy import lazy_module
from .builder import ProgramBuilder
from .program import BinaryProgram

sp = lazy_module("scipy.sparse")

__all__ = ["with_slack_variables", "slack_weights", "MAX_SLACK_BITS"]

MAX_SLACK_BITS = 40  # a row whose slack needs more is no row of a binary model


def slack_weights(span: int) -> np.ndarray:
    """Weights of binary slack bits whose sums are exactly ``0..span``.

    >>> slack_weights(5).tolist(), slack_weights(4).tolist(), slack_weights(0).tolist()
    ([1, 2, 2], [1, 2, 1], [])
    """
    weights, total, bit = [], 0, 1
    while total < span:
        weights.append(min(bit, span - total))
        total += weights[-1]
        bit *= 2
    return np.array(weights, dtype=np.int64)


def with_slack_variables(program: BinaryProgram) -> BinaryProgram:
    """``program`` with every inequality row an equality over its own slack bits.

    Rows need integer coefficients and right-hand sides (else the slack cannot be exact;
    a program solver takes such rows as they are). A row no assignment can meet is refused.
    """
    if not len(program.ineq_names):
        return program
    a, e = program.ineq_matrix.tocsr(), program.ineq_rhs
    integral = np.all(a.data == np.round(a.data)) and np.all(e == np.round(e))
    if not integral:
        raise ValidationError("ineq_matrix", "has rows with non-integer coefficients, which slack "
                              "bits cannot meet exactly", "scale the rows to integers, or use a solver "
                              "that consumes 'program' (see `qvision solvers`)")
    lowest = np.asarray(a.minimum(0).sum(axis=1)).ravel()  # the least a·z can be
    spans = np.round(e - lowest).astype(np.int64)
    if np.any(spans < 0):
        row = program.ineq_names[int(np.argmin(spans))]
        raise ValidationError("ineq_matrix", f"row {row!r} holds for no assignment", "check the row")
    weights = [slack_weights(int(span)) for span in spans]
    if max(len(w) for w in weights) > MAX_SLACK_BITS:
        raise ValidationError("ineq_matrix", "has a row whose slack needs more than "
                              f"{MAX_SLACK_BITS} bits", "scale the row down")
    added = sum(len(w) for w in weights)
    rows = np.repeat(np.arange(len(weights)), [len(w) for w in weights])
    slack = sp.csr_matrix((np.concatenate(weights).astype(float), (rows, np.arange(added))),
                          shape=(len(weights), added))
    labels = [("slack", name, k) for name, w in zip(program.ineq_names, weights) for k in range(len(w))]
    pad = sp.csr_matrix((program.eq_matrix.shape[0], added))
    couplings = sp.block_diag([program.couplings, sp.csr_matrix((added, added))]).tocsr()
    return (ProgramBuilder(program.variables + labels)
            .objective(couplings, np.concatenate([program.linear, np.zeros(added)]), program.offset)
            .equal(sp.hstack([program.eq_matrix, pad]), program.eq_rhs, names=program.eq_names)
            .equal(sp.hstack([a, slack]), e, names=program.ineq_names)
            .exclude(program.exclusions, names=program.exclusion_names)
            .hints(energy_resolution=program.energy_resolution)
            .build())
