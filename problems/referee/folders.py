"""The referee folders: a dataset of samples and a multi-robot stream, each one ``.npz``
beside a ``meta.json`` and a ``README.md`` that describes the arrays.

A dataset folder (``qvision referee generate --domain ...``)::

    meta.json      {"format": "qvision-referee-samples", "version": 1, "domains": [...],
                    "fps": 15, "image": [640, 480], "joints": [...], "classes": [...]}
    samples.npz    keypoints (N, 60, 17, 3) float32: pixel x, y, confidence (0: not seen)
                   label (N,) int, performer (N,) int, domain (N,) str, hard (N,) bool,
                   viewpoint (N, 3): distance m, angle / 90°, share of keypoints lost
                   camera (N, 5): x, y, height m, yaw, pitch degrees (the field's frame)

A stream folder (``qvision referee generate --stream``)::

    meta.json      {"format": "qvision-referee-stream", "version": 1, ...}
    stream.npz     labels (F,) int: the true class of every frame
                   keypoints (R, F, 17, 3) float32: every robot's detections
                   camera (R, 5), offsets (R,) int: each robot's clock offset, frames
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from qvision.errors import ValidationError
from qvision.files import check_output_folder, staged_folder, write_text_atomic

from .body import FPS, JOINTS
from .generator import RefereeSamples
from .signals import SIGNALS
from .streams import RefereeStream
from .views import IMAGE, Camera

__all__ = ["save_samples", "load_samples", "save_stream", "load_stream"]

VERSION = 1
_README = __doc__


def _meta(kind: str, **extra) -> dict:
    return {"format": f"qvision-referee-{kind}", "version": VERSION, "fps": FPS, "image": list(IMAGE),
            "joints": list(JOINTS),
            "classes": [{"id": s.id, "name": s.name, "gesture": s.gesture, "direction": s.direction}
                        for s in SIGNALS], **extra}


def _write(folder: Path, kind: str, arrays: dict, meta: dict, force: bool) -> Path:
    folder = Path(folder)
    check_output_folder(folder, force=force)
    with staged_folder(folder, force=force) as stage:
        with open(stage / f"{kind}.npz", "wb") as out:
            np.savez_compressed(out, **arrays)
        write_text_atomic(stage / "meta.json", json.dumps(meta, indent=1) + "\n")
        write_text_atomic(stage / "README.md", _README)
    return folder


def _read(folder, kind: str) -> tuple[dict, dict]:
    folder = Path(folder)
    fix = f"give a folder written by `qvision referee generate{' --stream' if kind == 'stream' else ''}`"
    if not folder.is_dir():
        raise ValidationError("folder", f"{folder} is not a folder", fix)
    meta_path, data_path = folder / "meta.json", folder / f"{kind}.npz"
    for path in (meta_path, data_path):
        if not path.is_file():
            raise ValidationError("folder", f"{folder} has no {path.name}", fix)
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValidationError("meta.json", f"{meta_path} is not JSON ({error})", fix) from None
    expected = f"qvision-referee-{'samples' if kind == 'samples' else 'stream'}"
    if not isinstance(meta, dict) or meta.get("format") != expected or meta.get("version") != VERSION:
        raise ValidationError("meta.json", f"{meta_path} is not a {expected} file of version {VERSION}", fix)
    try:
        with np.load(data_path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError) as error:
        raise ValidationError(data_path.name, f"{data_path} cannot be read ({error})", fix) from None
    return meta, arrays


def save_samples(samples: RefereeSamples, folder, *, force: bool = False) -> Path:
    """Write a dataset folder (see the module docstring); an existing non-empty folder
    only with ``force``, and a kill halfway leaves the old one as it was."""
    arrays = {name: getattr(samples, name) for name in
              ("keypoints", "label", "performer", "domain", "hard", "viewpoint", "camera")}
    arrays["domain"] = arrays["domain"].astype(str)
    return _write(folder, "samples", arrays, _meta("samples", domains=sorted(set(samples.domain.tolist())),
                                                   info=samples.info), force)


def load_samples(folder) -> RefereeSamples:
    """A dataset folder, checked (shapes, NaN, classes): one error line naming what is wrong."""
    meta, a = _read(folder, "samples")
    missing = {"keypoints", "label", "performer", "domain", "hard", "viewpoint", "camera"} - set(a)
    if missing:
        raise ValidationError("samples.npz", f"lacks {sorted(missing)}", "write it with qvision referee generate")
    return RefereeSamples(a["keypoints"], a["label"], a["performer"], a["domain"], a["hard"].astype(bool),
                          a["viewpoint"], a["camera"], dict(meta.get("info", {})))


def save_stream(stream: RefereeStream, folder, *, force: bool = False, **info) -> Path:
    """Write a stream folder (see the module docstring)."""
    cameras = np.array([[c.x, c.y, c.height, c.yaw, c.pitch] for c in stream.cameras])
    return _write(folder, "stream", {"labels": stream.labels, "keypoints": stream.keypoints,
                                     "camera": cameras, "offsets": stream.offsets},
                  _meta("stream", robots=stream.num_robots, info=info), force)


def load_stream(folder) -> RefereeStream:
    """A stream folder, checked: one error line naming what is wrong."""
    _, a = _read(folder, "stream")
    missing = {"labels", "keypoints", "camera", "offsets"} - set(a)
    if missing:
        raise ValidationError("stream.npz", f"lacks {sorted(missing)}", "write it with qvision referee generate --stream")
    k, labels, cams = a["keypoints"], a["labels"], a["camera"]
    if k.ndim != 4 or k.shape[2:] != (17, 3) or k.shape[1] != len(labels) or cams.shape != (k.shape[0], 5):
        raise ValidationError("stream.npz", f"keypoints have shape {k.shape} for {len(labels)} frames and "
                              f"{len(cams)} cameras", "give (robots, frames, 17, 3) keypoints, one camera each")
    if not np.all(np.isfinite(k)) or not np.all(np.isfinite(cams)):
        raise ValidationError("stream.npz", "holds NaN or infinite keypoints or cameras",
                              "mark a missing joint with confidence 0 and coordinates 0")
    cameras = [Camera(*map(float, row)) for row in cams]
    return RefereeStream(labels.astype(np.int64), k.astype(np.float32), cameras, a["offsets"].astype(np.int64))
