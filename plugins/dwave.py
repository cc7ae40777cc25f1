"""``dwave``: a D-Wave annealer through minor embedding — real, or emulated here.

With a configured token the sampler is ``DWaveSampler``. With ``emulate="pegasus"`` or
``"zephyr"`` it is a :class:`dimod.StructureComposite` over that topology (sized like a
current QPU unless told otherwise) with a simulated-annealing child. Both run the same
path: a minorminer embedding (found once per problem structure and cached), a
``FixedEmbeddingComposite`` with chain strength, unembedding with majority vote, and the
chain statistics reported in ``info``.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

import numpy as np

from qvision.errors import (
    EmbeddingError,
    QvisionError,
    SolverUnavailableError,
    ValidationError,
)
from qvision.files import write_text_atomic
from qvision.interrupt import deferred_interrupt
from qvision.params import Bool, Choice, Float, Int, OneOf, Seq, Typed
from qvision.plugins_api.budget import (
    BudgetError,
    ProblemSize,
    check_annealing_size,
    magnitude,
)
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.solver import Solver

# Advantage systems are Pegasus P16; Advantage2 systems are Zephyr Z12 (t = 4).
DEFAULT_TOPOLOGY_SIZE = {"pegasus": 16, "zephyr": 12}

_memory_cache: dict[str, list[list]] = {}


def _topology_graph(kind: str, size: int):
    try:
        import dwave.graphs as graphs
    except ImportError:  # older Ocean releases ship the same generators in dwave_networkx
        import dwave_networkx as graphs
    if kind == "pegasus":
        return graphs.pegasus_graph(size)
    return graphs.zephyr_graph(size)


def configured_token() -> str | None:
    """A D-Wave API token from ``DWAVE_API_TOKEN`` or the dwave-cloud-client config."""
    token = os.environ.get("DWAVE_API_TOKEN")
    if token:
        return token
    try:
        from dwave.cloud.config import load_config

        return load_config().get("token")
    except Exception:  # noqa: BLE001 - a missing or malformed config means no token
        return None


def cache_dir() -> Path:
    """Where embeddings are stored between runs (``QVISION_CACHE_DIR`` overrides)."""
    root = os.environ.get("QVISION_CACHE_DIR") or Path.home() / ".cache" / "qvision"
    return Path(root) / "embeddings"


def structure_key(bqm, variables: list, target: str) -> str:
    """Digest of the BQM's interaction graph (in program variable order) and the target."""
    index = {v: i for i, v in enumerate(variables)}
    edges = np.array(sorted(tuple(sorted((index[u], index[v]))) for u, v in bqm.quadratic),
                     dtype=np.int64).reshape(-1, 2)
    digest = hashlib.sha256(f"{len(variables)}|{target}|".encode() + edges.tobytes())
    return digest.hexdigest()[:32]


def _chains_to_embedding(chains, variables: list) -> dict:
    if isinstance(chains, dict):
        missing = [v for v in variables if v not in chains]
        if missing:
            raise ValidationError("embedding", f"has no chain for variables {missing[:3]}",
                                  "give one chain of qubits for every program variable")
        return {v: list(chains[v]) for v in variables}
    if len(chains) != len(variables):
        raise ValidationError("embedding", f"has {len(chains)} chains for {len(variables)} "
                              "variables", "give one chain of qubits per program variable")
    return {v: list(c) for v, c in zip(variables, chains)}


