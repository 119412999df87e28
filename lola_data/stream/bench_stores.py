"""The stores `lola-data bench` measures on, generated once under `--out` and reused.

"synthetic" is the flat scene of lola_data/synthetic.py (a lower bound on decode and bytes);
"realistic" is the same scene with a static surface texture and per-frame sensor noise, so
AV1, JPEG and page-cache traffic behave like camera footage. Both are 3 cameras, AV1 at
LeRobot's defaults, 10 fps, written through our writer; the sampling cache is built separately
so that its cost can be measured.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from lola_data import synthetic
from lola_data.store import DatasetSchema, DatasetWriter, episode_key

DATASET = "bench_arm"
KINDS = ("synthetic", "realistic")
NOISE_SIGMA = 4.0  # grey levels: a small sensor's noise in good light
TEXTURE_AMPLITUDE = 18.0


@dataclass(frozen=True)
class BenchStore:
    kind: str
    episodes: int
    length: int
    height: int = 224
    width: int = 224

    def root(self, out: Path) -> Path:
        return out / f"store-{self.kind}-{self.episodes}x{self.length}-{self.height}x{self.width}"

    @property
    def frames(self) -> int:
        return self.episodes * self.length


def _texture(camera: int, h: int, w: int) -> np.ndarray:
    """A fixed surface texture per camera: blotches (low frequencies) plus fine grain."""
    rng = np.random.default_rng([7, camera])
    coarse = cv2.resize(rng.normal(0, 1, (max(2, h // 16), max(2, w // 16), 3)).astype(np.float32), (w, h),
                        interpolation=cv2.INTER_CUBIC)
    fine = rng.normal(0, 0.5, (h, w, 3)).astype(np.float32)
    return TEXTURE_AMPLITUDE * (coarse + fine)


def roughen(frames: np.ndarray, camera: int, episode: int) -> np.ndarray:
    """Texture and per-frame Gaussian sensor noise over flat synthetic frames [T, H, W, 3]."""
    rng = np.random.default_rng([11, camera, episode])
    out = frames.astype(np.float32) + _texture(camera, *frames.shape[1:3])
    out += rng.normal(0, NOISE_SIGMA, out.shape).astype(np.float32)
    return np.clip(out, 0, 255).astype(np.uint8)


def write_store(spec: BenchStore, out: Path) -> Path:
    """The store's root (written unless already complete; an interrupted write resumes)."""
    store = spec.root(out)
    if (store / DATASET / "meta" / "info.json").exists():
        return store
    scene = synthetic.SyntheticSpec(height=spec.height, width=spec.width)
    schema = DatasetSchema(fps=scene.fps, features=scene.features(), robot_type="synthetic_arm")
    print(f"writing the {spec.kind} benchmark store: {spec.episodes} episodes x {spec.length} frames, "
          f"3 cameras {spec.height}x{spec.width} AV1", flush=True)
    with DatasetWriter(store, DATASET, schema) as w:
        for e in range(spec.episodes):
            if w.done(episode_key(e)):
                continue
            cols, task = synthetic.episode(scene, 0, e, spec.length)
            if spec.kind == "realistic":
                for c, cam in enumerate(scene.cameras):
                    key = f"observation.images.{cam}"
                    cols[key] = roughen(cols[key], c, e)
            w.add_episode(episode_key(e), cols, task)
    return store
