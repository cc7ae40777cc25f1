"""The pair similarity a tracking run scores with: shipped by name, or loaded from a file."""

from __future__ import annotations

from pathlib import Path

from qvision.errors import ValidationError

from .features import SimilarityModel, default_model
from .nmp import NMPSimilarity, default_nmp

__all__ = ["similarity_model", "similarity_name", "default_similarity", "SHIPPED_MODELS"]

SHIPPED_MODELS = {"logistic": default_model, "nmp": default_nmp}


def default_similarity() -> str:
    """``"nmp"``: the better model on the development matrix (:mod:`.conditions`); it
    scores in numpy, so torch (an optional extra) is only needed to train one."""
    return "nmp"


def similarity_name(model) -> str:
    """What a run reports as its similarity: a shipped name or the model file."""
    if isinstance(model, (SimilarityModel, NMPSimilarity)):
        return type(model).__name__
    return default_similarity() if model is None else str(model)


def similarity_model(model: "SimilarityModel | NMPSimilarity | str | Path | None" = None):
    """A similarity model: given, shipped by name (``"logistic"``, ``"nmp"``; default
    :func:`default_similarity`), or loaded from a file (``.npz`` or ``.pt``: NMP, else logistic JSON)."""
    if isinstance(model, (SimilarityModel, NMPSimilarity)):
        return model
    model = default_similarity() if model is None else model
    if str(model) in SHIPPED_MODELS:
        return SHIPPED_MODELS[str(model)]()
    if not Path(model).exists():
        raise ValidationError("model", f"{str(model)!r} does not exist as a file, nor is it a "
                              f"shipped model ({', '.join(SHIPPED_MODELS)})",
                              "give one of those names or the path of a model file")
    if Path(model).suffix in (".npz", ".pt"):
        return NMPSimilarity.load(model)
    return SimilarityModel.load(model)
