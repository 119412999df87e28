"""TFRecord framing, read and written without TensorFlow, with both CRCs checked.

Each record: uint64 LE payload length, masked CRC32C of those 8 bytes, the payload, masked
CRC32C of the payload. masked(crc) = ((crc >> 15) | (crc << 17)) + 0xa282ead8 (mod 2^32).
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Iterable, Iterator

import crc32c

from lola_data.errors import LolaDataError

_MASK_DELTA = 0xA282EAD8


class RecordError(LolaDataError):
    """A shard is truncated or corrupt; the message names the file and record."""

    def __init__(self, path: Path, record: int, problem: str):
        super().__init__(f"{path}: record {record}: {problem}")
        self.path, self.record = path, record


def masked_crc(data: bytes) -> int:
    crc = crc32c.crc32c(data)
    return (((crc >> 15) | (crc << 17)) + _MASK_DELTA) & 0xFFFFFFFF


def read_records(path: Path) -> Iterator[bytes]:
    """Yield the payload of every record, in order; RecordError on truncation or a CRC mismatch."""
    with open(path, "rb") as f:
        index = 0
        while True:
            header = f.read(12)
            if not header:
                return
            if len(header) < 12:
                raise RecordError(path, index, f"truncated header ({len(header)} of 12 bytes)")
            length_bytes, (length_crc,) = header[:8], struct.unpack("<I", header[8:])
            if masked_crc(length_bytes) != length_crc:
                raise RecordError(path, index, "length CRC mismatch (corrupt or not a TFRecord file)")
            (length,) = struct.unpack("<Q", length_bytes)
            payload = f.read(length)
            footer = f.read(4)
            if len(payload) < length or len(footer) < 4:
                raise RecordError(path, index, f"truncated payload ({len(payload)} of {length} bytes)")
            if masked_crc(payload) != struct.unpack("<I", footer)[0]:
                raise RecordError(path, index, "payload CRC mismatch (corrupt data)")
            yield payload
            index += 1


def write_records(path: Path, payloads: Iterable[bytes]) -> int:
    """Write records (framing and CRCs as TensorFlow writes them); returns how many."""
    n = 0
    with open(path, "wb") as f:
        for payload in payloads:
            length = struct.pack("<Q", len(payload))
            f.write(length + struct.pack("<I", masked_crc(length)) + payload + struct.pack("<I", masked_crc(payload)))
            n += 1
    return n
