"""Reading the sampling cache: frames by global frame row, numeric columns as arrays.

Opening costs O(episodes): memory maps and one open file per JPEG stream, created lazily.
Reads use `pread`, so a forked DataLoader worker can share inherited descriptors safely; a
spawned one re-opens them (see `__setstate__`). Handles are bounded by cameras x sizes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np

from lola_data.cache import layout
from lola_data.errors import StoreError

cv2.setNumThreads(1)  # one decode per call; parallelism comes from DataLoader workers


class SampleCache:
    def __init__(self, dataset_root: str | Path, *, check_fresh: bool = True):
        self.root = Path(dataset_root)
        self.dir = layout.cache_dir(self.root)
        path = self.dir / layout.MANIFEST
        hint = f"run `lola-data cache build {self.root.parent}`"
        if not path.exists():
            raise StoreError(f"{self.root}: no sampling cache; {hint}")
        self.manifest = json.loads(path.read_text())
        if self.manifest.get("version") != layout.VERSION:
            raise StoreError(f"{self.dir}: cache version {self.manifest.get('version')} is not {layout.VERSION}; {hint}")
        if check_fresh and self.manifest["fingerprint"] != layout.fingerprint(self.root):
            raise StoreError(f"{self.dir}: the cache describes an older snapshot of the dataset; {hint}")
        self.episodes = np.load(self.dir / "episodes.npy")
        self.options = self.manifest["options"]
        self.cameras = list(self.manifest["cameras"])
        self._formats = {(cam, int(size)): fmt for cam, c in self.manifest["cameras"].items()
                         for size, fmt in c["renditions"].items()}
        self._open()

    def _open(self) -> None:
        self.state = np.load(self.dir / "state.npy", mmap_mode="r")
        self.action = np.load(self.dir / "action.npy", mmap_mode="r")
        self.task_index = np.load(self.dir / "task_index.npy", mmap_mode="r")
        self._raw: dict[tuple[str, int], np.ndarray] = {}
        self._jpeg: dict[tuple[str, int], tuple[int, np.ndarray]] = {}

    def __getstate__(self) -> dict:  # memory maps and file descriptors are re-opened in the child
        return {k: v for k, v in self.__dict__.items() if k not in ("state", "action", "task_index", "_raw", "_jpeg")}

    def __setstate__(self, d: dict) -> None:
        self.__dict__.update(d)
        self._open()

    def has(self, camera: str, size: int) -> bool:
        return (camera, size) in self._formats

    def format(self, camera: str, size: int) -> str:
        return self._formats[camera, size]

    def frames(self, camera: str, size: int, rows: np.ndarray, out: np.ndarray) -> None:
        """Write uint8 channel-first frames at global frame `rows` into `out` [K, 3, size, size].

        Repeated rows (a history clamped at the episode start) are read and decoded once.
        """
        rows = np.asarray(rows, dtype=np.int64)
        fmt = self._formats.get((camera, size))
        if fmt is None:
            raise StoreError(f"{self.dir}: no {size}x{size} rendition of camera {camera!r}")
        if fmt == "raw":
            key = (camera, size)
            if key not in self._raw:
                self._raw[key] = np.load(layout.raw_path(self.dir, camera, size), mmap_mode="r")
            np.take(self._raw[key], rows, axis=0, out=out)
            return
        fd, offsets = self._jpeg_stream(camera, size)
        unique, where = np.unique(rows, return_inverse=True)
        for u, row in enumerate(unique):
            start, end = int(offsets[row]), int(offsets[row + 1])
            data = os.pread(fd, end - start, start)
            if len(data) != end - start:
                raise StoreError(f"{layout.jpeg_paths(self.dir, camera, size)[0]}: truncated at frame row {row}; "
                                 f"rebuild with `lola-data cache build --force`")
            img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR_RGB)
            if img is None or img.shape[:2] != (size, size):
                raise StoreError(f"{layout.jpeg_paths(self.dir, camera, size)[0]}: frame row {row} is corrupt")
            for k in np.nonzero(where == u)[0]:
                out[k] = img.transpose(2, 0, 1)

    def _jpeg_stream(self, camera: str, size: int) -> tuple[int, np.ndarray]:
        key = (camera, size)
        if key not in self._jpeg:
            blob, idx = layout.jpeg_paths(self.dir, camera, size)
            self._jpeg[key] = (os.open(blob, os.O_RDONLY), np.load(idx, mmap_mode="r"))
        return self._jpeg[key]

    def close(self) -> None:
        for fd, _ in self._jpeg.values():
            os.close(fd)
        self._jpeg.clear()
        self._raw.clear()
