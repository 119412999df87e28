"""Builders shared by the tests: small datasets written through the real writer (no mocks)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet, episode_key

FPS = 10


def small_features(video: bool = True, image: bool = True, size: int = 64) -> FeatureSet:
    spec = {
        "observation.state": {"dtype": "float32", "shape": [3], "names": ["x", "y", "gripper_width"]},
        "action": {"dtype": "float32", "shape": [2], "names": ["dx", "dy"]},
        "observation.reward": {"dtype": "float32", "shape": [1], "names": None},
    }
    if video:
        spec["observation.images.primary"] = {"dtype": "video", "shape": [size, size, 3]}
    if image:
        spec["observation.images.wrist"] = {"dtype": "image", "shape": [32, 32, 3]}
    return FeatureSet.from_dict(spec)


def small_episode(features: FeatureSet, seed: int, index: int, length: int) -> tuple[dict, list[str]]:
    """A deterministic episode whose images are smooth (so lossy video stays close)."""
    rng = np.random.default_rng([seed, index])
    cols: dict = {
        "observation.state": rng.normal(size=(length, 3)).astype(np.float32),
        "action": rng.normal(size=(length, 2)).astype(np.float32),
        "observation.reward": rng.random(length).astype(np.float32),
    }
    for f in features.user:
        if f.is_visual:
            h, w = f.shape[:2]
            yy, xx = np.mgrid[0:h, 0:w]
            frames = np.empty((length, h, w, 3), np.uint8)
            for t in range(length):
                frames[t, ..., 0] = 128 + 100 * np.sin(xx / 9.0 + t * 0.3 + index)
                frames[t, ..., 1] = 128 + 100 * np.cos(yy / 11.0 - t * 0.2)
                frames[t, ..., 2] = (index * 40 + t * 11) % 256
            cols[f.key] = frames
    tasks = [f"task {index % 3}"] * (length // 2) + [f"subtask {index % 2}"] * (length - length // 2)
    return cols, tasks


def write_dataset(store: Path, name: str, schema: DatasetSchema, lengths: list[int], seed: int = 0,
                  first: int = 0) -> None:
    with DatasetWriter(store, name, schema) as w:
        for i, length in enumerate(lengths, start=first):
            cols, tasks = small_episode(schema.features, seed, i, length)
            w.add_episode(episode_key(i), cols, tasks)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else 10 * np.log10(255.0 ** 2 / mse)
