"""ProgramBuilder: blocks stacked as the keyword constructor would hold them, every part
checked at build with the field named."""

import numpy as np
import pytest
import scipy.sparse as sp

import qvision
from qvision import ProgramBuilder, ValidationError
from qvision.program.spaces import OneHotProduct


def _random_blocks(rng, n=7):
    q = sp.random(n, n, density=0.4, random_state=rng, format="csr")
    first = (rng.random((3, n)) < 0.5).astype(float)
    second = (rng.random((2, n)) < 0.5).astype(float)
    ineq = (rng.random((2, n)) < 0.5).astype(float)
    pairs = np.array([[0, 3], [2, 5]])
    return q, rng.normal(size=n), first, second, ineq, pairs


def test_blocks_stack_into_the_program_the_keyword_form_gives():
    rng = np.random.default_rng(4)
    q, b, first, second, ineq, pairs = _random_blocks(rng)
    built = (ProgramBuilder(range(7)).objective(q, b, 1.5)
             .equal(first, 1, names="a").equal(second, [2, 0])
             .at_most(ineq, [1, 2], names=["i", "j"]).exclude(pairs)
             .hints(energy_resolution=0.1).build())
    direct = qvision.BinaryProgram(
        range(7), q, b, 1.5, eq_matrix=np.vstack([first, second]), eq_rhs=[1, 1, 1, 2, 0],
        eq_names=["a[0]", "a[1]", "a[2]", "eq3", "eq4"], ineq_matrix=ineq, ineq_rhs=[1, 2],
        ineq_names=["i", "j"], exclusions=pairs, energy_resolution=0.1)
    assert built.constraint_names == direct.constraint_names
    z = rng.integers(0, 2, size=(50, 7))
    np.testing.assert_allclose(built.objective(z), direct.objective(z))
    np.testing.assert_allclose(built.violations(z), direct.violations(z))
    np.testing.assert_allclose(built.energy(z, 2.0), direct.energy(z, 2.0))
    assert built.energy_resolution == 0.1


def test_a_built_program_solves_to_the_brute_force_optimum():
    rng = np.random.default_rng(9)
    n = 8
    linear = rng.normal(size=n)
    rows = sp.csr_matrix((np.ones(n), (np.arange(n) // 4, np.arange(n))), shape=(2, n))
    program = (ProgramBuilder(range(n)).objective(linear=linear).equal(rows, 1, names="pick")
               .enumerable(OneHotProduct(np.array([0, 4, 8]))).build())
    best = min(linear[:4]) + min(linear[4:])
    assert qvision.solve(program, solver="exhaustive").objective == pytest.approx(best)


@pytest.mark.parametrize("step, field", [
    (lambda b: b.equal(np.ones((1, 3)), 1), "eq rows"),
    (lambda b: b.equal(np.ones((2, 4)), [1, 1, 1]), "eq_rhs"),
    (lambda b: b.equal(np.ones((2, 4)), 1, names=["only one"]), "eq names"),
    (lambda b: b.exclude([[0, 9]]), "exclusions"),
    (lambda b: b.hints(feasible_pont=[0, 0, 0, 0]), "hints"),
    (lambda b: b.hints(feasible_point=[0, 2, 0, 0]), "feasible_point"),
    (lambda b: b.equal(np.ones((1, 4)), 1, names="r").equal(np.ones((1, 4)), 1, names=["r[0]"]),
     "constraint names"),
])
def test_a_bad_block_names_its_field(step, field):
    with pytest.raises(ValidationError) as error:
        step(ProgramBuilder(range(4)).objective(linear=np.zeros(4))).build()
    assert field in str(error.value)
