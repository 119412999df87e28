"""Deterministic benchmark frames, importable from both venvs (numpy only).

A disc moves over a shaded table in each camera's view: content that compresses like real
footage (smooth areas, one moving object), not like noise.
"""

from __future__ import annotations

import numpy as np

CAMERAS = ("primary", "secondary", "wrist")


def episode_frames(episode: int, length: int, size: int = 224) -> dict[str, np.ndarray]:
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    t = np.linspace(0, 1, length, dtype=np.float32)
    rng = np.random.default_rng(episode)
    start, goal = rng.uniform(0.2, 0.8, 2), rng.uniform(0.2, 0.8, 2)
    out = {}
    for c, cam in enumerate(CAMERAS):
        base = (np.array([90, 120, 160], np.float32) * (0.6 + 0.4 * (yy / size))[..., None]) * (1 - 0.15 * c)
        cx = (start[0] + (goal[0] - start[0]) * t) * size
        cy = (start[1] + (goal[1] - start[1]) * t) * size
        disc = (xx[None] - cx[:, None, None]) ** 2 + (yy[None] - cy[:, None, None]) ** 2 < (size / 10) ** 2
        frames = np.broadcast_to(base, (length, size, size, 3)).copy()
        frames[disc] = (220, 40, 40)
        out[cam] = frames.astype(np.uint8)
    return out


def episode_vectors(episode: int, length: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(10_000 + episode)
    return rng.normal(size=(length, 8)).astype(np.float32), rng.normal(size=(length, 7)).astype(np.float32)
