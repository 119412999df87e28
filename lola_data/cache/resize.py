"""Square renditions of camera frames under the spec's resize policy."""

from __future__ import annotations

import cv2
import numpy as np

POLICIES = ("stretch", "pad", "crop")  # squash to square / letterbox / centre crop


def fit(img: np.ndarray, size: int, policy: str) -> np.ndarray:
    """uint8 HWC image -> uint8 [size, size, 3].

    stretch: squash to a square (what Octo and OpenVLA do); pad: keep the aspect ratio and
    letterbox with black; crop: keep the aspect ratio and cut the centre square.
    """
    h, w = img.shape[:2]
    if policy == "crop":
        side = min(h, w)
        top, left = (h - side) // 2, (w - side) // 2
        img, h, w = img[top:top + side, left:left + side], side, side
    if policy == "pad" and h != w:
        scale = size / max(h, w)
        nh, nw = max(1, round(h * scale)), max(1, round(w * scale))
        out = np.zeros((size, size, 3), np.uint8)
        top, left = (size - nh) // 2, (size - nw) // 2
        out[top:top + nh, left:left + nw] = _resize(img, nw, nh)
        return out
    return _resize(img, size, size)


def _resize(img: np.ndarray, w: int, h: int) -> np.ndarray:
    if img.shape[1] == w and img.shape[0] == h:
        return np.ascontiguousarray(img)
    shrinking = w * h < img.shape[0] * img.shape[1]
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR)