def _find_embedding(bqm, variables, target_edges, key, *, seed, timeout, use_cache):
    """Embedding from the caches, or a fresh minorminer one (then cached)."""
    import minorminer

    path = cache_dir() / f"{key}.json"
    if use_cache and key in _memory_cache:
        return _chains_to_embedding(_memory_cache[key], variables), 0.0, "memory"
    if use_cache and path.exists():
        try:
            chains = json.loads(path.read_text())
            embedding = _chains_to_embedding(chains, variables)
        except (json.JSONDecodeError, UnicodeDecodeError, ValidationError, TypeError):
            import warnings

            warnings.warn(f"the embedding cache {path} is damaged; it is ignored and replaced",
                          stacklevel=2)
        else:
            _memory_cache[key] = chains
            return embedding, 0.0, "disk"
    start = time.perf_counter()
    params = {"timeout": timeout}
    if seed is not None:
        params["random_seed"] = int(seed)
    found = minorminer.find_embedding(list(bqm.quadratic), target_edges, **params)
    elapsed = time.perf_counter() - start
    coupled = {v for edge in bqm.quadratic for v in edge}  # the only ones minorminer sees
    if any(v not in found for v in coupled):
        raise EmbeddingError(
            f"minorminer found no embedding of {len(variables)} variables with "
            f"{len(bqm.quadratic)} couplings within {timeout} s; raise embedding_timeout, "
            "choose a larger topology_size, or shrink the problem")
    # Variables without couplings still need a qubit: give each an unused one.
    used = {q for chain in found.values() for q in chain}
    free = iter(sorted({q for e in target_edges for q in e} - used))
    try:
        chains = [list(found[v]) if v in found else [next(free)] for v in variables]
    except StopIteration:
        raise EmbeddingError(f"the {len(variables) - len(found)} uncoupled variables find no free "
                             "qubit left beside the embedding; choose a larger topology_size") from None
    if use_cache:
        _memory_cache[key] = chains
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(path, json.dumps(chains))
        except OSError:
            pass  # an unwritable cache only costs a later re-embedding
    return _chains_to_embedding(chains, variables), elapsed, "none"


def _polished(bqm, sampleset):
    """Every unembedded sample walked downhill on the logical BQM (same order and counts).

    Single-spin dynamics on the physical graph freeze a chain long before the logical
    problem settles (a logical flip must cross a chain break, about twice the chain
    strength), so the emulator's majority-voted samples sit on slopes of the logical
    energy; a quench on the logical BQM is the post-processing D-Wave recommends for QPU
    samples too. Measured on balanced k-means at 20 and 30 points: 0 % feasible reads
    before, 3-7 % after, with the optimum among them.
    """
    import dimod
    from dwave.samplers import SteepestDescentSolver

    descended = SteepestDescentSolver().sample(bqm, initial_states=sampleset)
    record = sampleset.record
    return dimod.SampleSet.from_samples(
        (descended.record.sample, list(descended.variables)), dimod.BINARY,
        energy=descended.record.energy, num_occurrences=record.num_occurrences,
        chain_break_fraction=record.chain_break_fraction, info=dict(sampleset.info))


CHAIN_BREAK_METHODS = ("majority_vote", "discard", "weighted_random", "minimize_energy")
# Share of all variable pairs coupled above which 'auto' embeds as a clique: minorminer's
# heuristic slows down and fails on dense problems. (measured: docs/guide/defaults.md)
CLIQUE_DENSITY = 0.3


def coupling_density(variables: int, couplings: int) -> float:
    """Couplings as a share of all ``n(n−1)/2`` pairs."""
    pairs = variables * (variables - 1) // 2
    return couplings / pairs if pairs else 0.0


def largest_clique(graph) -> int:
    """The largest clique busclique embeds in ``graph`` (cached per topology by busclique)."""
    import minorminer.busclique as busclique

    return len(busclique.busgraph_cache(graph).largest_clique())


def _clique_embedding(variables: list, graph, target: str) -> dict:
    """busclique's clique embedding of ``variables``, or an EmbeddingError with the size that fits."""
    import minorminer.busclique as busclique

    chains = busclique.find_clique_embedding(list(variables), graph)
    if len(chains) < len(variables):
        raise EmbeddingError(
            f"{len(variables)} variables exceed the largest clique of {target}, "
            f"{largest_clique(graph)} variables; shrink the problem, choose a larger "
            "topology_size, or use embedding_method='minorminer' for a sparse problem")
    return {v: list(chains[v]) for v in variables}


def _chain_break_method(name: str, bqm, chains: dict):
    """dwave.embedding's chain-break function (or callable object) of that name."""
    from dwave.embedding import chain_breaks

    if name == "minimize_energy":
        chosen = chain_breaks.MinimizeEnergy(bqm, chains)

        def minimize_energy(samples, chain_list):  # a function: dwave-system reads its __name__
            return chosen(samples, chain_list)

        return minimize_energy
    return getattr(chain_breaks, name)


