"""Model files in and out: LP, MPS, CQM, BQM and COO.

:func:`read_program` reads any of them into a :class:`~qvision.BinaryProgram` (through
dimod's models, :mod:`.dimod_models`, or SCIP, :mod:`.scip_reader`), so every solver and the
bench take a user's own models; :func:`write_program` writes every program as a file another
tool reads, with labels made valid for the format and the mapping back to the program's
labels saved beside it (``model.lp.labels.json``), so the trip is exact.

>>> import pathlib, tempfile, qvision
>>> program = qvision.BinaryProgram(["a", "b"], linear=[1.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1])
>>> path = pathlib.Path(tempfile.mkdtemp()) / "model.lp"
>>> _ = write_program(program, path)
>>> back = read_program(path)
>>> back.variables, back.eq_names
(['a', 'b'], ['eq0'])
"""

from __future__ import annotations

import ast
import json
import math
import re
import tempfile
from pathlib import Path

import numpy as np

from qvision.errors import MissingDependencyError, ValidationError
from qvision.files import read_json, write_atomic, write_text_atomic
from qvision.lazy import lazy_module
from qvision.program.binary_program import BinaryProgram
from qvision.program.dimod_models import from_bqm, from_cqm
from qvision.program.scip_reader import read_with_scip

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
# LP sections a binary program cannot hold, which dimod.lp would drop without a word.
_LP_UNSUPPORTED = re.compile(r"^\s*(sos[12]?|semi-continuous|semis?|pwl|general constraints?)\s*$",
                             re.IGNORECASE | re.MULTILINE)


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


def _read_coo(path: Path):
    """A COO QUBO: a ``u v weight`` line per term, ``#`` starting a comment (``# vartype=SPIN``
    says the terms are Ising ones). Any other line, and a weight that is not a finite number,
    is refused with its line number (dimod's reader skips such lines without a word)."""
    import dimod

    vartype, terms = dimod.BINARY, []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        text, _, comment = line.partition("#")
        if "vartype" in comment.replace(" ", "").lower() and "spin" in comment.lower():
            vartype = dimod.SPIN
        parts = text.split()
        if not parts:
            continue
        try:
            u, v, weight = int(parts[0]), int(parts[1]), float(parts[2])
            if len(parts) != 3 or u < 0 or v < 0:
                raise ValueError
        except (ValueError, IndexError):
            raise ValidationError("model file", f"{path} line {number} is {text.strip()!r}, not "
                                  "'u v weight' (two variable indices and a number)",
                                  "write one term a line, e.g. '0 1 -2.5'") from None
        if not math.isfinite(weight):
            raise ValidationError("model file", f"{path} line {number} has the weight {parts[2]!r}",
                                  "give finite weights")
        terms.append((u, v, weight))
    if not terms:  # an empty or cut-off file, not a model whose optimum is 0
        raise ValidationError("model file", f"{path} holds no 'u v weight' term", "give a COO file with its terms")
    bqm = dimod.BinaryQuadraticModel(vartype)
    for u, v, weight in terms:
        if u == v:
            bqm.add_linear(u, weight)
        else:
            bqm.add_quadratic(u, v, weight)
    return bqm if vartype is dimod.BINARY else bqm.change_vartype(dimod.BINARY, inplace=False)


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
            program = read_with_scip(path)
        elif kind == "lp":
            text = path.read_text()
            if not _LP_SENSE.search(text):  # dimod.lp reads any text, even none, as a model
                raise ValidationError("model file", f"{path} has no objective section (Minimize or "
                                      "Maximize)", "give an LP file in the CPLEX LP format")
            unsupported = _LP_UNSUPPORTED.search(text)
            if unsupported:
                raise ValidationError("model file", f"{path} has a {unsupported.group(1)!r} section, which a "
                                      "binary program cannot hold (it would be dropped)",
                                      "write those constraints as linear rows over binary variables")
            program = from_cqm(dimod.lp.loads(text))
        elif kind == "cqm":
            with open(path, "rb") as handle:
                program = from_cqm(dimod.ConstrainedQuadraticModel.from_file(handle))
        elif kind == "bqm":
            with open(path, "rb") as handle:
                program = from_bqm(dimod.BinaryQuadraticModel.from_file(handle))
        elif kind == "coo":
            program = from_bqm(_read_coo(path))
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
    if multipliers is not None and kind != "bqm":  # a constrained model keeps its rows, no penalty
        raise ValidationError("multipliers", f"were given for a {kind} file, which keeps the constraints "
                              "as rows and has no penalty", "leave them out, or write a bqm file")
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
