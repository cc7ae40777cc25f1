"""The exhaustive solver's streaming pass: the k lowest states kept across many chunks and
log Z accumulated chunk by chunk, against every state evaluated directly."""

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.special import logsumexp

import qvision
from qvision.program import BinaryProgram


@pytest.mark.parametrize("seed, degenerate", [(0, False), (1, False), (2, True)])
def test_lowest_states_and_log_z_over_many_chunks_equal_a_direct_enumeration(seed, degenerate):
    rng = np.random.default_rng(seed)
    n = 12
    q = np.triu(rng.integers(-2, 3, size=(n, n)) if degenerate else rng.normal(size=(n, n)), 1).astype(float)
    h = rng.integers(-2, 3, size=n).astype(float) if degenerate else rng.normal(size=n)
    program = BinaryProgram(list(range(n)), sp.csr_matrix(q), h, 0.5)
    states = np.array(list(itertools.product((0, 1), repeat=n)), dtype=float)
    energies = np.einsum("ij,jk,ik->i", states, q, states) + states @ h + 0.5
    solution = qvision.solve(program, solver="exhaustive", num_samples=25, chunk_size=64, temperature=0.7)
    got = solution.result.energies
    assert np.allclose(got, np.sort(energies)[:25], atol=1e-9)  # ties: the same energies
    assert np.allclose(np.einsum("ij,jk,ik->i", solution.result.samples, q, solution.result.samples)
                       + solution.result.samples @ h + 0.5, got, atol=1e-9)
    assert solution.result.info["log_partition"] == pytest.approx(logsumexp(-energies / 0.7), abs=1e-9)


def test_without_log_z_in_the_pass_the_same_states_come_back_and_log_z_on_demand():
    rng = np.random.default_rng(12)
    n = 14
    program = qvision.BinaryProgram(range(n), np.triu(rng.normal(size=(n, n)), 1), rng.normal(size=n),
                                    eq_matrix=[[1] * 7 + [0] * 7], eq_rhs=[3])
    with_z = qvision.solve(program, "exhaustive", num_samples=8)
    without = qvision.solve(program, "exhaustive", num_samples=8, log_partition=False)
    np.testing.assert_array_equal(without.result.samples, with_z.result.samples)
    np.testing.assert_array_equal(without.result.energies, with_z.result.energies)
    assert "log_partition" not in without.result.info
    # what a posterior asks the enumeration for: one more pass, against every feasible state
    z = np.array(list(itertools.product([0, 1], repeat=n)))
    objective = program.objective(z)[program.is_feasible(z)]
    assert without.result.partition.log_partition(1.0) == pytest.approx(logsumexp(-objective), abs=1e-9)
    assert with_z.result.info["log_partition"] == pytest.approx(logsumexp(-objective), abs=1e-9)


@pytest.mark.parametrize("integer", [True, False])
def test_walking_hundreds_of_chunks_keeps_every_energy_exact(integer):
    """256 chunks of 64 states, each chunk's cross terms updated from the previous one's
    (and recomputed every WALK_RESET chunks): the lowest 300 states, more than a chunk holds,
    against every state evaluated directly."""
    rng = np.random.default_rng(21)
    n = 14
    q = np.triu(rng.integers(-3, 4, (n, n)) if integer else rng.normal(size=(n, n)), 1).astype(float)
    h = (rng.integers(-3, 4, n) if integer else rng.normal(size=n)).astype(float)
    program = BinaryProgram(range(n), q, h, 0.5)
    result = qvision.solve(program, "exhaustive", num_samples=300, chunk_size=64).result
    z = np.array(list(itertools.product([0, 1], repeat=n)))
    direct = np.sort(program.objective(z))[:300]
    np.testing.assert_allclose(result.energies, direct, rtol=0, atol=0 if integer else 1e-12)
    np.testing.assert_allclose(program.objective(result.samples), result.energies, rtol=0, atol=1e-12)
    assert result.info["log_partition"] == pytest.approx(logsumexp(-program.objective(z)), abs=1e-9)
