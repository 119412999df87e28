"""An RLDS dataset folder, read with tensorflow-datasets' own machinery and no TensorFlow.

`tfds.builder_from_directory` reads `dataset_info.json` and `features.json`; each split's
shards come from its own `filepathTemplate` and `shardLengths` (never a glob);
`features.deserialize_example_np` decodes each record (one whole episode) into numpy.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from converters.oxe.tfrecord import RecordError, read_records
from lola_data.errors import LolaDataError

logging.getLogger("absl").setLevel(logging.ERROR)


class RldsError(LolaDataError):
    """The folder is not a TFDS dataset (or not one we can read)."""


class DecodeError(RecordError):
    """One record is framed correctly but does not decode with the dataset's features."""


@dataclass(frozen=True)
class Shard:
    split: str
    index: int
    path: Path
    episodes: int  # from shardLengths

    @property
    def label(self) -> str:
        return f"{self.path.name} (split {self.split}, shard {self.index})"


TFDS_METADATA = ("dataset_info.json", "features.json")


def is_dataset_dir(path: Path) -> bool:
    return all((path / name).is_file() for name in TFDS_METADATA)


def missing_metadata(path: Path) -> str | None:
    """What a folder holding only one of the two TFDS metadata files lacks (an interrupted
    download, usually), or None when it holds both or neither."""
    have = [name for name in TFDS_METADATA if (path / name).is_file()]
    if len(have) != 1:
        return None
    lacking = next(name for name in TFDS_METADATA if name not in have)
    return f"{path}: has {have[0]} but no {lacking} (a TFDS dataset folder needs both; is the download complete?)"


class RldsDataset:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not is_dataset_dir(self.path):
            raise RldsError(missing_metadata(self.path)
                            or f"{self.path}: not a TFDS dataset folder (needs dataset_info.json and features.json)")
        import tensorflow_datasets as tfds  # heavy import, only when a dataset is opened

        try:
            self.builder = tfds.builder_from_directory(str(self.path))
        except Exception as exc:  # tfds raises a variety of types for a malformed folder
            raise RldsError(f"{self.path}: cannot read the TFDS metadata ({exc})") from exc
        self.info = self.builder.info
        if self.info.file_format.value != "tfrecord":
            raise RldsError(f"{self.path}: file format {self.info.file_format.value!r}; only tfrecord is supported")
        self.features = self.info.features
        self.name, self.version = self.info.name, str(self.info.version)

    @property
    def splits(self) -> list[str]:
        return list(self.info.splits.keys())

    def shards(self, split: str) -> list[Shard]:
        if split not in self.info.splits:
            raise RldsError(f"{self.path}: no split {split!r} (has {', '.join(self.splits)})")
        info = self.info.splits[split]
        return [Shard(split, i, Path(fi.filename), fi.examples_in_shard)
                for i, fi in enumerate(info.file_instructions)]

    def _diagnose(self, payload: bytes, exc: Exception) -> str:
        """Which feature keys the record lacks, when that is the problem."""
        from tensorflow_datasets.core.utils import py_utils
        from tensorflow_datasets.proto import tf_example_generated_pb2 as pb

        try:
            present = set(pb.Example.FromString(payload).features.feature.keys())
        except Exception:  # noqa: BLE001 - not even a protobuf
            return f"not a tf.train.Example: {type(exc).__name__}: {exc}"
        expected = set(py_utils.flatten_nest_dict(self.features.get_serialized_info()).keys())
        missing = sorted(k for k in expected - present if not any(p.startswith(k + "/") for p in present))
        if missing:
            return f"missing feature(s) {', '.join(missing)}"
        return f"{type(exc).__name__}: {exc}"

    def records(self, shard: Shard) -> Iterator[tuple[int, bytes]]:
        """(record index, payload) of every record; RecordError when the framing breaks (the rest
        of the shard is then unreadable) or the count disagrees with dataset_info.json."""
        if not shard.path.is_file():
            raise RecordError(shard.path, 0, f"shard listed in dataset_info.json is missing ({shard.label})")
        n = 0
        for payload in read_records(shard.path):
            yield n, payload
            n += 1
        if n != shard.episodes:
            raise RecordError(shard.path, n, f"shard has {n} records, dataset_info.json says {shard.episodes}")

    def decode(self, shard: Shard, record: int, payload: bytes) -> dict[str, Any]:
        """One episode as numpy; DecodeError names the record and the keys it lacks."""
        try:
            return self.features.deserialize_example_np(payload)
        except Exception as exc:  # a protobuf or feature mismatch: name the record and the keys
            raise DecodeError(shard.path, record, f"does not match features.json ({self._diagnose(payload, exc)})") from exc
