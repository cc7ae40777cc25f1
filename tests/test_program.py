"""BinaryProgram: energies, BQM/CQM conversion and the default multiplier, each checked
against the formulas evaluated directly with dense numpy."""

import dimod
import numpy as np
import pytest
from conftest import all_states

import qvision
from qvision import BinaryProgram


def random_program(rng, n=9, rows=3, exclusions=2):
    q = rng.normal(size=(n, n))
    b = rng.normal(size=n)
    g = rng.integers(0, 2, size=(rows, n)).astype(float)
    # Right-hand sides taken from a random state whose excluded pairs are cleared, so that
    # the rows always admit a feasible state.
    pairs = np.stack([rng.choice(n, 2, replace=False) for _ in range(exclusions)])
    witness = rng.integers(0, 2, size=n)
    witness[pairs[:, 0]] = 0
    d = g @ witness
    program = BinaryProgram([f"v{i}" for i in range(n)], q, b, 1.25, eq_matrix=g, eq_rhs=d,
                            exclusions=pairs)
    return program, q, b, g, d, pairs


def direct_energy(z, q, b, c, g, d, pairs, lam_eq, lam_ex):
    objective = np.einsum("mi,ij,mj->m", z, q, z) + z @ b + c
    penalty = ((z @ g.T - d) ** 2) @ lam_eq + (z[:, pairs[:, 0]] * z[:, pairs[:, 1]]) @ lam_ex
    return objective, objective + penalty


@pytest.mark.parametrize("multipliers", [0.0, 3.5, "per-row"])
def test_bqm_energy_equals_direct_formula(rng, multipliers):
    program, q, b, g, d, pairs = random_program(rng)
    rows = len(program.penalty_rows)
    lam = rng.uniform(0.5, 5, size=rows) if multipliers == "per-row" else np.full(rows, multipliers)
    z = rng.integers(0, 2, size=(200, program.num_variables)).astype(float)
    objective, energy = direct_energy(z, q, b, 1.25, g, d, pairs, lam[:3], lam[3:])

    np.testing.assert_allclose(program.objective(z), objective, rtol=1e-10)
    np.testing.assert_allclose(program.energy(z, lam), energy, rtol=1e-10)
    bqm = program.to_bqm(lam)
    np.testing.assert_allclose(bqm.energies((z, program.variables)), energy, rtol=1e-10)


def test_recompiling_with_new_multipliers_matches_a_fresh_program(rng):
    program, q, b, g, d, pairs = random_program(rng)
    z = rng.integers(0, 2, size=(50, program.num_variables)).astype(float)
    for value in (0.1, 2.0, 40.0):
        fresh = BinaryProgram(program.variables, q, b, 1.25, eq_matrix=g, eq_rhs=d,
                              exclusions=pairs)
        np.testing.assert_allclose(program.to_bqm(value).energies((z, program.variables)),
                                   fresh.energy(z, value), rtol=1e-10)


def test_multiplier_mapping_by_row_name(rng):
    program, *_ = random_program(rng)
    named = {name: float(i + 1) for i, name in enumerate(program.penalty_rows)}
    np.testing.assert_array_equal(program.multiplier_vector(named),
                                  np.arange(1, len(named) + 1))
    with pytest.raises(qvision.ValidationError, match="multipliers"):
        program.multiplier_vector({"nope": 1.0})
    with pytest.raises(qvision.ValidationError, match="non-negative"):
        program.multiplier_vector(-1.0)


@pytest.mark.parametrize("seed", range(12))
def test_default_multiplier_makes_the_feasible_optimum_the_ground_state(seed):
    rng = np.random.default_rng(seed)
    program, q, b, g, d, pairs = random_program(rng, n=8, rows=2, exclusions=1)
    z = all_states(program.num_variables)
    feasible = program.is_feasible(z)
    assert feasible.any()
    energy = program.to_bqm().energies((z, program.variables))
    objective = program.objective(z)
    assert energy[~feasible].min() > objective[feasible].min()
    # With a known feasible point the bound is tighter, and still provable.
    witness = z[np.flatnonzero(feasible)[-1]]
    hinted = BinaryProgram(program.variables, q, b, 1.25, eq_matrix=g, eq_rhs=d,
                           exclusions=pairs, feasible_point=witness)
    assert hinted.default_multiplier() <= program.default_multiplier()
    energy = hinted.to_bqm().energies((z, program.variables))
    assert energy[~feasible].min() > objective[feasible].min()


def test_default_multiplier_refuses_fractional_rows():
    program = BinaryProgram(range(3), eq_matrix=[[0.5, 1, 1]], eq_rhs=[1])
    with pytest.raises(qvision.ValidationError, match="non-integer"):
        program.default_multiplier()


