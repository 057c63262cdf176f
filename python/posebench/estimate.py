"""What a predictor returns: a 9-DoF box per object, checked here before it is sent.

The checks are the harness's own (a rotation to 1e-6, finite translation, positive finite size,
finite score), so that a wrong estimate fails in Python with the field and value named instead of
arriving as an "invalid prediction". One convenience: a rotation within 1e-3 of orthonormal (what
float32 arithmetic leaves) is projected onto the nearest rotation (SVD) before the check; a matrix
that is already a rotation to 1e-9 is sent unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Collection, Dict, Optional

import numpy as np
import numpy.typing as npt

#: The harness's tolerance on RᵀR − I and det R − 1 (posebench_core::ROTATION_TOLERANCE).
ROTATION_TOLERANCE = 1e-6
#: Deviations up to this are taken for rounding and projected onto SO(3).
PROJECT_BELOW = 1e-3


class EstimateError(ValueError):
    """An estimate that posebench would reject; the message names the instance, field and value."""


@dataclass
class Estimate:
    """A pose and box of one object in the camera frame.

    `R` (3x3) and `t_m` (3,) are `camera_from_object`: x_cam = R @ x_obj + t_m, with t_m the centre
    of the object's box in metres; `size_m` (3,) the box's full side lengths along the object's x, y
    and z (y up in the category's canonical pose); `score` a confidence (default 1).
    """

    instance_id: int
    R: Any
    t_m: Any
    size_m: Any
    score: float = 1.0

    def to_message(self, asked: Optional[Collection[int]] = None) -> Dict[str, Any]:
        """The checked reply entry (raises EstimateError)."""
        who = f"estimate for instance {self.instance_id!r}"
        if isinstance(self.instance_id, bool) or not isinstance(self.instance_id, (int, np.integer)):
            raise EstimateError(f"{who}: instance_id must be an int, got {type(self.instance_id).__name__}")
        iid = int(self.instance_id)
        if asked is not None and iid not in asked:
            raise EstimateError(f"{who}: instance {iid} was not asked for (asked: {sorted(asked)})")
        r = _array(who, "R", self.R, (3, 3))
        t = _array(who, "t_m", self.t_m, (3,))
        size = _array(who, "size_m", self.size_m, (3,))
        r = _rotation(who, r)
        if np.any(size <= 0):
            raise EstimateError(f"{who}: size_m {size.tolist()} must be positive (metres)")
        try:
            score = float(self.score)
        except (TypeError, ValueError) as e:
            raise EstimateError(f"{who}: score {self.score!r} is not a number") from e
        if not np.isfinite(score):
            raise EstimateError(f"{who}: score {score} is not finite")
        return {"instance_id": iid, "R": r.tolist(), "t_m": t.tolist(), "size_m": size.tolist(), "score": score}


def _array(who: str, name: str, value: Any, shape: tuple[int, ...]) -> npt.NDArray[np.float64]:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise EstimateError(f"{who}: {name} is not numeric: {value!r}") from e
    if a.shape != shape:
        raise EstimateError(f"{who}: {name} has shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        raise EstimateError(f"{who}: {name} {a.tolist()} is not finite")
    return a


def _deviation(r: npt.NDArray[np.float64]) -> float:
    return float(max(np.abs(r.T @ r - np.eye(3)).max(), abs(np.linalg.det(r) - 1.0)))


def _rotation(who: str, r: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    dev = _deviation(r)
    if dev <= 1e-9:
        return r
    if dev <= PROJECT_BELOW:
        u, _, vt = np.linalg.svd(r)
        p = u @ vt
        if np.linalg.det(p) > 0:
            return np.asarray(p)
    if np.linalg.det(r) < 0:
        raise EstimateError(f"{who}: R has determinant {np.linalg.det(r):.6g} (a reflection, not a rotation): {r.tolist()}")
    raise EstimateError(
        f"{who}: R is not a rotation (RᵀR − I or det R − 1 off by {dev:.3g}; "
        f"tolerance {ROTATION_TOLERANCE:g}, projected when under {PROJECT_BELOW:g}): {r.tolist()}"
    )
