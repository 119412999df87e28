"""Why the sampling cache stores what it stores, and what frames cost on disk (docs/stream.md,
docs/scale.md): bytes per frame and read time of raw uint8 and JPEG q90 at 112 and 224, and
bytes per frame of the store's AV1 video at 224x224 and 480x640.

    .venv/bin/python benchmarks/bench_cache_formats.py

Frame sets: the synthetic scene (clean, and with uniform 0-20 sensor noise), and, when the
shared fixtures are present, the real BridgeData V2 sample's image_0 (64x64, upscaled). One
thread; read times are per call, averaged.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from lola_data import synthetic
from lola_data.cache.resize import fit
from lola_data.store.video import VideoEncoding, encode_segment

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from shared_fixtures import shared_fixtures  # noqa: E402

try:
    BRIDGE = shared_fixtures() / "rlds" / "bridge_dataset" / "1.0.0"
except FileNotFoundError:
    BRIDGE = None  # the real frames are optional here
cv2.setNumThreads(1)


def frame_sets() -> dict[str, np.ndarray]:
    cols, _ = synthetic.episode(synthetic.SyntheticSpec(), 0, 0, 100)
    clean = cols["observation.images.primary"]
    noise = np.random.default_rng(0).integers(0, 20, clean.shape, dtype=np.uint8)
    sets = {"synthetic": clean, "synthetic + noise": cv2.add(clean, noise)}
    if BRIDGE is not None and BRIDGE.exists():
        import tensorflow_datasets as tfds

        from converters.oxe.tfrecord import read_records

        features = tfds.builder_from_directory(str(BRIDGE)).info.features
        shard = BRIDGE / "bridge_dataset-train.tfrecord-00000-of-00001"
        sets["Bridge (real, 64x64 upscaled)"] = np.stack(
            [s["observation"]["image_0"] for p in read_records(shard)
             for s in features.deserialize_example_np(p)["steps"]])
    return sets


def jpeg(frames: np.ndarray) -> tuple[float, float]:
    encs = [cv2.imencode(".jpg", cv2.cvtColor(f, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])[1] for f in frames]
    t = time.perf_counter()
    for e in encs:
        cv2.imdecode(e, cv2.IMREAD_COLOR_RGB)
    return float(np.mean([len(e) for e in encs])), (time.perf_counter() - t) / len(encs) * 1e3


def raw_gather(frames: np.ndarray, k: int = 25, reads: int = 400) -> float:
    """ms to gather k random channel-first frames from a memory-mapped .npy (page cache warm)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "f.npy"
        np.save(path, np.ascontiguousarray(frames.transpose(0, 3, 1, 2)))
        mm = np.load(path, mmap_mode="r")
        out = np.empty((k, *mm.shape[1:]), np.uint8)
        rng = np.random.default_rng(0)
        np.take(mm, rng.integers(0, len(mm), k), axis=0, out=out)
        t = time.perf_counter()
        for _ in range(reads):
            np.take(mm, rng.integers(0, len(mm), k), axis=0, out=out)
        return (time.perf_counter() - t) / reads * 1e3


def av1_bytes(frames: np.ndarray, fps: int = 10) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "v.mp4"
        encode_segment(frames, path, fps, VideoEncoding())
        return path.stat().st_size / len(frames)


def main() -> None:
    print("| frames | size | raw bytes | raw: 25 frames gathered (ms) | JPEG q90 bytes | JPEG decode (ms/frame) |")
    print("|---|---|---|---|---|---|")
    for name, frames in frame_sets().items():
        for size in (112, 224):
            resized = np.stack([fit(f, size, "stretch") for f in frames])
            b, ms = jpeg(resized)
            print(f"| {name} | {size} | {resized[0].nbytes} | {raw_gather(resized):.3f} | {b:,.0f} | {ms:.3f} |")
    print()
    print("| store video (AV1, LeRobot defaults: GOP 2, CRF 30) | bytes per camera-frame |")
    print("|---|---|")
    for h, w in ((224, 224), (480, 640)):
        cols, _ = synthetic.episode(synthetic.SyntheticSpec(cameras=("primary",), height=h, width=w), 0, 0, 100)
        print(f"| synthetic scene, {w}x{h} | {av1_bytes(cols['observation.images.primary']):,.0f} |")


if __name__ == "__main__":
    main()
