"""What a predictor receives: one camera frame and the objects to estimate, as numpy arrays.

Arrays are read from the frame files posebench wrote only when first asked for (a depth-only model
never decodes the RGB image) and then kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Mapping, Optional, Tuple

import numpy as np
import numpy.typing as npt

from ._png import read_png


class FrameError(ValueError):
    """A `predict` message that lacks a field or holds a wrong value (the message names both)."""


def _get(msg: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in msg:
        raise FrameError(f"{where}: missing field {key!r}")
    return msg[key]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention: pixel centres at integer coordinates)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> npt.NDArray[np.float64]:
        """The 3x3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_message(cls, m: Mapping[str, Any]) -> "Intrinsics":
        try:
            return cls(int(m["width"]), int(m["height"]), float(m["fx"]), float(m["fy"]), float(m["cx"]), float(m["cy"]))
        except (KeyError, TypeError, ValueError) as e:
            raise FrameError(f"intrinsics: {e!r} in {dict(m)}") from e


@dataclass(frozen=True)
class SequenceInfo:
    """Where a frame sits in a sequence (protocol extension `tracking` 1): the frames of one sequence
    arrive in order, `frame_index` 0 first, so a predictor may keep state between them (and should
    drop it when `frame_index` is 0). The camera moves between frames; the scene does not."""

    id: str
    frame_index: int
    frames: int
    timestamp_s: float

    @classmethod
    def from_message(cls, m: Mapping[str, Any], where: str) -> "SequenceInfo":
        try:
            return cls(str(m["id"]), int(m["frame_index"]), int(m["frames"]), float(m["timestamp_s"]))
        except (KeyError, TypeError, ValueError) as e:
            raise FrameError(f"{where}: sequence {m!r}: {e!r}") from e


@dataclass
class ObjectQuery:
    """One object to estimate: its instance id, its category (free text), its box in the image and
    its visible mask as the segmenter found it."""

    instance_id: int
    category: str
    bbox_xywh: Tuple[int, int, int, int]
    mask_path: Path
    _mask: Optional[npt.NDArray[np.bool_]] = field(default=None, repr=False)

    @property
    def mask(self) -> npt.NDArray[np.bool_]:
        """The visible mask, (H, W) bool."""
        if self._mask is None:
            self._mask = read_png(self.mask_path).astype(np.uint8) > 127
        return self._mask


@dataclass
class Frame:
    """One camera frame of a scene.

    `rgb` is (H, W, 3) uint8, `depth_m` (H, W) float32 z-depth in metres (0 = no data, after the
    run's depth-sensor model), `world_from_camera` a 4x4 float64 transform (x_world = T @ x_cam; the
    camera frame is OpenCV's: x right, y down, z forward). Ground truth is never in a frame.
    `sequence` is set for the frames of a sequence suite (tracking mode), `None` otherwise.
    """

    request_id: int
    scene_id: str
    view: str
    intrinsics: Intrinsics
    world_from_camera: npt.NDArray[np.float64]
    objects: List[ObjectQuery]
    rgb_path: Path
    depth_path: Path
    sequence: Optional[SequenceInfo] = None
    _rgb: Optional[npt.NDArray[np.uint8]] = field(default=None, repr=False)
    _depth: Optional[npt.NDArray[np.float32]] = field(default=None, repr=False)
    declined: List[Tuple[int, str]] = field(default_factory=list, repr=False)

    def decline(self, instance_id: int, reason: str) -> None:
        """Says why an object of this frame gets no estimate; posebench records the reason as the
        object's failure (otherwise: "no prediction for this instance")."""
        self.declined.append((int(instance_id), str(reason)))

    @property
    def rgb(self) -> npt.NDArray[np.uint8]:
        """The colour image, (H, W, 3) uint8."""
        if self._rgb is None:
            image = read_png(self.rgb_path)
            if image.ndim != 3 or image.shape[2] < 3:
                raise FrameError(f"{self.rgb_path}: expected an RGB image, got shape {image.shape}")
            self._rgb = np.ascontiguousarray(image[:, :, :3]).astype(np.uint8, copy=False)
        return self._rgb

    @property
    def depth_m(self) -> npt.NDArray[np.float32]:
        """The depth image, (H, W) float32 metres, 0 where the sensor has no value."""
        if self._depth is None:
            depth = np.load(self.depth_path)
            if depth.shape != (self.intrinsics.height, self.intrinsics.width):
                raise FrameError(f"{self.depth_path}: shape {depth.shape}, expected {(self.intrinsics.height, self.intrinsics.width)}")
            self._depth = depth.astype(np.float32, copy=False)
        return self._depth

    @property
    def up_camera(self) -> npt.NDArray[np.float64]:
        """World up (+z of the world) in the camera frame, a unit 3-vector."""
        return np.asarray(self.world_from_camera[:3, :3].T @ np.array([0.0, 0.0, 1.0]))

    def points_m(self, mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.float64]:
        """The camera-frame points (N, 3) of the pixels under `mask` that have depth."""
        depth = self.depth_m
        v, u = np.nonzero(mask & (depth > 0))
        z = depth[v, u].astype(np.float64)
        k = self.intrinsics
        return np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=1)

    @classmethod
    def from_message(cls, msg: Mapping[str, Any]) -> "Frame":
        """Builds a frame from a `predict` message (docs/protocol.md)."""
        where = f"predict {msg.get('id', '?')}"
        wfc = _get(msg, "world_from_camera", where)
        try:
            r = np.asarray(wfc["R"], dtype=np.float64)
            t = np.asarray(wfc["t_m"], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as e:
            raise FrameError(f"{where}: world_from_camera {wfc!r}: {e!r}") from e
        if r.shape != (3, 3) or t.shape != (3,):
            raise FrameError(f"{where}: world_from_camera has R of shape {r.shape} and t_m of shape {t.shape}")
        world_from_camera = np.eye(4)
        world_from_camera[:3, :3] = r
        world_from_camera[:3, 3] = t
        objects = []
        for i, o in enumerate(_get(msg, "objects", where)):
            w = f"{where}: objects[{i}]"
            bbox = _get(o, "bbox_xywh", w)
            if len(bbox) != 4:
                raise FrameError(f"{w}: bbox_xywh {bbox!r} is not 4 numbers")
            objects.append(
                ObjectQuery(
                    instance_id=int(_get(o, "instance_id", w)),
                    category=str(_get(o, "category", w)),
                    bbox_xywh=(int(bbox[0]), int(bbox[1]), int(bbox[2]), int(bbox[3])),
                    mask_path=Path(_get(o, "mask_png", w)),
                )
            )
        return cls(
            request_id=int(_get(msg, "id", where)),
            scene_id=str(_get(msg, "scene_id", where)),
            view=str(_get(msg, "view", where)),
            intrinsics=Intrinsics.from_message(_get(msg, "intrinsics", where)),
            world_from_camera=world_from_camera,
            objects=objects,
            rgb_path=Path(_get(msg, "rgb_png", where)),
            depth_path=Path(_get(msg, "depth_npy", where)),
            sequence=SequenceInfo.from_message(msg["sequence"], where) if msg.get("sequence") is not None else None,
        )
