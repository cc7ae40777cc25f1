"""Binary models in and out: dimod BQMs and CQMs, LP, MPS, CQM, BQM and COO files.

Any binary quadratic model with linear constraints becomes a :class:`~qvision.BinaryProgram`
(:func:`from_bqm`, :func:`from_cqm`, :func:`read_program`), so every solver and the bench
take a user's own models; and every program goes out as a file another tool reads
(:func:`write_program`), with labels made valid for the format and the mapping back to the
program's labels saved beside it (``model.lp.labels.json``), so the trip is exact.

What a binary program cannot hold is refused in one line that names it: integer or real
variables, quadratic constraints (other than the exclusion ``z_i z_j = 0``), soft
constraints.

>>> import dimod
>>> cqm = dimod.ConstrainedQuadraticModel()
>>> x, y, z = dimod.Binaries("xyz")
>>> cqm.set_objective(x * y - 2 * z)
>>> _ = cqm.add_constraint(x + y + z == 2, label="two")
>>> program = from_cqm(cqm)
>>> program.variables, program.eq_names
(['x', 'y', 'z'], ['two'])
"""

from __future__ import annotations

import ast
import json
import math
import re
import tempfile
from pathlib import Path

import numpy as np

from .errors import MissingDependencyError, ValidationError
from .files import read_json, write_atomic, write_text_atomic
from .lazy import lazy_module
from .program import BinaryProgram

sp = lazy_module("scipy.sparse")

__all__ = ["from_bqm", "from_cqm", "read_program", "write_program", "is_model_file", "MODEL_FORMATS",
           "valid_names", "LABELS_SUFFIX", "READERS"]

# Formats by file suffix: what read_program reads and write_program writes.
MODEL_FORMATS = {".lp": "lp", ".mps": "mps", ".cqm": "cqm", ".bqm": "bqm", ".coo": "coo",
                 ".qubo": "coo", ".json": "json"}
LABELS_SUFFIX = ".labels.json"  # the mapping written beside an exported model
# Characters every LP and MPS reader takes in a name; a name must start with a letter or _.
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_LP_SENSE = re.compile(r"^\s*(min|max)", re.IGNORECASE | re.MULTILINE)
_EXPONENT_LIKE = re.compile(r"[eE]")  # LP readers may read "e1x" as a number; dimod.lp refuses any e


def from_bqm(bqm) -> BinaryProgram:
    """A :class:`dimod.BinaryQuadraticModel` as an unconstrained program.

    A SPIN model is converted to BINARY (``s = 2x − 1``), so the program's energies equal
    the model's and its samples are the binary ones.

    Parameters
    ----------
    bqm : dimod.BinaryQuadraticModel
        Any labels, BINARY or SPIN, finite biases.

    Examples
    --------
    >>> import dimod
    >>> bqm = dimod.BinaryQuadraticModel({"a": 1.0, "b": -1.0}, {("a", "b"): 2.0}, 0.5, "BINARY")
    >>> program = from_bqm(bqm)
    >>> program.energy([[1, 1]]).tolist(), float(bqm.energy({"a": 1, "b": 1}))
    ([2.5], 2.5)
    """
    import dimod

    if not isinstance(bqm, dimod.BinaryQuadraticModel):
        raise ValidationError("bqm", f"is a {type(bqm).__name__}",
                              "give a dimod.BinaryQuadraticModel (a CQM goes to from_cqm)")
    if bqm.vartype is dimod.SPIN:
        bqm = bqm.change_vartype(dimod.BINARY, inplace=False)
    variables = list(bqm.variables)
    linear, (rows, cols, values), offset = bqm.to_numpy_vectors(variable_order=variables)
    _check_finite("bqm", np.concatenate([linear, values, [offset]]))
    n = len(variables)
    quadratic = sp.csr_matrix((values, (rows, cols)), shape=(n, n))
    return BinaryProgram(variables, quadratic, linear, float(offset))


def _check_finite(field: str, values: np.ndarray) -> None:
    if not np.all(np.isfinite(values)):
        raise ValidationError(field, "has a coefficient that is NaN or infinite",
                              "give finite coefficients")