def test_row_multipliers_lower_the_provable_ones_row_by_row_and_are_checked():
    # One exclusion and one equality row; the problem's own proof is smaller on the first.
    program = BinaryProgram(range(3), quadratic=[[0, -1, 0], [0, 0, 0], [0, 0, 0]],
                            eq_matrix=[[0, 1, 1]], eq_rhs=[1], exclusions=[[0, 1]],
                            row_multipliers=[0.5, 100.0])
    scalar = program.default_multiplier()
    assert scalar < 100
    np.testing.assert_allclose(program.multiplier_vector(None), [0.5, scalar])
    np.testing.assert_allclose(program.provable_multipliers(), [0.5, scalar])
    for bad in (np.array([1.0]), np.array([1.0, -1.0]), np.array([np.nan, 1.0])):
        with pytest.raises(qvision.ValidationError, match="row_multipliers"):
            BinaryProgram(range(2), exclusions=[[0, 1]], eq_matrix=[[1, 1]], eq_rhs=[1],
                          row_multipliers=bad)


@pytest.mark.parametrize("field, value", [
    ("feasible_point", [0, 2]), ("feasible_point", [1.0]), ("feasible_point", [np.nan, 0]),
    ("multiplier_bound", -1.0), ("multiplier_bound", np.inf), ("multiplier_bound", np.nan)])
def test_program_hints_are_checked_data(field, value):
    with pytest.raises(qvision.ValidationError, match=field):
        BinaryProgram(range(2), exclusions=[[0, 1]], **{field: value})


@pytest.mark.parametrize("solver", ["exhaustive", "scip", "neal", "tabu", "sqa"])
def test_a_program_without_variables_has_its_offset_as_the_one_answer(solver):
    if solver == "scip":
        pytest.importorskip("pyscipopt")
    sol = qvision.solve(BinaryProgram([], offset=1.5), solver=solver)
    assert sol.objective == 1.5 and sol.info["status"] == "optimal"
    impossible = BinaryProgram([], offset=1.5, eq_matrix=np.zeros((1, 0)), eq_rhs=[1])
    assert not qvision.solve(impossible, solver=solver).feasible


def test_violations_and_feasibility():
    program = BinaryProgram(range(4), eq_matrix=[[1, 1, 1, 1]], eq_rhs=[2], eq_names=["two"],
                            ineq_matrix=[[1, 1, 0, 0]], ineq_rhs=[1], ineq_names=["atmost"],
                            exclusions=[[2, 3]], exclusion_names=["apart"])
    z = np.array([[1, 1, 0, 0], [0, 0, 1, 1], [1, 0, 1, 0], [1, 1, 1, 1]])
    np.testing.assert_array_equal(program.violations(z),
                                  [[0, 1, 0], [0, 0, 1], [0, 0, 0], [2, 1, 1]])
    np.testing.assert_array_equal(program.is_feasible(z), [False, False, True, False])
    assert program.constraint_names == ["two", "atmost", "apart"]
    with pytest.raises(qvision.ValidationError, match="inequality"):
        program.to_bqm(1.0)


def test_cqm_holds_the_same_objective_and_constraints(rng):
    program, *_ = random_program(rng)
    cqm = program.to_cqm()
    z = rng.integers(0, 2, size=(64, program.num_variables)).astype(float)
    samples = [dict(zip(program.variables, row)) for row in z]
    np.testing.assert_allclose([cqm.objective.energy(s) for s in samples], program.objective(z))
    np.testing.assert_array_equal([cqm.check_feasible(s) for s in samples],
                                  program.is_feasible(z))
    assert set(cqm.constraints) == set(program.constraint_names)


@pytest.mark.parametrize("kwargs, field", [
    ({"quadratic": np.full((3, 3), np.nan)}, "quadratic"),
    ({"quadratic": np.ones((2, 3))}, "quadratic"),
    ({"linear": [1, 2]}, "linear"),
    ({"eq_matrix": [[1, 1, 1]], "eq_rhs": [1, 2]}, "eq_rhs"),
    ({"exclusions": [[0, 5]]}, "exclusions"),
    ({"eq_matrix": [[1, 1, 1]], "eq_rhs": [1], "eq_names": ["a", "b"]}, "eq_names"),
])
def test_bad_program_inputs_name_the_field(kwargs, field):
    with pytest.raises(qvision.ValidationError, match=field) as error:
        BinaryProgram(range(3), **kwargs)
    assert isinstance(error.value, ValueError)
    assert error.value.field == field


def test_repeated_labels_and_bad_samples_are_rejected():
    with pytest.raises(qvision.ValidationError, match="variables"):
        BinaryProgram(["a", "a"])
    program = BinaryProgram(range(2))
    with pytest.raises(qvision.ValidationError, match="samples"):
        program.objective([[0, 2]])
    with pytest.raises(qvision.ValidationError, match="samples"):
        program.objective([[0, 1, 1]])


