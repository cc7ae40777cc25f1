"""``exhaustive``: exact search over the feasible set, or over all 2**n states."""

from __future__ import annotations

import math

import numpy as np

from qvision.errors import StateBudgetError
from qvision.lazy import lazy_module
from qvision.params import Bool, Float, Int
from qvision.plugins_api.budget import ProblemSize, magnitude
from qvision.plugins_api.hookspecs import hookimpl
from qvision.plugins_api.result import Result
from qvision.plugins_api.solver import Solver
from qvision.program import BinaryProgram

special = lazy_module("scipy.special")
sp = lazy_module("scipy.sparse")


class _Lowest:
    """The ``k`` lowest-energy keys (state rows, or state indices) seen so far across chunks."""

    def __init__(self, k: int):
        self.k = k
        self.keys = None
        self.energies = np.empty(0)

    def offer(self, keys: np.ndarray, energies: np.ndarray) -> None:
        if self.keys is not None and len(self.energies) == self.k:
            # Only states at or below the k-th best so far can enter: most chunks offer few.
            keep = energies <= self.energies.max()
            if not keep.any():
                return
            keys, energies = keys[keep], energies[keep]
        if self.keys is not None:
            keys = np.concatenate([self.keys, keys])
            energies = np.concatenate([self.energies, energies])
        if len(energies) > self.k:
            keep = np.argpartition(energies, self.k - 1)[: self.k]
            keys, energies = keys[keep], energies[keep]
        self.keys, self.energies = keys, energies

    def sorted(self):
        order = np.argsort(self.energies, kind="stable")
        return self.keys[order], self.energies[order]


def _log_sum_exp(values: np.ndarray, scale: float) -> float:
    """``log Σ exp(scale · values)`` of a finite, non-empty array: scipy's ``logsumexp``
    without its checks and copies, which were half of an enumeration's time."""
    top = float(values.min() if scale < 0 else values.max())  # where scale · values peaks
    x = values - top
    x *= scale
    np.exp(x, out=x)
    return scale * top + math.log(float(x.sum()))


def _bits(indices: np.ndarray, width: int) -> np.ndarray:
    """Rows of the binary expansions of ``indices`` (bit ``k`` in column ``k``)."""
    return ((indices[:, None] >> np.arange(width, dtype=np.int64)) & 1).astype(np.uint8)


def _check_states(count: int, max_states: int, what: str) -> None:
    if count > max_states:
        raise StateBudgetError(
            f"exhaustive search would visit {magnitude(count)} {what}, more than "
            f"max_states={magnitude(max_states)}; pass a larger max_states if you can wait, or "
            "use a sampler (neal) or a MIQP solver (scip, gurobi)")


WALK_RESET = 64  # high states between exact recomputations of a walk's cross terms


