"""Reading the sampling cache: frames by global frame row, numeric columns as arrays.

Opening costs O(episodes): memory maps and one open file per JPEG stream, created lazily.
Reads use `pread`, so a forked DataLoader worker can share inherited descriptors safely; a
spawned one re-opens them (see `__setstate__`). Handles are bounded by cameras x sizes.

What is read is verified (checksums.py): every frame copied from a raw array and every JPEG
before it is decoded against its CRC, and each episode's numeric rows once per process
(`verify_episode`, the assembler calls it per sample); opening checks every .npy header and
`episodes.npy`. A mismatch is a one-line error naming the file, the row and the repair command.
Cost: a CRC-32C of the bytes read, about 8% of a sample's CPU (docs/reliability.md).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np

from lola_data.cache import checksums, layout
from lola_data.cache.check import repair_command, size_mismatches, staleness
from lola_data.cache.freshness import digest
from lola_data.errors import StoreError
from lola_data.store import stats as st

cv2.setNumThreads(1)  # one decode per call; parallelism comes from DataLoader workers


def copy_rows(src: np.ndarray, rows: list[int], out: np.ndarray) -> None:
    """out[k] = src[rows[k]] by slices: a run of consecutive rows is one copy, a repeated row one
    broadcast (3x faster than a gather for a 25-frame history)."""
    k, n = 0, len(rows)
    while k < n:
        j, first = k + 1, rows[k]
        if j < n and rows[j] == first:
            while j < n and rows[j] == first:
                j += 1
            out[k:j] = src[first]
        else:
            while j < n and rows[j] == rows[j - 1] + 1:
                j += 1
            out[k:j] = src[first:first + j - k]
        k = j


def to_planes(img: np.ndarray, out: np.ndarray) -> None:
    """An HWC image into a CHW array. cv2.split writes contiguous planes in place, 4x faster than
    a transposed copy; should it allocate instead (another dtype), the copy below still runs."""
    planes = [out[c] for c in range(out.shape[0])]
    if all(p.flags.c_contiguous for p in planes):
        written = cv2.split(img, planes)
        if all(w.ctypes.data == p.ctypes.data for w, p in zip(written, planes)):
            return
    out[:] = img.transpose(2, 0, 1)


class SampleCache:
    def __init__(self, dataset_root: str | Path, *, check_fresh: bool = True, verify: bool = True):
        self.root = Path(dataset_root)
        self.dir = layout.cache_dir(self.root)
        path = self.dir / layout.MANIFEST
        if not path.exists():
            raise StoreError(f"{self.root}: no sampling cache; run `{layout.rebuild_command(self.root)}`")
        self.manifest = json.loads(path.read_text())
        self.rebuild = layout.rebuild_command(self.root, self.manifest.get("options"))
        self.repair = repair_command(self.root, self.manifest)
        self.verify = verify
        if check_fresh:  # a stat per source and cache file: a stale or truncated cache fails here, not mid-run
            stale = staleness(self.root, self.manifest)
            if stale:
                raise StoreError(f"{self.dir}: {stale}; run `{self.rebuild}`")
            damaged = size_mismatches(self.dir, self.manifest)
            if damaged:
                name, found = damaged[0]
                raise StoreError(f"{self.dir / name}: damaged sampling cache ({found}, the build wrote "
                                 f"{self.manifest['bytes'][name]} bytes); run `{self.repair}`")
        self._sums = self.manifest["checksums"]["files"]
        if verify:
            self._check_small_files()
        self.stats = st.from_json(self.manifest["stats"])
        self.episodes = np.load(self.dir / "episodes.npy")
        self.options = self.manifest["options"]
        self.cameras = list(self.manifest["cameras"])
        self._formats = {(cam, int(size)): fmt for cam, c in self.manifest["cameras"].items()
                         for size, fmt in c["renditions"].items()}
        self._open()

    def _check_small_files(self) -> None:
        """Every .npy header and episodes.npy, whose damage would misplace every row read after."""
        for name, entry in self._sums.items():
            if "header" in entry and checksums.header_crc(self.dir / name, entry["header"][0]) != entry["header"]:
                self._damaged(name, "its .npy header")
        if digest(self.dir / "episodes.npy") != self._sums["episodes.npy"]["crc32c"]:
            self._damaged("episodes.npy", "the file")

    def _damaged(self, name: str, what: str, where: str = "") -> None:
        raise StoreError(f"{self.dir / name}: {what} is damaged ({where}fails its CRC-32C check): damaged sampling "
                         f"cache; run `{self.repair}`")

    def _table(self, name: str) -> np.ndarray:
        if name not in self._tables:
            self._tables[name] = np.load(self.dir / self._sums[name]["table"], mmap_mode="r")
        return self._tables[name]

    def verify_episode(self, episode: int) -> None:
        """Check the numeric rows of one episode (state, action, task index, commanded mask)
        against their CRCs, once per process: a few KB per episode."""
        if not self.verify or episode in self._verified:
            return
        first, length = (int(x) for x in self.episodes[episode])
        arrays = {"state.npy": self.state, "action.npy": self.action, "task_index.npy": self.task_index,
                  layout.COMMANDED_FILE: self.commanded}
        for name, arr in arrays.items():
            if arr is not None and checksums.crc(arr[first:first + length]) != self._table(name)[episode]:
                self._damaged(name, f"the row range of episode {episode}")
        self._verified.add(episode)

    def frame_stats(self, camera: str) -> np.ndarray:
        """float64 [F, 3] per-frame statistics of one camera (frame_stats.py), every episode's
        rows checked against its CRC: 24 bytes a frame, read whole."""
        entry = self.manifest["cameras"].get(camera, {}).get("stats")
        if entry is None:
            raise StoreError(f"{self.dir}: no frame statistics of camera {camera!r}; run `{self.rebuild}`")
        name = entry["file"]
        arr = np.load(self.dir / name)
        if self.verify:
            table = self._table(name)
            for e, (first, length) in enumerate(self.episodes.tolist()):
                if checksums.crc(arr[first:first + length]) != table[e]:
                    self._damaged(name, f"the row range of episode {e}")
        return arr

    def _open(self) -> None:
        self.state = np.load(self.dir / "state.npy", mmap_mode="r")
        self.action = np.load(self.dir / "action.npy", mmap_mode="r")
        self.task_index = np.load(self.dir / "task_index.npy", mmap_mode="r")
        commanded = self.dir / layout.COMMANDED_FILE
        self.commanded = np.load(commanded, mmap_mode="r") if commanded.exists() else None
        self._raw: dict[tuple[str, int], np.ndarray] = {}
        self._jpeg: dict[tuple[str, int], tuple[int, np.ndarray]] = {}
        self._tables: dict[str, np.ndarray] = {}
        self._verified: set[int] = set()

    def __getstate__(self) -> dict:  # memory maps and file descriptors are re-opened in the child
        mapped = ("state", "action", "task_index", "commanded", "_raw", "_jpeg", "_tables", "_verified")
        return {k: v for k, v in self.__dict__.items() if k not in mapped}

    def __setstate__(self, d: dict) -> None:
        self.__dict__.update(d)
        self._open()

    def has(self, camera: str, size: int) -> bool:
        return (camera, size) in self._formats

    def format(self, camera: str, size: int) -> str:
        return self._formats[camera, size]

    def frames(self, camera: str, size: int, rows: np.ndarray, out: np.ndarray) -> None:
        """Write uint8 channel-first frames at global frame `rows` into `out` [K, 3, size, size].

        A row repeated next to itself (a history clamped at the episode start) is read once.
        """
        rows = np.asarray(rows, dtype=np.int64).tolist()
        fmt = self._formats.get((camera, size))
        if fmt is None:
            raise StoreError(f"{self.dir}: no {size}x{size} rendition of camera {camera!r}")
        if fmt == "raw":
            key = (camera, size)
            if key not in self._raw:
                self._raw[key] = np.load(layout.raw_path(self.dir, camera, size), mmap_mode="r")
            copy_rows(self._raw[key], rows, out)
            if self.verify:  # the copy, not the map: what the batch holds is what was checked
                self._check_rows(layout.raw_path(self.dir, camera, size).name, rows, out)
            return
        fd, offsets = self._jpeg_stream(camera, size)
        name = layout.jpeg_paths(self.dir, camera, size)[0].name
        table = self._table(name) if self.verify else None
        for k, row in enumerate(rows):
            if k and row == rows[k - 1]:
                out[k] = out[k - 1]
                continue
            start, end = int(offsets[row]), int(offsets[row + 1])
            buf = os.pread(fd, end - start, start)
            if table is not None and (len(buf) != end - start or checksums.crc(buf) != table[row]):
                self._damaged(name, f"frame row {row}", f"{self._episode_of(row)}; ")
            img = cv2.imdecode(np.frombuffer(buf, np.uint8), cv2.IMREAD_COLOR_RGB) if len(buf) == end - start else None
            if img is None or img.shape[:2] != (size, size):
                raise StoreError(f"{self.dir / name}: frame row {row} is damaged; run `{self.repair}`")
            to_planes(img, out[k])

    def _check_rows(self, name: str, rows: list[int], out: np.ndarray) -> None:
        table = self._table(name)
        for k, row in enumerate(rows):
            if (not k or row != rows[k - 1]) and checksums.crc(out[k]) != table[row]:
                self._damaged(name, f"frame row {row}", f"{self._episode_of(row)}; ")

    def _episode_of(self, row: int) -> str:
        e = int(np.searchsorted(self.episodes[:, 0] + self.episodes[:, 1], row, side="right"))
        return f"episode {e}, frame {row - int(self.episodes[e, 0])}"

    def _jpeg_stream(self, camera: str, size: int) -> tuple[int, np.ndarray]:
        key = (camera, size)
        if key not in self._jpeg:
            blob, idx = layout.jpeg_paths(self.dir, camera, size)
            fd, offsets = os.open(blob, os.O_RDONLY), np.load(idx, mmap_mode="r")
            if os.fstat(fd).st_size != offsets[-1]:  # truncated or appended to since the build
                os.close(fd)
                raise StoreError(f"{blob}: {os.path.getsize(blob)} bytes, its offset table says {int(offsets[-1])}; "
                                 f"run `{self.repair}`")
            self._jpeg[key] = (fd, offsets)
        return self._jpeg[key]

    def close(self) -> None:
        for fd, _ in self._jpeg.values():
            os.close(fd)
        self._jpeg.clear()
        self._raw.clear()
