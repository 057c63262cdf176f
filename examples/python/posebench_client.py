#!/usr/bin/env python3
"""Reference client of the posebench process protocol, written against the posebench SDK.

Run by posebench as `--predictor "exec:python3 examples/python/posebench_client.py"`, or as a
long-lived server with `python3 examples/python/posebench_client.py --tcp PORT` and
`--predictor tcp:127.0.0.1:PORT` (port 0 picks a free port and prints it on the first line). Or
from Python: `posebench.run("suites/smoke.toml", DepthBaseline(), out="runs/mine")`.

The model is a depth-only baseline: back-project the masked depth, trim outliers, and fit a box
whose up axis is the world up direction and whose other axes come from a 2D PCA of the points on
the ground plane. Replace `DepthBaseline.predict` with your model; the SDK does the rest.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List

import numpy as np

try:
    import posebench
except ImportError:  # run from a source checkout without the wheel installed: the SDK's sources
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python"))
    import posebench


def fit_box(points: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box around camera-frame `points` with its y axis along `up`: (R, t_m, size_m)."""
    med = np.median(points, axis=0)
    d = np.linalg.norm(points - med, axis=1)
    mad = np.median(np.abs(d - np.median(d)))
    pts = points[d <= np.median(d) + 3 * 1.4826 * mad + 0.01]
    # Ground-plane basis and a 2D PCA for the horizontal axes.
    helper = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(up, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    flat = np.stack([pts @ e1, pts @ e2], axis=1)
    w, vecs = np.linalg.eigh(np.cov((flat - flat.mean(axis=0)).T))
    major = vecs[:, np.argmax(w)]
    x_axis = major[0] * e1 + major[1] * e2
    z_axis = np.cross(x_axis, up)
    if z_axis @ (-pts.mean(axis=0)) < 0:  # front (+z) towards the camera
        x_axis, z_axis = -x_axis, -z_axis
    rot = np.stack([x_axis, up, z_axis], axis=1)
    local = (pts - pts.mean(axis=0)) @ rot
    lo, hi = local.min(axis=0), local.max(axis=0)
    center = pts.mean(axis=0) + rot @ ((lo + hi) / 2)
    return rot, center, np.maximum(hi - lo, 0.005)


class DepthBaseline(posebench.Predictor):
    """Masked depth → an upright box (needs depth and masks only: RGB is never decoded)."""

    name = "numpy-reference-client"

    def predict(self, frame: posebench.Frame) -> List[posebench.Estimate]:
        out = []
        for obj in frame.objects:
            points = frame.points_m(obj.mask)
            if len(points) < 30:
                frame.decline(obj.instance_id, f"{len(points)} valid depth points under the mask")
                continue
            r, t, size = fit_box(points, frame.up_camera)
            out.append(posebench.Estimate(obj.instance_id, r, t, size, score=min(1.0, len(points) / 400.0)))
        return out


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--tcp":
        posebench.serve(DepthBaseline(), tcp=int(sys.argv[2]))
    else:
        posebench.serve(DepthBaseline())