def _binary_variables(cqm) -> list:
    import dimod

    variables = list(cqm.variables)
    for v in variables:
        vartype = cqm.vartype(v)
        if vartype is dimod.SPIN:
            raise ValidationError("cqm", f"variable {v!r} is SPIN", "change it to BINARY "
                                  "(cqm.change_vartype('BINARY', v)); qvision programs are binary")
        if vartype is not dimod.BINARY:
            raise ValidationError("cqm", f"variable {v!r} is {vartype.name}, not binary",
                                  "qvision solves binary programs; write an integer as binary digits")
    return variables


def _quadratic_model_arrays(model, index: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """``(linear columns, linear values, quadratic (i, j) pairs, quadratic values, offset)``."""
    linear = model.linear
    columns = np.fromiter((index[v] for v in linear), dtype=np.int64, count=len(linear))
    values = np.fromiter(linear.values(), dtype=np.float64, count=len(linear))
    quad = model.quadratic
    pairs = np.array([(index[u], index[v]) for u, v in quad], dtype=np.int64).reshape(-1, 2)
    weights = np.fromiter(quad.values(), dtype=np.float64, count=len(quad))
    return columns, values, pairs, weights, float(model.offset)


def from_cqm(cqm) -> BinaryProgram:
    """A :class:`dimod.ConstrainedQuadraticModel` of binary variables as a program.

    Linear equality rows become ``G z = d``, ``<=`` and ``>=`` rows ``A z <= e`` (a ``>=``
    row negated), and a constraint that is a single product ``a z_i z_j`` with nothing else
    (``== 0`` or ``<= 0``, ``a > 0``) an exclusion. Constraint labels are kept as row names
    (as ``str``). Integer, real or spin variables, other quadratic constraints and soft
    constraints are refused, naming the variable or constraint.

    Parameters
    ----------
    cqm : dimod.ConstrainedQuadraticModel
        Binary variables only.

    Examples
    --------
    >>> import dimod
    >>> x, y, z = dimod.Binaries("xyz")
    >>> cqm = dimod.ConstrainedQuadraticModel()
    >>> cqm.set_objective(x - 2 * y + z)
    >>> _ = cqm.add_constraint(x + y + z == 1, label="one")
    >>> _ = cqm.add_constraint(x + z <= 1, label="cap")
    >>> program = from_cqm(cqm)
    >>> program.eq_names, program.ineq_names, program.objective([[0, 1, 0]]).tolist()
    (['one'], ['cap'], [-2.0])
    """
    import dimod

    if not isinstance(cqm, dimod.ConstrainedQuadraticModel):
        raise ValidationError("cqm", f"is a {type(cqm).__name__}",
                              "give a dimod.ConstrainedQuadraticModel (a BQM goes to from_bqm)")
    variables = _binary_variables(cqm)
    index = {v: k for k, v in enumerate(variables)}
    n = len(variables)
    columns, values, pairs, weights, offset = _quadratic_model_arrays(cqm.objective, index)
    _check_finite("cqm objective", np.concatenate([values, weights, [offset]]))
    linear = np.zeros(n)
    np.add.at(linear, columns, values)
    quadratic = sp.csr_matrix((weights, (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    rows: dict[str, list] = {"eq": [], "ineq": []}  # (columns, values, rhs, name) per row
    exclusions, exclusion_names = [], []
    soft = set(cqm._soft) if cqm.num_soft_constraints else set()  # dimod has no public test
    for label, comparison in cqm.constraints.items():
        if label in soft:
            raise ValidationError("cqm", f"constraint {label!r} is soft",
                                  "make it hard, or move its penalty into the objective")
        lhs = comparison.lhs
        sense = comparison.sense.value  # '==', '<=' or '>='
        rhs = float(comparison.rhs) - float(lhs.offset)
        cols, vals, qpairs, qweights, _ = _quadratic_model_arrays(lhs, index)
        _check_finite(f"cqm constraint {label!r}", np.concatenate([vals, qweights, [rhs]]))
        if len(qpairs):
            if (len(qpairs) == 1 and not np.any(vals) and rhs == 0 and qweights[0] > 0
                    and sense in ("==", "<=")):
                exclusions.append(qpairs[0])
                exclusion_names.append(str(label))
                continue
            raise ValidationError("cqm", f"constraint {label!r} is quadratic",
                                  "qvision takes linear constraints and exclusions z_i z_j = 0 "
                                  "only; linearise it or move it into the objective as a penalty")
        cols, vals = cols[vals != 0], vals[vals != 0]
        if sense == ">=":
            vals, rhs = -vals, -rhs
        rows["eq" if sense == "==" else "ineq"].append((cols, vals, rhs, str(label)))
    return _assembled(variables, quadratic, linear, offset, rows, exclusions, exclusion_names)


def _assembled(variables: list, quadratic, linear: np.ndarray, offset: float, rows: dict[str, list],
               exclusions: list, exclusion_names: list[str]) -> BinaryProgram:
    """The program of a reader's pieces: ``rows["eq"]`` and ``rows["ineq"]`` hold one
    ``(columns, values, rhs, name)`` per row (``<=`` for inequalities)."""
    n = len(variables)

    def matrix(kind):
        if not rows[kind]:
            return None, None, None
        ids = np.concatenate([np.full(len(c), k) for k, (c, _, _, _) in enumerate(rows[kind])])
        built = sp.csr_matrix((np.concatenate([v for _, v, _, _ in rows[kind]]),
                               (ids, np.concatenate([c for c, _, _, _ in rows[kind]]))),
                              shape=(len(rows[kind]), n))
        return built, np.array([r for _, _, r, _ in rows[kind]]), [name for *_, name in rows[kind]]

    eq, eq_rhs, eq_names = matrix("eq")
    ineq, ineq_rhs, ineq_names = matrix("ineq")
    return BinaryProgram(variables, quadratic, linear, offset, eq_matrix=eq, eq_rhs=eq_rhs,
                         eq_names=eq_names, ineq_matrix=ineq, ineq_rhs=ineq_rhs, ineq_names=ineq_names,
                         exclusions=np.array(exclusions, dtype=np.int64).reshape(-1, 2),
                         exclusion_names=exclusion_names)


# ---------------------------------------------------------------------- names

def valid_names(labels, prefix: str) -> list[str]:
    """One name per label that every LP and MPS reader takes, distinct, readable.

    >>> valid_names(["point[0]", "point[1]", 7, ("a", 1), "e12"], "x")
    ['point_0', 'point_1', 'x7', 'a_1', 'x_e12']
    """
    names, taken = [], set()
    for label in labels:
        text = re.sub(r"[^A-Za-z0-9_]+", "_", label if isinstance(label, str) else
                      "_".join(map(str, label)) if isinstance(label, tuple) else str(label)).strip("_")
        if not text or not _NAME.fullmatch(text) or _EXPONENT_LIKE.match(text):
            text = f"{prefix}{'_' if text[:1].isalpha() else ''}{text}"
        text, base, k = text[:200], text[:200], 1
        while text in taken:
            text, k = f"{base}_{k}", k + 1
        taken.add(text)
        names.append(text)
    return names


def _encode(label) -> str:
    text = repr(label)
    try:
        if ast.literal_eval(text) == label:
            return text
    except (ValueError, SyntaxError):
        pass
    raise ValidationError("variables", f"label {label!r} cannot be written down and read back",
                          "label variables with strings, numbers or tuples of them")


def _renamed(program: BinaryProgram) -> tuple[BinaryProgram, dict]:
    """The program under valid names, and the mapping back (``labels.json``'s content)."""
    variables = valid_names(program.variables, "x")
    rows = valid_names(program.constraint_names, "c")
    r, s = len(program.eq_names), len(program.ineq_names)
    renamed = BinaryProgram(variables, program.couplings, program.linear, program.offset,
                            eq_matrix=program.eq_matrix, eq_rhs=program.eq_rhs, eq_names=rows[:r],
                            ineq_matrix=program.ineq_matrix, ineq_rhs=program.ineq_rhs,
                            ineq_names=rows[r:r + s], exclusions=program.exclusions,
                            exclusion_names=rows[r + s:])
    mapping = {"format": "qvision-labels", "variables": dict(zip(variables, map(_encode, program.variables))),
               "constraints": dict(zip(rows, program.constraint_names))}
    return renamed, mapping


def _restore(program: BinaryProgram, mapping: dict, where: Path) -> BinaryProgram:
    """``program`` (read under the written names) under its original labels and in its
    original order of variables and rows (readers order them as they meet them)."""
    try:
        if len(mapping["variables"]) != program.num_variables:
            raise ValidationError("labels file", f"{where} names {len(mapping['variables'])} variables, "
                                  f"the model has {program.num_variables}", "export the model again")
        column = {v: k for k, v in enumerate(program.variables)}
        columns = [column[v] for v in mapping["variables"]]
        variables = [ast.literal_eval(mapping["variables"][v]) for v in program.variables]
        names = [mapping["constraints"][c] for c in program.constraint_names]
    except (KeyError, TypeError, ValueError, SyntaxError) as error:
        if isinstance(error, ValidationError):
            raise
        raise ValidationError("labels file", f"{where} does not match the model ({error!r} not in it)",
                              "delete it to read the model under its own names, or export again") from None
    rank = {name: k for k, name in enumerate(mapping["constraints"])}
    r, s = len(program.eq_names), len(program.ineq_names)
    eq_rows = sorted(range(r), key=lambda i: rank[program.eq_names[i]])
    ineq_rows = sorted(range(s), key=lambda i: rank[program.ineq_names[i]])
    excl_rows = sorted(range(len(program.exclusion_names)), key=lambda i: rank[program.exclusion_names[i]])
    position = np.empty(len(columns), dtype=np.int64)
    position[columns] = np.arange(len(columns))  # old column -> new column
    pairs = position[program.exclusions[excl_rows]] if len(excl_rows) else program.exclusions
    couplings = program.couplings[columns][:, columns]
    return BinaryProgram([variables[c] for c in columns], couplings, program.linear[columns], program.offset,
                         eq_matrix=program.eq_matrix[eq_rows][:, columns], eq_rhs=program.eq_rhs[eq_rows],
                         eq_names=[names[i] for i in eq_rows],
                         ineq_matrix=program.ineq_matrix[ineq_rows][:, columns],
                         ineq_rhs=program.ineq_rhs[ineq_rows], ineq_names=[names[r + i] for i in ineq_rows],
                         exclusions=pairs, exclusion_names=[names[r + s + i] for i in excl_rows])


# ---------------------------------------------------------------------- reading

def _format_of(path: Path, given: str | None) -> str:
    if given is not None:
        if given not in set(MODEL_FORMATS.values()):
            raise ValidationError("format", f"is {given!r}", f"use one of {sorted(set(MODEL_FORMATS.values()))}")
        return given
    try:
        return MODEL_FORMATS[path.suffix.lower()]
    except KeyError:
        raise ValidationError("model file", f"{path} has the suffix {path.suffix!r}, which names no "
                              "model format", f"use one of {', '.join(MODEL_FORMATS)}") from None


def _read_scip(path: Path) -> BinaryProgram:
    """An LP or MPS file read by SCIP, as a program (SCIP's own auxiliary objective
    variable, which carries a quadratic objective, folded back into the objective)."""
    try:
        from pyscipopt import Model
    except ImportError:
        raise MissingDependencyError("reading MPS files", "pyscipopt", "") from None
    model = Model()
    model.hideOutput()
    try:
        model.readProblem(str(path))
    except Exception as error:  # SCIP raises a bare Exception on a parse error, OSError on I/O
        raise ValidationError("model file", f"SCIP cannot read {path} ({error})",
                              "check that it is a valid LP or MPS file") from None
    scip_vars = model.getVars()
    binary, epigraph = [], {}
    for var in scip_vars:
        kind = var.vtype()
        if kind == "BINARY" or (kind in ("INTEGER", "IMPLINT") and var.getLbOriginal() >= 0
                                and var.getUbOriginal() <= 1):
            binary.append(var)
        elif kind == "CONTINUOUS":
            epigraph[var.name] = var
        else:
            raise ValidationError("model file", f"variable {var.name!r} of {path} is {kind.lower()}",
                                  "qvision solves binary programs")
    variables = [v.name for v in binary]
    index = {name: k for k, name in enumerate(variables)}
    n = len(variables)
    sign = -1.0 if model.getObjectiveSense() == "maximize" else 1.0
    linear, offset = np.zeros(n), sign * float(model.getObjoffset())
    objective_of = {}  # epigraph variable -> its coefficient in the objective
    for term, coefficient in model.getObjective().terms.items():
        name = term.vartuple[0].name
        if name in index:
            linear[index[name]] += sign * coefficient
        elif coefficient:
            objective_of[name] = sign * coefficient
    quad_rows, quad_cols, quad_vals = [], [], []
    rows = {"eq": [], "ineq": []}
    exclusions, exclusion_names = [], []
    infinity = model.infinity()
    for cons in model.getConss():
        lhs, rhs = model.getLhs(cons), model.getRhs(cons)
        lhs, rhs = (-math.inf if lhs <= -infinity else lhs), (math.inf if rhs >= infinity else rhs)
        if cons.isLinear():
            terms, bilinear, squares = dict(model.getValsLinear(cons)), [], []
        else:  # (u, v, coefficient), (var, square coefficient, linear coefficient), (var, c)
            bilinear, squares, lin = model.getTermsQuadratic(cons)
            terms = {var.name: value for var, value in lin}
            squares = [term for term in squares if term[1] or term[2]]  # SCIP lists every product's variables
            merged: dict = {}  # MPS's QCMATRIX holds each product twice, as halves
            for u, v, c in bilinear:
                key = tuple(sorted((u.name, v.name)))
                merged[key] = (u, v, merged.get(key, (u, v, 0.0))[2] + c)
            bilinear = list(merged.values())
        aux = [name for name in terms if name in epigraph]
        if aux:  # SCIP's "objective >= quadratic form" row
            name = aux[0]
            a = terms.pop(name)
            weight = objective_of.get(name, 0.0)
            bound = rhs if weight * a < 0 else lhs  # the side that binds at the optimum
            if len(aux) > 1 or not math.isfinite(bound):
                raise ValidationError("model file", f"constraint {cons.name!r} of {path} ties a "
                                      "continuous variable to the model in a way qvision cannot fold "
                                      "into the objective", "qvision solves binary programs")
            scale = -weight / a  # objective += scale · (expression − bound)
            for u, v, c in bilinear:
                quad_rows.append(index[u.name]); quad_cols.append(index[v.name]); quad_vals.append(scale * c)
            for var, c, lin_c in squares:
                linear[index[var.name]] += scale * (c + lin_c)
            for var_name, c in terms.items():
                linear[index[var_name]] += scale * c
            offset -= scale * bound
            epigraph.pop(name)
            continue
        if bilinear or squares:
            if len(bilinear) == 1 and not squares and not any(terms.values()) and rhs == 0 and bilinear[0][2] > 0:
                u, v, _ = bilinear[0]
                exclusions.append((index[u.name], index[v.name]))
                exclusion_names.append(cons.name)
                continue
            raise ValidationError("model file", f"constraint {cons.name!r} of {path} is quadratic",
                                  "qvision takes linear constraints and exclusions z_i z_j = 0 only")
        cols = np.array([index[name] for name in terms], dtype=np.int64)
        vals = np.array(list(terms.values()), dtype=np.float64)
        if math.isfinite(lhs) and math.isfinite(rhs) and lhs == rhs:
            rows["eq"].append((cols, vals, rhs, cons.name))
            continue
        if math.isfinite(rhs):
            rows["ineq"].append((cols, vals, rhs, cons.name if not math.isfinite(lhs) else f"{cons.name}_le"))
        if math.isfinite(lhs):
            rows["ineq"].append((cols, -vals, -lhs, cons.name if not math.isfinite(rhs) else f"{cons.name}_ge"))
    if epigraph:
        raise ValidationError("model file", f"variable {next(iter(epigraph))!r} of {path} is continuous",
                              "qvision solves binary programs")
    quadratic = sp.csr_matrix((quad_vals, (quad_rows, quad_cols)), shape=(n, n))
    return _assembled(variables, quadratic, linear, offset, rows, exclusions, exclusion_names)


def _read_json_qubo(path: Path):
    import dimod

    document = read_json(path, "model file", "write it with bqm.to_serializable() or as "
                         '{"qubo": [[u, v, weight], ...], "offset": c}')
    if isinstance(document, dict) and document.get("type") == "BinaryQuadraticModel":
        try:
            return dimod.BinaryQuadraticModel.from_serializable(document)
        except (KeyError, TypeError, ValueError) as error:
            raise ValidationError("model file", f"{path} is not a dimod BQM ({error})",
                                  "write it with bqm.to_serializable()") from None
    if isinstance(document, dict) and isinstance(document.get("qubo"), list):
        try:
            qubo = {(tuple(u) if isinstance(u, list) else u, tuple(v) if isinstance(v, list) else v): float(w)
                    for u, v, w in document["qubo"]}
            return dimod.BinaryQuadraticModel.from_qubo(qubo, float(document.get("offset", 0.0)))
        except (TypeError, ValueError) as error:
            raise ValidationError("model file", f"{path}: a qubo entry is not [u, v, weight] ({error})",
                                  "give entries as [u, v, weight]") from None
    raise ValidationError("model file", f"{path} is neither a dimod BQM (\"type\": "
                          "\"BinaryQuadraticModel\") nor a {\"qubo\": [...]} document",
                          "a qvision problem JSON goes to qvision.load")


READERS = ("dimod", "pyscipopt")  # who parses an LP file


def is_model_file(path: str | Path) -> bool:
    """Whether ``path`` names a model file :func:`read_program` reads, rather than a
    qvision problem JSON (a ``.json`` is a model when it is a dimod BQM or a QUBO)."""
    path = Path(str(path))
    suffix = path.suffix.lower()
    if suffix not in MODEL_FORMATS:
        return False
    if suffix != ".json":
        return True
    if not path.is_file():  # a FIFO or a folder: never opened here (a FIFO would block)
        return False
    try:
        with open(path, encoding="utf-8") as handle:
            head = handle.read(4096)
    except (OSError, UnicodeDecodeError):
        return False  # the problem loader says what is wrong with it
    return '"qvision-problem"' not in head and ('"BinaryQuadraticModel"' in head or '"qubo"' in head)


def read_program(path: str | Path, *, format: str | None = None, reader: str = "dimod") -> BinaryProgram:
    """The binary program in a model file.

    Parameters
    ----------
    path : str or Path
        An LP (``.lp``), MPS (``.mps``), dimod CQM or BQM file (``.cqm``, ``.bqm``), a COO
        QUBO (``.coo``, ``.qubo``: lines ``u v weight``) or a JSON QUBO (``.json``: dimod's
        ``bqm.to_serializable()``, or ``{"qubo": [[u, v, w], ...], "offset": c}``).
    format : str, optional
        The format, when the suffix does not say it.
    reader : {"dimod", "pyscipopt"}
        Who parses an LP file: ``dimod.lp`` or SCIP (MPS files are always read by SCIP).

    Notes
    -----
    A ``labels.json`` written beside the file by :func:`write_program` restores the
    original labels.

    Examples
    --------
    >>> import tempfile, pathlib, qvision
    >>> program = qvision.BinaryProgram([("a", 1), ("b", 2)], linear=[1.0, -1.0],
    ...                                 eq_matrix=[[1, 1]], eq_rhs=[1], eq_names=["pick"])
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> model, labels = write_program(program, folder / "model.lp")
    >>> back = read_program(model)
    >>> back.variables, back.eq_names, back.objective([[0, 1]]).tolist()
    ([('a', 1), ('b', 2)], ['pick'], [-1.0])
    """
    import dimod

    path = Path(path)
    kind = _format_of(path, format)
    if reader not in READERS:
        raise ValidationError("reader", f"is {reader!r}", f"use one of {', '.join(READERS)}")
    if not path.is_file():
        raise ValidationError("model file", f"{path} is not a file", "give the path of a model file")
    try:
        if kind == "mps" or (kind == "lp" and reader == "pyscipopt"):
            program = _read_scip(path)
        elif kind == "lp":
            text = path.read_text()
            if not _LP_SENSE.search(text):  # dimod.lp reads any text, even none, as a model
                raise ValidationError("model file", f"{path} has no objective section (Minimize or "
                                      "Maximize)", "give an LP file in the CPLEX LP format")
            program = from_cqm(dimod.lp.loads(text))
        elif kind == "cqm":
            with open(path, "rb") as handle:
                program = from_cqm(dimod.ConstrainedQuadraticModel.from_file(handle))
        elif kind == "bqm":
            with open(path, "rb") as handle:
                program = from_bqm(dimod.BinaryQuadraticModel.from_file(handle))
        elif kind == "coo":
            from dimod.serialization import coo

            with open(path) as handle:
                program = from_bqm(coo.load(handle, vartype=dimod.BINARY))
        else:
            program = from_bqm(_read_json_qubo(path))
    except ValidationError:
        raise
    except UnicodeDecodeError:
        raise ValidationError("model file", f"{path} is not text", f"give a {kind} file") from None
    except (ValueError, KeyError, TypeError, EOFError, OSError) as error:
        raise ValidationError("model file", f"{path} is not a valid {kind} file ({error})",
                              f"check the file, or give --format if it is not {kind}") from None
    labels = path.with_name(path.name + LABELS_SUFFIX)
    if labels.is_file():
        program = _restore(program, read_json(labels, "labels file", "export the model again"), labels)
    return program


# ---------------------------------------------------------------------- writing

def write_program(program: BinaryProgram, path: str | Path, *, format: str | None = None,
                  multipliers=None) -> tuple[Path, Path]:
    """Write ``program`` as a model file and its labels mapping beside it.

    Labels become names every reader takes (:func:`valid_names`); ``<file>.labels.json``
    maps them back. Both files are written atomically (:func:`read_program` shows a round
    trip).

    Parameters
    ----------
    program : BinaryProgram
    path : str or Path
        The model file to write.
    format : {"lp", "mps", "cqm", "bqm"}, optional
        Default: from the suffix. ``lp`` is written by dimod.lp, ``mps`` by SCIP, ``cqm``
        is dimod's CQM file, and ``bqm`` the penalised BQM with ``multipliers`` (for tools
        that take no constraints; inequality rows cannot go there).
    multipliers : optional
        The penalty multipliers of a ``bqm`` file (see :meth:`BinaryProgram.multiplier_vector`).

    Returns
    -------
    (Path, Path)
        The model file and its labels file.

    Examples
    --------
    >>> import tempfile, pathlib, dimod, qvision
    >>> program = qvision.BinaryProgram(["x", "y"], linear=[1.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1])
    >>> model, labels = write_program(program, pathlib.Path(tempfile.mkdtemp()) / "m.bqm", multipliers=4.0)
    >>> with open(model, "rb") as file:
    ...     bqm = dimod.BinaryQuadraticModel.from_file(file)
    >>> float(bqm.energy({"x": 1, "y": 1}))  # objective 0, one violation squared, times 4
    4.0
    """
    import dimod

    path = Path(path)
    kind = _format_of(path, format)
    if kind not in ("lp", "mps", "cqm", "bqm"):
        raise ValidationError("format", f"is {kind!r}, which qvision reads but does not write",
                              "write lp, mps, cqm or bqm")
    renamed, mapping = _renamed(program)
    labels = path.with_name(path.name + LABELS_SUFFIX)
    if kind == "lp":
        text = dimod.lp.dumps(renamed.to_cqm())
        write_text_atomic(path, text)
    elif kind == "mps":
        try:
            from pyscipopt import Model
        except ImportError:
            raise MissingDependencyError("writing MPS files", "pyscipopt", "") from None
        with tempfile.TemporaryDirectory() as folder:
            lp = Path(folder) / "model.lp"
            lp.write_text(dimod.lp.dumps(renamed.to_cqm()))
            model = Model()
            model.hideOutput()
            model.readProblem(str(lp))
            write_atomic(path, lambda temporary: _write_scip(model, temporary), suffix=".mps")
    elif kind == "cqm":
        write_atomic(path, lambda temporary: Path(temporary).write_bytes(renamed.to_cqm().to_file().read()))
    else:
        bqm = renamed.to_bqm(multipliers)
        mapping["multipliers"] = renamed.multiplier_vector(multipliers).tolist()
        write_atomic(path, lambda temporary: Path(temporary).write_bytes(bqm.to_file().read()))
    write_text_atomic(labels, json.dumps(mapping, indent=1))
    return path, labels


def _write_scip(model, path: str) -> None:
    try:
        model.writeProblem(path, verbose=False)
    except TypeError:  # pyscipopt before 5.1 has no verbose flag
        model.writeProblem(path)
