"""Any :class:`dimod.Sampler` as a qvision solver: the adapter behind ``tabu``,
``steepest-descent`` and a user's own Ocean sampler.

:func:`dimod_solver` makes a solver class from a sampler's import path; its parameters are
read from the sampler's own ``parameters`` when first asked for, so an Ocean sampler needs
no hand-written wrapper to be solved with by name, benchmarked and post-processed. Plugin
modules call it at import, so this module loads no dimod: the sampler's module is imported
when the solver runs or its parameters are asked for.
"""

from __future__ import annotations

import importlib
from typing import Any, ClassVar

import numpy as np

from qvision.errors import ValidationError
from qvision.params import Param, _json, _Reject
from qvision.plugins_api.solver import Solver

__all__ = ["dimod_solver", "DimodSolver", "Passthrough"]


class Passthrough(Param):
    """A parameter the wrapped sampler checks itself: any value; on the command line, JSON
    if it parses as JSON, else the text."""

    def _check(self, value):
        return value

    def _rule(self):
        return "what the sampler accepts"

    def _parse(self, text):
        try:
            return _json(text)
        except _Reject:  # not JSON: the text itself
            return text

    def invalid_examples(self) -> list[Any]:
        return []  # the sampler, not qvision, knows its rules


class DimodSolver(Solver):
    """Base of the solvers :func:`dimod_solver` makes: ``run`` hands the BQM to the sampler
    with the parameters that were given (the others stay at the sampler's own defaults)."""

    consumes = "bqm"
    sampler_path: ClassVar[str]
    sampler_args: ClassVar[dict[str, Any]] = {}
    declared: ClassVar[dict[str, Param]] = {}  # qvision rules for some of the sampler's parameters
    parameters_on_demand = True  # the registry does not import the sampler to check them
    _read: ClassVar[dict[str, Param] | None] = None

    @classmethod
    def declared_parameters(cls) -> dict[str, Param]:
        if "_read" not in cls.__dict__ or cls._read is None:
            if cls.missing_module() is not None:  # not installed: what qvision itself declares
                return {**cls.declared, **super().declared_parameters()}
            own = cls.sampler_class()(**cls.sampler_args).parameters
            cls._read = {key: cls.declared.get(key, Passthrough(None, doc=f"{cls.sampler_path} parameter"))
                         for key in own if key not in ("initial_states", "initial_states_generator")}
            cls.parameters = cls._read
            cls.sample_count_parameter = next((k for k in ("num_reads", "num_samples") if k in own), None)
            cls.temperature_schedule = "beta_range" in own
            cls.takes_initial_states = "initial_states" in own
        return super().declared_parameters()

    @classmethod
    def sampler_class(cls):
        module, _, name = cls.sampler_path.partition(":")
        return getattr(importlib.import_module(module), name)

    def run(self, bqm, **params):
        given = {k: v for k, v in params.items() if v is not None}
        if "initial_state" in given:  # the program's warm start, as dimod's initial_states
            given["initial_states"] = (np.asarray(given.pop("initial_state"), dtype=np.int8)[None],
                                       list(bqm.variables))
        given.pop("start_beta_range", None)
        try:
            sampleset = self.sampler_class()(**self.sampler_args).sample(bqm, **given)
        except (TypeError, ValueError) as error:  # the sampler's own rules for its parameters
            shown = ", ".join(f"{k}={v!r}" for k, v in params.items() if v is not None and k != "initial_state")
            raise ValidationError("parameters", f"{self.sampler_path} refused {shown or 'its defaults'} "
                                  f"({type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''})",
                                  "check the values against the sampler's documentation") from None
        sampleset.info.setdefault("status", "sampled")
        return sampleset


def dimod_solver(sampler_path: str, *, name: str, summary: str = "", parameters: dict | None = None,
                 required_modules: tuple[str, ...] | None = None, extra: str = "",
                 sampler_args: dict[str, Any] | None = None) -> type[DimodSolver]:
    """A qvision solver class that runs the :class:`dimod.Sampler` at ``"module:Class"``.

    Its parameters are the sampler's own (``Sampler.parameters``), read when first asked
    for, each passed through untouched (:class:`Passthrough`) unless ``parameters`` declares
    it with a qvision rule. ``num_reads`` (or ``num_samples``) becomes the sample count
    post-processors raise; ``beta_range`` gives the program's annealing schedule;
    ``initial_states`` the program's warm start. Availability is checked without importing
    the sampler's module.

    Parameters
    ----------
    sampler_path : str
        ``"module:Class"`` of the :class:`dimod.Sampler`.
    name : str
        The solver's name in the registry.
    summary : str, optional
        One line for ``qvision solvers``.
    parameters : dict of Param, optional
        Parameters of the sampler to check by a qvision rule (the rest pass through).
    required_modules : tuple of str, optional
        Modules its availability needs (default: the sampler's module).
    extra : str, optional
        The pip extra that installs them.
    sampler_args : dict, optional
        Keyword arguments of the sampler's constructor.

    Examples
    --------
    >>> cls = dimod_solver("dimod:ExactSolver", name="dimod-exact", summary="dimod's exact solver")
    >>> sorted(cls.declared_parameters())
    ['multipliers']
    """
    class_name = "".join(part.title() for part in name.replace("_", "-").split("-")) + "Solver"
    return type(class_name, (DimodSolver,), {
        "name": name, "summary": summary or f"{sampler_path} through the dimod adapter",
        "sampler_path": sampler_path, "sampler_args": dict(sampler_args or {}),
        "declared": dict(parameters or {}), "_read": None, "extra": extra,
        "required_modules": (sampler_path.partition(":")[0],) if required_modules is None else required_modules})