class _SplitForm:
    """A quadratic form ``zᵀCz + bᵀz + c`` over states split into low and high bits.

    The values over all low states are computed once, and so is each high bit's coupling
    to every low state; a high state then adds its own part and its bits' columns of those
    (:meth:`walk`: from one high state to the next, only the bits that flip), instead of
    building and multiplying every state's bit row.
    """

    def __init__(self, couplings: sp.spmatrix, linear: np.ndarray, offset: float,
                 low_bits: np.ndarray):
        width = low_bits.shape[1]
        c = couplings.toarray()          # strictly upper triangular: no high-low block
        self.low_bits = low_bits
        # each high bit's couplings to every low state, once: (2**L, H), H = n − L high bits
        self.towards = low_bits @ c[:width, width:]
        self.high_couplings, self.high_linear = c[width:, width:], linear[width:]
        low = low_bits @ c[:width, :width]
        self.low_values = (np.einsum("ij,ij->i", low, low_bits) + low_bits @ linear[:width]
                           + offset)

    def _high_values(self, high_bits: np.ndarray) -> np.ndarray:
        """The high bits' own part of the form, per high state."""
        return np.einsum("ij,ij->i", high_bits @ self.high_couplings, high_bits) + high_bits @ self.high_linear

    def block(self, high_bits: np.ndarray) -> np.ndarray:
        """Values of every (low, high) pair as a ``(2**L, B)`` matrix."""
        return self.low_values[:, None] + self.towards @ high_bits.T + self._high_values(high_bits)

    def walk(self, high_bits: np.ndarray):
        """:meth:`block` for one high state after another, in index order (``high_bits``
        the rows of states 0, 1, 2, ...): from one state to the next only the bits a binary
        increment flips change, so the cross terms follow by adding and subtracting those
        bits' columns (about two, where the product reads all H), recomputed whole every
        WALK_RESET states so rounding cannot drift."""
        high = self._high_values(high_bits)
        columns = self.towards.T.copy()  # contiguous columns
        for g in range(len(high_bits)):
            if g % WALK_RESET == 0:
                cross = self.towards @ high_bits[g]
            else:
                flipped = (g & -g).bit_length() - 1  # the bit set; those below it cleared
                for bit in range(flipped):
                    cross -= columns[bit]
                cross += columns[flipped]
            values = self.low_values + cross  # a new array: consumers may keep it
            values += high[g]
            yield values


class _SplitRows:
    """Linear rows ``M z − v`` over the same split: low part once, high part per block."""

    def __init__(self, matrix: sp.spmatrix, rhs: np.ndarray, low_bits: np.ndarray):
        width = low_bits.shape[1]
        m = matrix.toarray()
        self.low = low_bits @ m[:, :width].T          # (2**L, r)
        self.high_matrix, self.rhs = m[:, width:], rhs

    def block(self, high_bits: np.ndarray) -> np.ndarray:
        """``(2**L, B, r)`` residuals."""
        return self.low[:, None, :] + (high_bits @ self.high_matrix.T - self.rhs)[None, :, :]


class _AllStates:
    """Every one of the ``2**n`` states, in blocks; state ``s`` has bit ``k`` = ``z_k``.

    Objectives, penalised energies and feasibility come from :class:`_SplitForm` and
    :class:`_SplitRows`, so no block's bit matrix is ever built: the keys are state
    indices, turned into rows only for the few states that are kept. A program without
    constraints skips the feasibility test.
    """

    def __init__(self, program: BinaryProgram, chunk_size: int, atol: float = 1e-9):
        n = program.num_variables
        self.width = min(n, max(chunk_size.bit_length() - 1, 0))
        self.num_high = n - self.width  # one chunk per high state
        self.atol = atol
        low_bits = _bits(np.arange(1 << self.width, dtype=np.int64), self.width).astype(float)
        self.low_bits = low_bits
        self.program = program
        self.objective = _SplitForm(program.couplings, program.linear, program.offset, low_bits)
        self.equalities = (_SplitRows(program.eq_matrix, program.eq_rhs, low_bits)
                           if len(program.eq_names) else None)
        self.inequalities = (_SplitRows(program.ineq_matrix, program.ineq_rhs, low_bits)
                             if len(program.ineq_names) else None)
        q = len(program.exclusions)
        # Σ z_i z_j over exclusion pairs: zero exactly when every exclusion holds.
        self.exclusions = _SplitForm(
            sp.csr_matrix((np.ones(q), (program.exclusions[:, 0], program.exclusions[:, 1])),
                          shape=(n, n)), np.zeros(n), 0.0, low_bits) if q else None
        self.constrained = any(x is not None for x in
                               (self.equalities, self.inequalities, self.exclusions))

    def energy_form(self, multipliers) -> _SplitForm:
        return _SplitForm(*self.program.penalised_form(multipliers), self.low_bits)

    def chunks(self, energy: _SplitForm | None = None):
        """``(state indices, objectives, energies or None, feasible mask or None)``, one
        chunk per high state, walked in index order."""
        high_bits = _bits(np.arange(1 << self.num_high, dtype=np.int64), self.num_high).astype(float)
        low_index = np.arange(1 << self.width, dtype=np.int64)
        energies = None if energy is None else energy.walk(high_bits)
        for g, objective in enumerate(self.objective.walk(high_bits)):
            yield (low_index + (g << self.width), objective, None if energies is None else next(energies),
                   self.feasible(high_bits[g:g + 1]))

    def feasible(self, high_bits: np.ndarray) -> np.ndarray | None:
        if not self.constrained:
            return None
        mask = np.ones((1 << self.width, len(high_bits)), dtype=bool)
        if self.equalities is not None:
            mask &= np.all(np.abs(self.equalities.block(high_bits)) <= self.atol, axis=2)
        if self.inequalities is not None:
            mask &= np.all(self.inequalities.block(high_bits) <= self.atol, axis=2)
        if self.exclusions is not None:
            mask &= self.exclusions.block(high_bits) <= 0.5
        return mask.ravel("F")

    def states(self, keys: np.ndarray) -> np.ndarray:
        return _bits(keys, self.program.num_variables)