def test_spin_sampleset_is_read_as_binary(rng):
    program, *_ = random_program(rng)
    bqm = program.to_bqm(2.0)
    z = rng.integers(0, 2, size=(5, program.num_variables))
    spins = dimod.SampleSet.from_samples_bqm((2 * z - 1, program.variables),
                                             bqm.change_vartype("SPIN", inplace=False))
    result = qvision.Result.from_sampleset(spins, program)
    np.testing.assert_allclose(np.sort(result.energies), np.sort(program.energy(z, 2.0)))


def test_implied_rows_change_no_answer_and_cover_their_exclusions():
    """Clique rows implied by exclusions: only uncovered exclusions remain for MIQP models,
    feasibility ignores them, and SCIP with them finds exhaustive's optimum."""
    import qvision

    rng = np.random.default_rng(3)
    n = 7
    pairs = np.array([[0, 1], [1, 2], [0, 2], [2, 3], [4, 5], [5, 6], [4, 6]])
    cliques = np.zeros((3, n))
    cliques[0, [0, 1, 2]] = 1
    cliques[1, [4, 5, 6]] = 1
    cliques[2, [0, 6]] = 2  # not a 0/1 row: covers nothing
    q = rng.normal(size=(n, n))
    program = BinaryProgram(range(n), q, rng.normal(size=n) - 1, exclusions=pairs,
                            implied_matrix=cliques, implied_rhs=[1, 1, 2])
    assert program.exclusions_outside_implied().tolist() == [3]
    states = ((np.arange(1 << n)[:, None] >> np.arange(n)) & 1).astype(float)
    plain = BinaryProgram(range(n), q, program.linear - np.diag(q), exclusions=pairs)
    assert np.array_equal(program.is_feasible(states), plain.is_feasible(states))
    best = program.objective(states[program.is_feasible(states)]).min()
    for solver in ("exhaustive", "scip"):
        assert qvision.solve(program, solver=solver).objective == pytest.approx(best, abs=1e-9)


def test_warm_start_is_checked_and_kept():
    program = BinaryProgram(["a", "b"], np.zeros((2, 2)), [1.0, -1.0], warm_start=[0, 1])
    assert program.warm_start.tolist() == [0.0, 1.0]
    assert BinaryProgram(["a", "b"]).warm_start is None
    with pytest.raises(qvision.ValidationError, match="warm_start"):
        BinaryProgram(["a", "b"], warm_start=[0, 0.5])
    with pytest.raises(qvision.ValidationError, match="warm_start"):
        BinaryProgram(["a", "b"], warm_start=[0, 1, 1])


@pytest.mark.parametrize("upper", [True, False])
def test_a_bqm_streamed_in_small_blocks_and_tiles_has_the_direct_energies(rng, monkeypatch, upper):
    import qvision.program.penalties

    monkeypatch.setattr(qvision.program.penalties, "PENALISED_BLOCK_ENTRIES", 5)  # many row blocks
    monkeypatch.setattr(qvision.program.penalties, "BQM_COLUMN_TILE", 2)       # many column tiles
    program, q, b, g, d, pairs = random_program(rng)
    if upper:  # the families' form, kept without folding Q + Qᵀ
        folded = np.triu(q + q.T, 1)
        program = BinaryProgram(program.variables, folded, b + np.diag(q), 1.25, eq_matrix=g, eq_rhs=d,
                                exclusions=pairs)
    lam = rng.uniform(0.5, 5, size=len(program.penalty_rows))
    z = rng.integers(0, 2, size=(200, program.num_variables)).astype(float)
    _, energy = direct_energy(z, q, b, 1.25, g, d, pairs, lam[:3], lam[3:])
    bqm = program.to_bqm(lam)
    assert list(bqm.variables) == program.variables
    np.testing.assert_allclose(bqm.energies((z, program.variables)), energy, rtol=1e-10)
    quad, linear, offset = program.penalised_form(lam)
    np.testing.assert_allclose(np.einsum("mi,ij,mj->m", z, quad.toarray(), z) + z @ linear + offset,
                               energy, rtol=1e-10)


def test_couplings_fold_any_q_and_leave_the_callers_matrix_alone():
    import scipy.sparse as sp

    q = sp.csr_matrix(np.array([[1.0, 2.0, 0.0], [3.0, 0.0, 4.0], [0.0, 0.0, 5.0]]))
    program = BinaryProgram(["a", "b", "c"], q, [0.0, 0.0, 0.0])
    assert program.couplings.toarray().tolist() == [[0, 5, 0], [0, 0, 4], [0, 0, 0]]
    assert program.linear.tolist() == [1.0, 0.0, 5.0]
    upper = sp.csr_matrix((np.array([2.0, 0.0]), np.array([1, 2]), np.array([0, 2, 2, 2])), shape=(3, 3))
    before = upper.data.copy(), upper.indices.copy()
    program = BinaryProgram(["a", "b", "c"], upper, [0.0, 0.0, 0.0])
    assert program.couplings.nnz == 1 and program.couplings[0, 1] == 2.0  # the stored zero is dropped
    assert (upper.data == before[0]).all() and (upper.indices == before[1]).all()  # but not from the input
