"""Quiet damage, as a careful user would do it: edits that keep a file's size and modification
time, and inverted bytes inside a sampling cache that leave every file's size and every JPEG
decodable. Shared by the cache tests and the damage campaign."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq


def invert(path: Path, offset: int, n: int = 16) -> None:
    with open(path, "r+b") as fh:
        fh.seek(offset)
        data = fh.read(n)
        fh.seek(offset)
        fh.write(bytes(b ^ 0xFF for b in data))


def invert_history_row(cache: Path, row: int, *, camera: str = "primary", size: int = 112) -> Path:
    """16 bytes inverted inside one frame row of a raw history array."""
    path = cache / f"{camera}.{size}.u8.npy"
    data_offset = np.load(path, mmap_mode="r").offset
    invert(path, data_offset + row * 3 * size * size + (3 * size * size) // 2)
    return path


def invert_jpeg_frame(cache: Path, row: int, *, camera: str = "primary", size: int = 224) -> Path:
    """16 bytes inverted inside one frame's entropy-coded data: it still decodes, to other pixels."""
    blob = cache / f"{camera}.{size}.jpg"
    offsets = np.load(str(blob) + ".idx.npy")
    start, end = int(offsets[row]), int(offsets[row + 1])
    invert(blob, end - 40)
    img = cv2.imdecode(np.frombuffer(blob.read_bytes()[start:end], np.uint8), cv2.IMREAD_COLOR_RGB)
    assert img is not None and img.shape == (size, size, 3)  # the damage a decode cannot see
    return blob


def swap_two_action_rows(path: Path) -> Path:
    """Two frames' actions swapped in a data parquet, written as the store writes (snappy, a row
    group per episode) over the same inode: the same size, and the modification time put back."""
    before = path.stat()
    pf = pq.ParquetFile(path)
    groups = [pf.read_row_group(g) for g in range(pf.num_row_groups)]
    actions = groups[0].column("action").to_pylist()
    actions[2], actions[5] = actions[5], actions[2]
    i = groups[0].schema.get_field_index("action")
    groups[0] = groups[0].set_column(i, groups[0].schema.field(i), pa.array(actions, groups[0].schema.field(i).type))
    tmp = path.with_name("edited.tmp")
    with pq.ParquetWriter(tmp, pf.schema_arrow, compression="snappy") as w:
        for t in groups:
            w.write_table(t, row_group_size=t.num_rows)
    edited = tmp.read_bytes()
    tmp.unlink()
    assert len(edited) == before.st_size and edited != path.read_bytes()
    with open(path, "r+b") as fh:
        fh.write(edited)
    os.utime(path, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert path.stat().st_size == before.st_size and path.stat().st_mtime_ns == before.st_mtime_ns
    return path