class Enumeration:
    """One exact pass over a program: its feasible space when the problem supplies one,
    else all ``2**n`` states. Also the :class:`~qvision.plugins_api.result.PartitionFunction` of the
    Result, so ``log Z`` at another temperature is one more pass, asked for by whoever
    needs it."""

    def __init__(self, program: BinaryProgram, *, use_structure: bool, max_states: int,
                 chunk_size: int):
        self.program = program
        self.space = program.feasible_space if use_structure else None
        self.chunk_size = chunk_size
        if self.space is not None:
            self.visited, self.symmetry, what = self.space.count(), self.space.symmetry, "feasible states"
        else:
            self.visited, self.symmetry, what = 1 << program.num_variables, 1, "states (2**n)"
        _check_states(self.visited, max_states, what)
        self.all_states = None if self.space is not None else _AllStates(program, chunk_size)
        self._log_partition: dict[float, float] = {}

    @property
    def mode(self) -> str:
        return "all-states" if self.space is None else "feasible-space"

    def chunks(self, multipliers=None):
        """``(keys, objectives, energies, feasible mask)`` per chunk.

        Keys are state rows (feasible space) or state indices (all states), see
        :meth:`states`; energies are None unless ``multipliers`` are given (all states
        only); the mask is None when every state of the chunk is feasible.
        """
        if self.space is not None:
            for chunk in self.space.chunks(self.chunk_size):
                yield chunk, self.program.objective(chunk, validate=False), None, None
        else:
            form = None if multipliers is None else self.all_states.energy_form(multipliers)
            yield from self.all_states.chunks(form)

    def states(self, keys: np.ndarray) -> np.ndarray:
        """The ``(m, n)`` binary rows of keys from :meth:`chunks`."""
        return keys if self.space is not None else self.all_states.states(keys)

    def remember(self, temperature: float, log_terms: list[float]) -> float:
        log_z = float(special.logsumexp(log_terms)) + math.log(self.symmetry) if log_terms else -math.inf
        self._log_partition[float(temperature)] = log_z
        return log_z

    def log_partition(self, temperature: float, distinct: bool = False) -> float:
        """``log Σ_{z feasible} exp(−objective(z)/T)`` (one more pass at a new ``T``)."""
        temperature = float(temperature)
        if temperature not in self._log_partition:
            terms = [_log_sum_exp(objective if mask is None else objective[mask], -1.0 / temperature)
                     for _, objective, _, mask in self.chunks() if mask is None or mask.any()]
            self.remember(temperature, terms)
        log_z = self._log_partition[temperature]
        return log_z - math.log(self.symmetry) if distinct else log_z


