"""OpenVLA's LIBERO cleaning (`experiments/robot/libero/regenerate_libero_dataset.py` and its
RLDS builder), as options of `convert libero`:

- drop no-op actions: a step whose movement (the first six action dims) has L2 norm below the
  threshold (OpenVLA: 1e-4) and whose gripper command equals that of the previous *kept* step
  (the first step: the norm alone); its frame and action are removed from the episode.
- rotate 180 degrees: the release renders images upside down; OpenVLA and openpi flip both
  axes (`img[::-1, ::-1]`).
- resize: to N x N pixels (OpenVLA re-renders at 256; resizing the 128 release is the offline
  stand-in), with area interpolation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from lola_data.mixture.filters import OPENVLA_NOOP_THRESHOLD, noop_mask  # noqa: F401  (one rule for both)


@dataclass(frozen=True)
class Cleaning:
    drop_noops: float | None = None  # the threshold; None keeps every step
    rotate_180: bool = False
    resize: int | None = None

    def to_json(self) -> dict:
        return asdict(self)


def clean_images(frames: np.ndarray, cleaning: Cleaning) -> np.ndarray:
    """uint8 [T, H, W, 3] rotated and resized as asked (a new contiguous array)."""
    if cleaning.rotate_180:
        frames = frames[:, ::-1, ::-1]
    if cleaning.resize and frames.shape[1:3] != (cleaning.resize, cleaning.resize):
        size = (cleaning.resize, cleaning.resize)
        frames = np.stack([cv2.resize(np.ascontiguousarray(f), size, interpolation=cv2.INTER_AREA) for f in frames])
    return np.ascontiguousarray(frames)
