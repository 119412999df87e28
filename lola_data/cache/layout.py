"""Where the sampling cache lives and how it is told apart from a stale one.

`STORE/<name>/lola/cache/`:
  manifest.json            what was built, how, from which files (size, times, CRC-32C:
                           cache/freshness.py), the normalization stats of state and action
                           as they were then, and the CRCs of headers and small files
  verified.json            source files verified by content under new times (freshness.py)
  episodes.npy             int64 [E, 2]: first global frame row and length of each episode
  state.npy, action.npy    float32 [F, D] (raw, unnormalized), F = frames of the dataset
  task_index.npy           int32 [F]
  action_commanded.npy     bool [F, Da], only for datasets with `action.commanded` (False: a held value)
  <camera>.<size>.u8.npy   uint8 [F, 3, size, size], channel-first, memory-mapped   (format "raw")
  <camera>.<size>.jpg      concatenated JPEGs + <camera>.<size>.jpg.idx.npy offsets [F + 1] (format "jpeg")
  <camera>.stats.npy       float64 [F, 3]: the doctor's per-frame mean, std and change of the
                           camera's smallest rendition (cache/frame_stats.py)
  <file>.crc32c.npy        uint32 CRC-32C per piece of <file>: per frame of a frame file, per
                           episode of a numeric array (cache/checksums.py)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from lola_data.store import layout as store_layout

CACHE_DIR = f"{store_layout.SIDECAR_DIR}/cache"
MANIFEST = "manifest.json"
VERSION = 5  # bumped whenever the files or manifest change
FORMATS = ("raw", "jpeg")
COMMANDED_KEY = "action.commanded"
COMMANDED_FILE = "action_commanded.npy"


@dataclass(frozen=True)
class CacheOptions:
    """What to pre-render. Defaults are the measured choice (docs/stream.md): current views as
    JPEG (one 224 decode per view per sample), history frames raw (25 memory copies per sample)."""

    image_size: int = 224
    image_format: str = "jpeg"
    history_size: int = 112
    history_format: str = "raw"
    history_cameras: tuple[str, ...] | None = None  # cameras that get a history rendition; None: all
    resize: str = "stretch"
    jpeg_quality: int = 90

    def renditions(self, camera: str) -> dict[int, str]:
        out = {self.image_size: self.image_format}
        if self.history_cameras is None or camera in self.history_cameras:
            out[self.history_size] = self.history_format
        return out

    def to_json(self) -> dict:
        d = asdict(self)
        d["history_cameras"] = list(self.history_cameras) if self.history_cameras is not None else None
        return d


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


def rebuild_command(dataset_root: Path, options: dict | None = None, *, repair: bool = False) -> str:
    """The `cache build` command that rebuilds this dataset's cache with the options it had
    (`repair`: that re-renders only its damaged episodes)."""
    parts = ["lola-data cache build", str(dataset_root.parent), "--datasets", dataset_root.name,
             "--verify" if repair else "--force"]
    default = CacheOptions().to_json()
    for key, value in (options or {}).items():
        if key in default and value != default[key]:
            flag = "--" + key.replace("_", "-")
            parts += [flag, ",".join(value) if isinstance(value, list) else str(value)]
    return " ".join(parts)
