"""qvision.program.chain: dynamic programming checked against enumerating every path, and the
compiled program against the chain's own costs; the viterbi solver on any chain problem."""

import itertools

import numpy as np
import pytest

import qvision
from qvision.program.chain import Chain


def _random_chain(rng, steps=5, forbid=0.2):
    counts = rng.integers(1, 4, size=steps)
    unary = [rng.normal(size=k) for k in counts]
    blocks = []
    for a, b in zip(counts, counts[1:]):
        m = rng.exponential(size=(a, b))
        m[rng.random((a, b)) < forbid] = np.inf
        m[0, 0] = rng.exponential()  # one allowed path through the first candidates
        blocks.append(m)
    return Chain.from_blocks(unary, blocks)


def _all_paths(chain):
    paths = np.array(list(itertools.product(*[range(k) for k in chain.counts])))
    return paths, chain.cost(paths)


@pytest.mark.parametrize("seed", range(8))
def test_dynamic_programming_agrees_with_every_path(seed):
    chain = _random_chain(np.random.default_rng(seed))
    paths, costs = _all_paths(chain)
    finite = np.isfinite(costs)
    choice, cost = chain.viterbi()
    assert cost == pytest.approx(costs.min()) and chain.cost(choice)[0] == pytest.approx(cost)
    ranked, ranked_costs = chain.best_paths(6)
    np.testing.assert_allclose(ranked_costs, np.sort(costs[finite])[:6])
    np.testing.assert_allclose(chain.cost(ranked), ranked_costs)
    for temperature in (1.0, 0.3):
        weights = np.exp(-costs[finite] / temperature)
        assert chain.log_partition(temperature) == pytest.approx(np.log(weights.sum()))
        marginals, log_z = chain.marginals(temperature)
        for t, gamma in enumerate(marginals):
            by_candidate = np.bincount(paths[finite, t], weights=weights, minlength=chain.counts[t])
            np.testing.assert_allclose(gamma, by_candidate / weights.sum(), atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_the_program_scores_paths_as_the_chain_and_forbids_what_it_forbids(seed):
    chain = _random_chain(np.random.default_rng(10 + seed))
    program = chain.program()
    paths, costs = _all_paths(chain)
    z = chain.encode(paths)
    feasible = program.is_feasible(z)
    np.testing.assert_array_equal(feasible, np.isfinite(costs))
    np.testing.assert_allclose(program.objective(z[feasible]), costs[feasible])
    assert program.feasible_space.count() == feasible.sum()
    np.testing.assert_array_equal(chain.decode(z[0]), paths[0])
    assert program.is_feasible(program.feasible_point)[0]
    solution = qvision.solve(program, solver="exhaustive")
    assert solution.objective == pytest.approx(chain.viterbi()[1])


class _ToyChainProblem(qvision.Problem):
    kind = "toy-chain"

    def __init__(self, chain):
        self._chain = chain

    def chain(self):
        return self._chain

    def compile(self):
        return self._chain.program()

    def decode(self, sample):
        return self._chain.decode(sample)

    def to_dict(self):
        return {}

    @classmethod
    def from_dict(cls, data):
        raise NotImplementedError


def test_the_viterbi_solver_takes_any_chain_problem_and_gives_its_exact_posterior():
    chain = _random_chain(np.random.default_rng(3), steps=4, forbid=0.0)
    problem = _ToyChainProblem(chain)
    fast = qvision.solve(problem, solver="viterbi", paths=3)
    assert fast.best.tolist() == chain.viterbi()[0].tolist()
    np.testing.assert_allclose(fast.result.info["path_costs"], chain.best_paths(3)[1])
    z = fast.result.partition.log_partition(1.0)
    assert z == pytest.approx(chain.log_partition(1.0))
    with pytest.raises(qvision.UnsupportedProblemError, match="chain-structured"):
        qvision.solve(qvision.BinaryProgram(["a"], linear=[1.0]), solver="viterbi")


@pytest.mark.parametrize("blocks, field", [
    (([[0.0], [np.nan]], [[[1.0]]]), "unary"),
    (([[0.0], [1.0]], [[[1.0, 2.0]]]), "transitions"),
    (([[0.0], [1.0]], [[[-np.inf]]]), "pair_cost"),
    (([[0.0], []], [np.zeros((1, 0))]), "offsets"),
])
def test_bad_chains_name_their_field(blocks, field):
    with pytest.raises(qvision.ValidationError, match=field):
        Chain.from_blocks(*blocks)


def test_a_chain_that_forbids_every_path_says_so():
    chain = Chain.from_blocks([[0.0], [0.0]], [[[np.inf]]])
    with pytest.raises(qvision.ValidationError, match="forbids every path"):
        chain.viterbi()


@pytest.mark.parametrize("counts", [[3, 3, 3, 3], [2, 5, 1, 4], [6], [1, 1], [4] * 7])
def test_consecutive_pairs_list_every_transition_block_by_block(counts):
    from qvision.program.chain import consecutive_pairs

    offsets = np.concatenate([[0], np.cumsum(counts)])
    expected = [(offsets[t] + i, offsets[t + 1] + j) for t in range(len(counts) - 1)
                for i in range(counts[t]) for j in range(counts[t + 1])]
    a, b = consecutive_pairs(counts)
    assert list(zip(a.tolist(), b.tolist())) == expected


def test_many_chains_decode_in_one_batch_as_each_alone():
    from qvision.program.chain import viterbi_many

    rng = np.random.default_rng(21)
    chains = [_random_chain(rng, steps=int(rng.integers(1, 9)), forbid=0.3) for _ in range(60)]
    choices, costs = viterbi_many(chains)
    assert choices.shape == (60, max(c.num_steps for c in chains))
    for chain, row, cost in zip(chains, choices, costs):
        paths, every = _all_paths(chain)
        assert cost == pytest.approx(every.min())  # against every path, not the solver's own Viterbi
        assert row[:chain.num_steps].tolist() == chain.best_paths(1)[0][0].tolist()
        assert (row[chain.num_steps:] == -1).all()
        assert chain.cost(row[:chain.num_steps])[0] == pytest.approx(cost, rel=1e-12)


def test_a_batch_names_the_chain_that_forbids_every_path():
    from qvision.program.chain import viterbi_many

    good = Chain.from_blocks([[0.0], [0.0]], [[[1.0]]])
    bad = Chain.from_blocks([[0.0], [0.0]], [[[np.inf]]])
    with pytest.raises(qvision.ValidationError, match="chain 1 forbids every path"):
        viterbi_many([good, bad, good])
    assert viterbi_many([])[0].shape == (0, 0)


class _LabelledToyChainProblem(_ToyChainProblem):
    def variable_labels(self):
        return list(range(self._chain.offsets[-1]))


def test_a_viterbi_solve_builds_no_program_until_something_reads_it():
    from qvision.solving.deferred import DeferredProgram

    chain = _random_chain(np.random.default_rng(5), steps=6, forbid=0.3)
    unlabelled = qvision.solve(_ToyChainProblem(chain), solver="viterbi")
    assert unlabelled.program.compiled  # the Result's labels needed it: nothing else to read them from
    problem = _LabelledToyChainProblem(chain)
    solution = qvision.solve(problem, solver="viterbi", paths=4)
    program = solution.program
    assert isinstance(program, DeferredProgram) and not program.compiled
    assert solution.result.info["compile_time"] == 0.0
    # what the solver reported without the program, checked against the compiled program
    z = solution.result.samples
    np.testing.assert_allclose(solution.result.objectives, program.objective(z), rtol=1e-12)
    assert program.compiled and program.is_feasible(z).all()
    assert solution.result.variables == program.variables == list(range(chain.offsets[-1]))
    posterior = qvision.solve(problem, solver="viterbi", paths=4, post="boltzmann").posterior
    assert posterior.exact and posterior.probabilities.sum() <= 1.0


def test_a_deferred_program_compiles_once_and_travels_compiled():
    import pickle

    from qvision.solving.deferred import DeferredProgram

    calls = []

    def build():
        calls.append(1)
        return qvision.BinaryProgram(["a", "b"], linear=[1.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1])

    program = DeferredProgram(build, ["a", "b"])
    assert "compiled when first read" in repr(program) and not calls
    copy = pickle.loads(pickle.dumps(program))
    assert len(calls) == 1 and copy.compiled and copy.is_feasible([[0, 1]]).tolist() == [True]
    assert program.num_variables == 2 and len(calls) == 1 and program.compile_time >= 0
    with pytest.raises(AttributeError, match="no_such"):
        program.no_such
    with pytest.raises(qvision.PluginError, match="variable_labels"):
        DeferredProgram(build, ["x", "y"]).linear
    with pytest.raises(qvision.PluginError, match="not a BinaryProgram"):
        DeferredProgram(lambda: {"linear": [1.0]}).linear