def emulator_beta_range(bqm) -> list[float]:
    """dwave-samplers' ``[hot, cold]`` rule on the logical BQM, for the embedded anneal.

    It spends the sweeps where the logical problem is resolved rather than where nothing
    moves; on the answers it is about neutral. Balanced k-means, 45 points, clique embedding
    on pegasus(16), gap to the best known after polishing: seeds 0-2 (where it was tried)
    5.7 / 3.4 / 8.9 % against 6.7 / 3.4 / 14.7 % with the embedded BQM's own range; seeds
    3-7 mean 29 % (worst 85 %) against 28 % (worst 94 %). Chain-break fractions do not change.
    """
    from dwave.samplers.sa.sampler import default_beta_range

    hot, cold = (float(b) for b in default_beta_range(bqm))
    return [hot, max(hot, cold)]


def qpu_sampler():
    """The QPU's sampler (``DWaveSampler()``); tests put ``MockDWaveSampler`` here."""
    from dwave.system import DWaveSampler

    return DWaveSampler()


class DWaveSolver(Solver):
    """Quantum annealing of the penalised BQM through minor embedding.

    Both knobs that decide how the embedded anneal behaves are read off the logical BQM, for
    the emulator and the QPU alike, and reported in ``info``:

    - the chain strength is dwave-system's uniform torque compensation of the logical BQM
      (``chain_strength``);
    - the emulator's schedule (``beta_range``) is dwave-samplers' rule applied to the
      logical BQM, not the embedded one. The embedded BQM's rule puts the hot end where a
      whole chain bond is accepted half the time and the cold end where a sliver of a split
      linear bias is, so most sweeps run where only chains move or nothing does (45-point
      k-means: β from 1.9e-4 to 3.3 embedded, from 2.9e-4 to 0.26 logical). A QPU runs its
      own schedule (``annealing_time``); ``beta_range`` is refused there.

    The emulator anneals the embedded (physical) BQM, chains included, so chain breaks and
    their cost are measured rather than assumed away. Samples are unembedded by
    ``chain_break_method`` (majority vote by default), with the chain-break rates in
    ``info``, and by default polished on the logical BQM (see :func:`_polished`).
    """

    name = "dwave"
    consumes = "bqm"
    summary = "D-Wave QPU (token) or emulated Pegasus/Zephyr QPU through minor embedding"
    required_modules = ("dwave.system", "minorminer")
    extra = "dwave"

    sample_count_parameter = "num_reads"
    parameters = {
        "num_reads": Int(100, low=1, doc="anneals"),
        "annealing_time": Float(None, low=0, low_open=True,
                                doc="microseconds per anneal on a QPU (the emulator records it)"),
        "chain_strength": OneOf("uniform_torque_compensation",
                                Choice("uniform_torque_compensation", ("uniform_torque_compensation",)),
                                Float(low=0, low_open=True),
                                doc="chain coupling, or dwave-system's uniform torque compensation"),
        "embedding": Typed((dict, list, tuple), None,
                           rule="a mapping of variable to qubits, or one chain per variable",
                           doc="a fixed embedding instead of minorminer's"),
        "emulate": Choice(None, ("pegasus", "zephyr"), optional=True,
                          doc="run on an emulated QPU of that topology instead of a real one"),
        "topology_size": Int(None, low=1, high=32,
                             doc="Pegasus m / Zephyr m of the emulated graph (16 / 12 by default)"),
        "num_sweeps": Int(1000, low=1, doc="sweeps of the emulator's simulated-annealing child"),
        "beta_range": Seq(Float(low=0, low_open=True), length=2, optional=True, increasing=True,
                          doc="the emulator's [hot, cold] inverse temperatures (default: the "
                          "logical BQM's, see DWaveSolver)"),
        "embedding_timeout": Float(60.0, low=0, low_open=True, doc="seconds minorminer may search"),
        "embedding_method": Choice("auto", ("auto", "minorminer", "clique"),
                                   doc="minorminer's heuristic, busclique's clique embedding (dense "
                                   "problems), or 'auto': clique when couplings fill 0.3 or more "
                                   "of all pairs"),
        "cache_embeddings": Bool(True, doc="reuse embeddings per problem structure"),
        "seed": Int(None, low=0, high=2**31 - 1, doc="seeds minorminer and the emulator"),
        "polish": Bool(True, doc="steepest descent on the logical BQM after unembedding"),
        "chain_break_method": Choice("majority_vote", CHAIN_BREAK_METHODS,
                                     doc="how a broken chain is read (dwave.embedding.chain_breaks): "
                                     "majority vote, discard the sample, a weighted random qubit, or "
                                     "the value of lower logical energy"),
    }

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        if params["emulate"] is None:
            return  # a QPU's size is known once it answers; minorminer then says what fits
        kind = params["emulate"]
        m = params["topology_size"] or DEFAULT_TOPOLOGY_SIZE[kind]
        qubits = 24 * m * (m - 1) if kind == "pegasus" else 16 * m * (2 * m + 1)
        if size.variables > qubits:
            raise BudgetError(
                f"dwave: {magnitude(size.variables)} logical variables cannot embed in a "
                f"{kind}({m}) of {magnitude(qubits)} qubits; shrink the problem or use neal")
        dense = coupling_density(size.variables, size.couplings) >= CLIQUE_DENSITY
        if params["embedding"] is None and (params["embedding_method"] == "clique" or
                                            (params["embedding_method"] == "auto" and dense)):
            fits = largest_clique(_topology_graph(kind, m))
            if size.variables > fits:
                raise BudgetError(
                    f"dwave: {magnitude(size.variables)} densely coupled variables exceed the largest "
                    f"clique of {kind}({m}), {fits} variables; shrink the problem, raise topology_size "
                    "(Pegasus up to 32, Zephyr up to 32), or use neal")
        # The emulator anneals the physical graph: at least as long as the logical one.
        check_annealing_size(cls.name, size, params["num_reads"], params["num_sweeps"], 1800.0)

    def run(self, bqm, *, num_reads: int, annealing_time: float | None, chain_strength,
            embedding, emulate: str | None, topology_size: int | None, num_sweeps: int,
            embedding_timeout: float, cache_embeddings: bool, seed: int | None, polish: bool,
            chain_break_method: str, embedding_method: str, beta_range: list[float] | None):
        """Sample the BQM on a QPU or its emulation; chain statistics go into the info."""
        from dwave.system import FixedEmbeddingComposite

        if emulate is None and beta_range is not None:
            raise ValidationError("beta_range", "is the emulator's schedule; a QPU anneals on its own",
                                  "drop beta_range, or set annealing_time for a QPU")
        variables = list(bqm.variables)
        child, target, child_params = self._child(emulate, topology_size, num_sweeps, seed,
                                                  annealing_time)
        if emulate is not None:
            beta_range = list(beta_range or emulator_beta_range(bqm))
            child_params["beta_range"] = beta_range
        chains, embedding_time, cached, method = self._embedding(
            bqm, variables, child, emulate, topology_size, target, embedding, embedding_method,
            seed=seed, timeout=embedding_timeout, use_cache=cache_embeddings)
        strength = self._chain_strength(chain_strength)
        sampler = FixedEmbeddingComposite(child, chains)
        with deferred_interrupt() as interrupted:  # the emulator's reads end on Ctrl-C
            if emulate is not None:
                child_params["interrupt_function"] = interrupted
            sampleset = sampler.sample(bqm, num_reads=num_reads, chain_strength=strength,
                                       return_embedding=True, chain_break_fraction=True,
                                       chain_break_method=_chain_break_method(chain_break_method, bqm, chains),
                                       **child_params)
        if not len(sampleset):
            raise QvisionError(f"dwave: every one of the {num_reads} reads broke a chain and "
                               "chain_break_method='discard' kept none; raise chain_strength or "
                               "num_reads, or use chain_break_method='majority_vote'")
        lengths = np.array([len(c) for c in chains.values()])
        context = sampleset.info.pop("embedding_context", {})  # info keeps it in variable order
        breaks = sampleset.record.chain_break_fraction
        raw_lowest = float(sampleset.record.energy.min())
        if polish:
            sampleset = _polished(bqm, sampleset)
        sampleset.info.update({
            "status": "sampled",
            "target": target,
            "emulated": emulate is not None,
            "logical_variables": len(chains),
            "physical_qubits": int(lengths.sum()),
            "max_chain_length": int(lengths.max()),
            "mean_chain_length": float(lengths.mean()),
            "chain_break_fraction": float(np.average(breaks, weights=sampleset.record.num_occurrences)),
            "chain_strength": float(np.nan if context.get("chain_strength") is None
                                    else context["chain_strength"]),  # None: no chain to hold
            "embedding_time": embedding_time,
            "embedding_method": method,
            "embedding_cached": cached,
            "annealing_time": annealing_time,
            "beta_range": beta_range,  # None on a QPU, which refuses one
            "embedding": [chains[v] for v in variables],
            "polished": polish,
            "chain_break_method": chain_break_method,
            "reads_kept": int(sampleset.record.num_occurrences.sum()),
            "unembedded_lowest_energy": raw_lowest,
        })
        if emulate is None and "timing" in sampleset.info:
            sampleset.info["qpu_timing"] = dict(sampleset.info.pop("timing"))
        return sampleset

    def _embedding(self, bqm, variables: list, child, emulate, topology_size, target, embedding,
                   embedding_method: str, *, seed, timeout: float, use_cache: bool):
        """``(chains, seconds, cache state, method)``: the given embedding, a clique
        embedding (dense BQMs, busclique) or minorminer's (the rest), cached by structure."""
        method = embedding_method
        if method == "auto":
            method = ("clique" if coupling_density(len(variables), bqm.num_interactions) >= CLIQUE_DENSITY
                      and len(variables) > 2 else "minorminer")
        if embedding is not None:
            chains, embedding_time, cached, method = _chains_to_embedding(embedding, variables), 0.0, "given", "given"
        elif method == "clique":
            start = time.perf_counter()
            chains = _clique_embedding(variables, self._graph(child, emulate, topology_size), target)
            embedding_time, cached = time.perf_counter() - start, "busclique"
        else:
            key = structure_key(bqm, variables, target)
            chains, embedding_time, cached = _find_embedding(
                bqm, variables, list(child.edgelist), key, seed=seed,
                timeout=timeout, use_cache=use_cache)
        return chains, embedding_time, cached, method

    @staticmethod
    def _graph(child, emulate, topology_size):
        """The target graph with its topology attributes, which busclique reads."""
        if emulate is not None:
            return _topology_graph(emulate, int(topology_size or DEFAULT_TOPOLOGY_SIZE[emulate]))
        return child.to_networkx_graph()

    @staticmethod
    def _chain_strength(chain_strength):
        if chain_strength == "uniform_torque_compensation":
            from dwave.embedding.chain_strength import uniform_torque_compensation

            return uniform_torque_compensation
        return chain_strength

    @staticmethod
    def _child(emulate, topology_size, num_sweeps, seed, annealing_time):
        """The structured sampler to embed into, its description and its parameters."""
        import dimod

        if emulate is not None:
            from dwave.samplers import SimulatedAnnealingSampler

            kind = emulate
            size = int(topology_size or DEFAULT_TOPOLOGY_SIZE.get(kind, 0))
            graph = _topology_graph(kind, size)
            child = dimod.StructureComposite(SimulatedAnnealingSampler(), list(graph.nodes),
                                             list(graph.edges))
            return child, f"{kind}({size}) emulated", {"num_sweeps": num_sweeps, "seed": seed}
        if configured_token() is None:
            raise SolverUnavailableError(
                "dwave: no D-Wave API token is configured. Run `dwave config create` or set "
                "DWAVE_API_TOKEN to use a QPU, or pass emulate='pegasus' (or 'zephyr') to run "
                "the same embedding path on an emulated QPU here.")
        try:
            child = qpu_sampler()
        except Exception as error:  # noqa: BLE001 - cloud-client errors vary by version
            raise SolverUnavailableError(
                f"dwave: the QPU could not be reached ({type(error).__name__}: {error}); check "
                "the network, the token and the solver name, or pass emulate='pegasus'") from None
        params = {} if annealing_time is None else {"annealing_time": annealing_time}
        solver = getattr(child, "solver", None)  # the cloud client's; a mock has none
        name = getattr(solver, "name", None) or child.properties.get("chip_id", "QPU")
        return child, str(name), params


@hookimpl
def register_solvers(register):
    register(DWaveSolver)
