"""Per-frame camera statistics, computed by the cache build from the frames it renders anyway.

The doctor's camera checks (black, blown-out, flat, frozen) are rules on three numbers per frame
and camera: mean brightness, pixel standard deviation, and the mean absolute difference from the
episode's frame before. The build has every frame's renditions in memory as it writes them, so it
takes the numbers there and stores them as one small array per camera, `<camera>.stats.npy`,
float64 [F, 3] (24 bytes a frame beside a 37 KB raw frame), with a CRC per episode's rows like
the numeric arrays (checksums.py).

Which pixels: the green plane (the channel nearest luminance, 0.59 of Rec. 601 luma; a black,
blown-out, flat or repeated frame is that in green too) of the camera's smallest raw rendition on
a 1-in-(size // 28) grid, about 28 x 28 pixels; a camera with no raw rendition uses its smallest
JPEG rendition's pixels as rendered, before they are encoded. Raw renditions store the rendered
pixels unchanged, so the numbers are the ones read back from the raw file would give.

Rejected: computing them at doctor time from the stored renditions, as the doctor first did. It
read 12.5 KB per frame and camera (or decoded a JPEG at 1/8 scale), 74 CPU-ms per 10,000 frames
per camera, over twice the doctor's whole budget; at build time the pixels are already in memory
and the sums cost a few microseconds a frame (docs/benchmarks.md, "Doctor").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

GRID = 28  # pixels per side that the statistics are taken on
GREEN = 1  # the green channel of an RGB frame
COLUMNS = ("mean", "std", "diff")  # in [0, 1]; diff is 0 on each episode's first frame


def path(cache: Path, camera: str) -> Path:
    return cache / f"{camera}.stats.npy"


def source_size(renditions: dict[int, str]) -> int:
    """The rendition whose pixels are measured: the smallest raw one, else the smallest."""
    raw = [s for s, fmt in renditions.items() if fmt == "raw"]
    return min(raw) if raw else min(renditions)


def describe(renditions: dict[int, str]) -> str:
    """What the numbers were taken on, in a few words (the doctor's findings quote it)."""
    size = source_size(renditions)
    return f"{size} raw" if renditions[size] == "raw" else f"{size} px before JPEG"


def episode_stats(frames: np.ndarray) -> np.ndarray:
    """uint8 [K, H, W, 3] frames of one episode (one rendition) -> float64 [K, 3] (COLUMNS).

    Exact integer sums on the pixels as they are, cheaper than converting them to floats."""
    step = max(1, frames.shape[1] // GRID)
    x = np.ascontiguousarray(frames[:, ::step, ::step, GREEN]).reshape(len(frames), -1)
    n = x.shape[1]
    total = x.sum(axis=1, dtype=np.int64)
    small = x.astype(np.int16)
    squares = np.square(small, dtype=np.int32).sum(axis=1, dtype=np.int64)
    out = np.zeros((len(frames), 3))
    out[:, 0] = total / (255.0 * n)
    out[:, 1] = np.sqrt(np.maximum(squares / n - (total / n) ** 2, 0)) / 255.0
    out[1:, 2] = np.abs(small[1:] - small[:-1]).sum(axis=1, dtype=np.int64) / (255.0 * n)
    return out