class ExhaustiveSolver(Solver):
    """Exact solver. With a problem-supplied feasible space it visits only feasible states
    (for balanced k-means, one partition per relabelling orbit); otherwise all ``2**n``
    states in vectorised chunks. It returns the ``num_samples`` lowest-energy states and the
    exact log partition function ``log Σ_{z feasible} exp(−objective(z)/T)`` over every
    feasible assignment of the program's variables.
    """

    name = "exhaustive"
    consumes = "program"
    summary = "exact enumeration (feasible space when the problem exposes it, else 2**n states)"
    supports_multipliers = True   # they rank infeasible states in the 2**n search
    exact_partition_function = True
    sample_count_parameter = "num_samples"
    parameters = {
        "num_samples": Int(10, low=1, doc="how many lowest-energy states to return"),
        "temperature": Float(1.0, low=0, low_open=True, doc="T of the reported log partition"),
        "max_states": Int(1 << 24, low=1, doc="refuse when more states would be visited"),
        "chunk_size": Int(1 << 16, low=1, doc="states evaluated per matrix product"),
        "use_structure": Bool(True, doc="False forces the 2**n search over a feasible space"),
        "log_partition": Bool(True, doc="accumulate log Z at `temperature` during the pass (False: "
                                        "only the lowest states; a posterior still gets log Z, by one more pass)"),
    }

    @classmethod
    def check_size(cls, size: ProblemSize, params) -> None:
        if params["use_structure"] and size.feasible_states is not None:
            _check_states(size.feasible_states, params["max_states"], "feasible states")
        else:
            _check_states(1 << size.variables, params["max_states"], "states (2**n)")

    def run(self, program: BinaryProgram, *, num_samples: int, temperature: float,
            max_states: int, chunk_size: int, use_structure: bool, multipliers,
            log_partition: bool = True) -> Result:
        enumeration = Enumeration(program, use_structure=use_structure, max_states=max_states,
                                  chunk_size=chunk_size)
        penalised = enumeration.space is None and bool(program.penalty_rows)
        lowest = _Lowest(num_samples)
        # Inequality rows carry no penalty, so energy alone would rank states that break
        # them first: with any, feasible states come first, the others after them.
        split = len(program.ineq_names) > 0
        lowest_infeasible = _Lowest(num_samples)
        log_terms = []
        num_feasible = 0
        for keys, objective, energy, feasible in enumeration.chunks(
                multipliers=program.multiplier_vector(multipliers) if penalised else None):
            energy = objective if energy is None else energy
            if split and feasible is not None:
                lowest.offer(keys[feasible], energy[feasible])
                lowest_infeasible.offer(keys[~feasible], energy[~feasible])
            else:
                lowest.offer(keys, energy)
            # log Z: the exponential of every state's objective, most of a pass's time
            if feasible is None:
                num_feasible += len(keys) * enumeration.symmetry
                if log_partition:
                    log_terms.append(_log_sum_exp(objective, -1.0 / temperature))
            else:
                num_feasible += int(feasible.sum())
                if log_partition and feasible.any():
                    log_terms.append(_log_sum_exp(objective[feasible], -1.0 / temperature))
        log_z = enumeration.remember(temperature, log_terms) if log_partition else None
        keys, energies = lowest.sorted()
        if split and len(keys) < num_samples and lowest_infeasible.keys is not None:
            more, more_energies = lowest_infeasible.sorted()
            keys = np.concatenate([keys, more[: num_samples - len(keys)]])
            energies = np.concatenate([energies, more_energies[: num_samples - len(energies)]])
        samples = enumeration.states(keys)
        info = {
            "status": "optimal",
            "mode": enumeration.mode,
            "num_states_visited": enumeration.visited,
            "num_feasible": num_feasible,
            "symmetry": enumeration.symmetry,
            "temperature": temperature,
        }
        if log_z is not None:
            info.update(log_partition=log_z, log_partition_distinct=log_z - math.log(enumeration.symmetry))
        result = Result.from_samples(program, samples, energies=energies, info=info)
        result.partition = enumeration
        return result


@hookimpl
def register_solvers(register):
    register(ExhaustiveSolver)
