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

from qvision.errors import ValidationError
from qvision.lazy import lazy_module
from qvision.program.binary_program import BinaryProgram
from qvision.program.builder import ProgramBuilder
from qvision.program.sparse import row_ids

sp = lazy_module("scipy.sparse")

__all__ = ["with_slack_variables", "implications", "slack_weights", "MAX_SLACK_BITS"]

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


def implications(program: BinaryProgram) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The inequality rows that are implications inside a one-hot group, as exclusions.

    A row ``z_b − Σ_{a∈S} z_a <= 0`` whose ``S`` lies inside one one-hot equality row
    (``Σ_{a∈G} z_a = 1``, 0/1 coefficients) that does not hold ``b`` says "``b`` only after
    one of ``S``"; under that one-hot row it is exactly ``z_b z_g = 0`` for every ``g`` of
    ``G − S``. Returns which inequality rows those are (a mask), their exclusion pairs and
    names (``row|variable index``).

    >>> from qvision.program import BinaryProgram
    >>> program = BinaryProgram(range(4), eq_matrix=[[1, 1, 1, 0]], eq_rhs=[1],
    ...                         ineq_matrix=[[-1, 0, 0, 1]], ineq_rhs=[0])  # 3 only after 0
    >>> mask, pairs, names = implications(program)
    >>> mask.tolist(), pairs.tolist(), names
    ([True], [[3, 1], [3, 2]], ['ineq0|1', 'ineq0|2'])
    """
    a, e = program.ineq_matrix.tocsr(), program.ineq_rhs
    g, d = program.eq_matrix.tocsr(), program.eq_rhs
    n = program.num_variables
    g_rows = row_ids(g)
    not_unit = np.bincount(g_rows, weights=(g.data != 1), minlength=g.shape[0])
    one_hot = (d == 1) & (not_unit == 0) & (np.diff(g.indptr) > 0)
    member = one_hot[g_rows]
    times_in = np.bincount(g.indices[member], minlength=n)
    group_of = np.full(n, -1)
    group_of[g.indices[member]] = g_rows[member]
    group_of[times_in != 1] = -1  # a variable in no or two one-hot rows: no single group
    a_rows, plus, minus = row_ids(a), a.data == 1, a.data == -1
    count = lambda mask: np.bincount(a_rows, weights=mask, minlength=a.shape[0])  # noqa: E731
    head = np.full(a.shape[0], -1)
    head[a_rows[plus]] = a.indices[plus]
    tail_group = np.where(minus, group_of[a.indices], -2)
    low = np.full(a.shape[0], np.iinfo(np.int64).max)
    high = np.full(a.shape[0], -3)
    np.minimum.at(low, a_rows[minus], tail_group[minus])
    np.maximum.at(high, a_rows[minus], tail_group[minus])
    group = np.where((low == high) & (low >= 0), low, -1)
    mask = ((e == 0) & (count(plus) == 1) & (count(minus) >= 1) & (count(~plus & ~minus) == 0)
            & (group >= 0) & (group_of[np.maximum(head, 0)] != group))
    rows = np.flatnonzero(mask)
    # Every (row, member of its group), less the members the row lists: the exclusions.
    sizes = np.diff(g.indptr)[group[rows]]
    row_of_pair = np.repeat(rows, sizes)
    members = np.concatenate([g.indices[g.indptr[k]:g.indptr[k + 1]] for k in group[rows]]) if len(rows) \
        else np.zeros(0, dtype=np.int64)
    listed = np.isin(row_of_pair * n + members, a_rows[minus] * n + a.indices[minus])
    row_of_pair, members = row_of_pair[~listed], members[~listed]
    pairs = np.column_stack([head[row_of_pair], members]).astype(np.int64).reshape(-1, 2)
    names = [f"{program.ineq_names[r]}|{c}" for r, c in zip(row_of_pair.tolist(), members.tolist())]
    return mask, pairs, names


def with_slack_variables(program: BinaryProgram) -> BinaryProgram:
    """``program`` with every inequality row an equality over its own slack bits, but for
    implications inside a one-hot group, which become exclusions (:func:`implications`:
    exact under that row, and no slack for a sampler to wander through).

    Rows need integer coefficients and right-hand sides (else the slack cannot be exact;
    a program solver takes such rows as they are). A row no assignment can meet is refused.
    """
    if not len(program.ineq_names):
        return program
    implied, more_pairs, more_names = implications(program)
    exclusions = np.vstack([program.exclusions, more_pairs])
    exclusion_names = program.exclusion_names + more_names
    rest = np.flatnonzero(~implied)
    a, e = program.ineq_matrix.tocsr()[rest], program.ineq_rhs[rest]
    ineq_names = [program.ineq_names[r] for r in rest]
    if not len(rest):
        return (ProgramBuilder(program.variables)
                .objective(program.couplings, program.linear, program.offset)
                .equal(program.eq_matrix, program.eq_rhs, names=program.eq_names)
                .exclude(exclusions, names=exclusion_names)
                .hints(energy_resolution=program.energy_resolution)
                .build())
    integral = np.all(a.data == np.round(a.data)) and np.all(e == np.round(e))
    if not integral:
        raise ValidationError("ineq_matrix", "has rows with non-integer coefficients, which slack "
                              "bits cannot meet exactly", "scale the rows to integers, or use a solver "
                              "that consumes 'program' (see `qvision solvers`)")
    lowest = np.asarray(a.minimum(0).sum(axis=1)).ravel()  # the least a·z can be
    spans = np.round(e - lowest).astype(np.int64)
    if np.any(spans < 0):
        row = ineq_names[int(np.argmin(spans))]
        raise ValidationError("ineq_matrix", f"row {row!r} holds for no assignment", "check the row")
    weights = [slack_weights(int(span)) for span in spans]
    if max(len(w) for w in weights) > MAX_SLACK_BITS:
        raise ValidationError("ineq_matrix", "has a row whose slack needs more than "
                              f"{MAX_SLACK_BITS} bits", "scale the row down")
    added = sum(len(w) for w in weights)
    rows = np.repeat(np.arange(len(weights)), [len(w) for w in weights])
    slack = sp.csr_matrix((np.concatenate(weights).astype(float), (rows, np.arange(added))),
                          shape=(len(weights), added))
    labels = [("slack", name, k) for name, w in zip(ineq_names, weights) for k in range(len(w))]
    pad = sp.csr_matrix((program.eq_matrix.shape[0], added))
    couplings = sp.block_diag([program.couplings, sp.csr_matrix((added, added))]).tocsr()
    return (ProgramBuilder(program.variables + labels)
            .objective(couplings, np.concatenate([program.linear, np.zeros(added)]), program.offset)
            .equal(sp.hstack([program.eq_matrix, pad]), program.eq_rhs, names=program.eq_names)
            .equal(sp.hstack([a, slack]), e, names=ineq_names)
            .exclude(exclusions, names=exclusion_names)
            .hints(energy_resolution=program.energy_resolution)
            .build())
