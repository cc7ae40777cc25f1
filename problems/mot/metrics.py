"""MOTChallenge metrics (HOTA, CLEAR/MOTA, Identity/IDF1) computed with TrackEval."""

from __future__ import annotations

import numpy as np

from qvision.errors import MissingDependencyError

from .features import box_iou
from .motchallenge import MOTData, check_unique_ids

__all__ = ["evaluate"]


def _dense_ids(ids: np.ndarray) -> tuple[np.ndarray, int]:
    unique, dense = np.unique(ids, return_inverse=True)
    return dense.reshape(-1), len(unique)


def evaluate(gt: MOTData, result: MOTData, threshold: float = 0.5) -> dict[str, float]:
    """HOTA, MOTA, IDF1, ID switches, FP, FN, MT, ML of ``result`` against ``gt``.

    Ground-truth rows with confidence 0 (the MOTChallenge "ignore" mark) are left out.
    TrackEval's metric classes do the counting; this function only lays out the data
    (dense ids, per-frame IoU matrices) the way its MOTChallenge loader does.
    """
    try:
        from trackeval.metrics import CLEAR, HOTA, Identity
    except ImportError:
        raise MissingDependencyError("MOT metrics", "trackeval", "eval") from None
    check_unique_ids(gt, "ground truth")
    check_unique_ids(result, "tracks")
    gt = gt.subset(gt.conf > 0)
    gt_ids, num_gt_ids = _dense_ids(gt.ids)
    tr_ids, num_tr_ids = _dense_ids(result.ids)
    first = int(min(gt.frame_range[0], result.frame_range[0] if len(result) else gt.frame_range[0]))
    last = int(max(gt.frame_range[1], result.frame_range[1] if len(result) else gt.frame_range[1]))
    data = {"num_timesteps": last - first + 1, "num_gt_ids": num_gt_ids,
            "num_tracker_ids": num_tr_ids, "num_gt_dets": len(gt), "num_tracker_dets": len(result),
            "gt_ids": [], "tracker_ids": [], "similarity_scores": []}
    for frame in range(first, last + 1):
        g, r = gt.frames == frame, result.frames == frame
        data["gt_ids"].append(gt_ids[g])
        data["tracker_ids"].append(tr_ids[r])
        data["similarity_scores"].append(box_iou(gt.boxes[g][:, None], result.boxes[r][None]))
    config = {"THRESHOLD": threshold, "PRINT_CONFIG": False}
    out = {}
    for metric in (HOTA({"PRINT_CONFIG": False}), CLEAR(config), Identity(config)):
        out.update(metric.eval_sequence(data))
    return {"HOTA": float(np.mean(out["HOTA"])), "MOTA": float(out["MOTA"]),
            "IDF1": float(out["IDF1"]), "IDSW": int(out["IDSW"]), "FP": int(out["CLR_FP"]),
            "FN": int(out["CLR_FN"]), "MT": int(out["MT"]), "ML": int(out["ML"])}
