"""Where the sampling cache lives and how it is told apart from a stale one.

`STORE/<name>/lola/cache/`:
  manifest.json            what was built, from which snapshot of the dataset, and how
  episodes.npy             int64 [E, 2]: first global frame row and length of each episode
  state.npy, action.npy    float32 [F, D] (raw, unnormalized), F = frames of the dataset
  task_index.npy           int32 [F]
  <camera>.<size>.u8.npy   uint8 [F, 3, size, size], channel-first, memory-mapped   (format "raw")
  <camera>.<size>.jpg      concatenated JPEGs + <camera>.<size>.jpg.idx.npy offsets [F + 1] (format "jpeg")
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from lola_data.store import layout as store_layout

CACHE_DIR = f"{store_layout.SIDECAR_DIR}/cache"
MANIFEST = "manifest.json"
VERSION = 1
FORMATS = ("raw", "jpeg")
DEFAULT_FORMATS = {224: "jpeg", 112: "raw"}  # measured choice, see docs/stream.md
DEFAULT_JPEG_QUALITY = 90


def cache_dir(dataset_root: Path) -> Path:
    return dataset_root / CACHE_DIR


def raw_path(cache: Path, camera: str, size: int) -> Path:
    return cache / f"{camera}.{size}.u8.npy"


def jpeg_paths(cache: Path, camera: str, size: int) -> tuple[Path, Path]:
    return cache / f"{camera}.{size}.jpg", cache / f"{camera}.{size}.jpg.idx.npy"


def camera_name(feature_key: str) -> str:
    """observation.images.primary -> primary (other visual keys keep their full name)."""
    prefix = "observation.images."
    return feature_key[len(prefix):] if feature_key.startswith(prefix) else feature_key


def fingerprint(dataset_root: Path) -> str:
    """Identifies one sealed snapshot: every seal adds an episodes file and rewrites info.json."""
    h = hashlib.sha1()
    info = dataset_root / store_layout.INFO_PATH
    h.update(info.read_bytes())
    for p in sorted((dataset_root / "meta" / "episodes").glob("*/*.parquet")):
        h.update(f"{p.relative_to(dataset_root)}:{os.path.getsize(p)}".encode())
    return h.hexdigest()[:16]
