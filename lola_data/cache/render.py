"""One episode's frames as the cache stores them, and the writers that append them with their
checksums. Shared by the build (every episode, in order) and the repair (the damaged ones, in
place): both must produce the same bytes for the same frame, or a repair could not be checked
against the build's CRCs."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from lola_data.cache import layout
from lola_data.cache.checksums import crc
from lola_data.cache.resize import fit
from lola_data.errors import StoreError
from lola_data.store.reader import DatasetReader


def encode_jpeg(img: np.ndarray, quality: int, where: str) -> bytes:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise StoreError(f"{where}: JPEG encoding failed")
    return buf.tobytes()


def channel_first(frames: np.ndarray) -> np.ndarray:
    """[K, H, W, 3] -> contiguous [K, 3, H, W], the layout of a raw frame array."""
    return np.ascontiguousarray(frames.transpose(0, 3, 1, 2))


def camera_frames(reader: DatasetReader, key: str, episode: int, length: int) -> np.ndarray:
    if reader.features[key].is_video:
        return reader.video_frames(episode, key, np.arange(length))
    return reader.frames(episode, columns=[key])[key]


def renditions(reader: DatasetReader, key: str, episode: int, *, length: int, sizes, policy: str) -> dict[int, np.ndarray]:
    """size -> [length, size, size, 3] frames of one camera in one episode."""
    imgs = camera_frames(reader, key, episode, length)
    return {size: np.stack([fit(img, size, policy) for img in imgs]) for size in sizes}


class JpegWriter:
    def __init__(self, paths: tuple[Path, Path], frames: int, quality: int):
        self.blob, self.idx_path = paths
        self.file = open(self.blob, "wb")
        self.offsets = np.zeros(frames + 1, np.int64)
        self.crcs = np.zeros(frames, np.uint32)
        self.quality, self.row = quality, 0

    def write(self, frames: np.ndarray) -> None:
        for img in frames:
            buf = encode_jpeg(img, self.quality, f"{self.blob}: frame row {self.row}")
            self.file.write(buf)
            self.offsets[self.row + 1] = self.offsets[self.row] + len(buf)
            self.crcs[self.row] = crc(buf)
            self.row += 1

    def close(self) -> None:
        self.file.close()
        np.save(self.idx_path, self.offsets)


class RawWriter:
    """An .npy file written with pwrite, not through a memory map: the build's resident memory
    stays at one episode instead of growing with the file."""

    def __init__(self, path: Path, frames: int, size: int):
        header = np.lib.format.open_memmap(path, "w+", np.uint8, (frames, 3, size, size))
        self.offset, self.frame_bytes = header.offset, 3 * size * size
        del header  # only the header and the file's length were needed
        self.fd = os.open(path, os.O_WRONLY)
        self.crcs = np.zeros(frames, np.uint32)
        self.row = 0

    def write(self, frames: np.ndarray) -> None:
        data = channel_first(frames)
        os.pwrite(self.fd, data.tobytes(), self.offset + self.row * self.frame_bytes)
        self.crcs[self.row:self.row + len(data)] = [crc(f) for f in data]
        self.row += len(frames)

    def close(self) -> None:
        os.close(self.fd)


def frame_file(camera: str, size: int, fmt: str) -> str:
    """The name of the file holding one rendition's frames."""
    return (layout.raw_path(Path(), camera, size) if fmt == "raw" else layout.jpeg_paths(Path(), camera, size)[0]).name
