"""Features described as data: the `features` block of info.json, its Arrow and HF schemas,
and the check that an episode handed to the writer matches it.

A feature is `{dtype, shape, names[, info]}` under a dotted key. Visual features are HWC
uint8 RGB with `dtype` "video" (frames in mp4 files) or "image" (PNG bytes in the parquet).
Vectors are `[D]` and scalars `[1]`; the five index features are added by the writer.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyarrow as pa

from lola_data.errors import FrameError, SchemaMismatchError, StoreError

VISUAL_DTYPES = ("video", "image")
VISUAL_NAMES = ["height", "width", "channels"]
INDEX_KEYS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


@dataclass(frozen=True)
class Feature:
    key: str
    dtype: str
    shape: tuple[int, ...]
    names: Any = None
    info: dict | None = None  # video stream facts, filled in from the first encoded episode

    def __post_init__(self) -> None:
        if "/" in self.key:
            raise StoreError(f"feature {self.key!r}: names may not contain '/' (LeRobot flattens stats with it)")
        object.__setattr__(self, "shape", tuple(int(s) for s in self.shape))
        if self.is_visual:
            if len(self.shape) != 3 or self.shape[2] != 3:
                raise StoreError(f"feature {self.key!r}: visual features are HWC RGB, got shape {list(self.shape)}")
            object.__setattr__(self, "names", list(VISUAL_NAMES))
        elif self.dtype == "string":
            pass
        else:
            try:
                np.dtype(self.dtype)
            except TypeError as exc:
                raise StoreError(f"feature {self.key!r}: unknown dtype {self.dtype!r}") from exc
            if len(self.shape) != 1:
                raise StoreError(f"feature {self.key!r}: only scalars [1] and vectors [D] are supported, got {list(self.shape)}")
            if isinstance(self.names, list) and len(self.names) != self.shape[0]:
                raise StoreError(f"feature {self.key!r}: {len(self.names)} names for shape {list(self.shape)}")

    @property
    def is_visual(self) -> bool:
        return self.dtype in VISUAL_DTYPES

    @property
    def is_video(self) -> bool:
        return self.dtype == "video"

    def to_json(self) -> dict:
        out: dict[str, Any] = {"dtype": self.dtype, "shape": list(self.shape), "names": self.names}
        if self.is_video and self.info is not None:
            out["info"] = self.info
        return out

    @classmethod
    def from_json(cls, key: str, spec: Mapping) -> "Feature":
        try:
            return cls(key, spec["dtype"], tuple(spec["shape"]), spec.get("names"), spec.get("info"))
        except KeyError as exc:
            raise StoreError(f"feature {key!r}: missing field {exc.args[0]!r}") from exc

    def same_schema(self, other: "Feature") -> bool:
        return (self.dtype, self.shape, self.names) == (other.dtype, other.shape, other.names)


DEFAULT_FEATURES = (
    Feature("timestamp", "float32", (1,)),
    Feature("frame_index", "int64", (1,)),
    Feature("episode_index", "int64", (1,)),
    Feature("index", "int64", (1,)),
    Feature("task_index", "int64", (1,)),
)


def _element(dtype: str) -> pa.DataType:
    return pa.from_numpy_dtype(np.dtype(dtype))


def _hf_value(dtype: str) -> dict:
    return {"dtype": dtype, "_type": "Value"}


@dataclass(frozen=True)
class FeatureSet:
    """The user features of one dataset, in order; the index features are implied."""

    user: tuple[Feature, ...]
    _by_key: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for f in self.user:
            if f.key in INDEX_KEYS or f.key == "task":
                raise StoreError(f"feature {f.key!r} is reserved: the writer fills it in")
            if f.key in self._by_key:
                raise StoreError(f"feature {f.key!r} is declared twice")
            self._by_key[f.key] = f

    @classmethod
    def from_dict(cls, features: Mapping[str, Mapping | Feature]) -> "FeatureSet":
        user = []
        for key, spec in features.items():
            if key in INDEX_KEYS:
                continue
            user.append(spec if isinstance(spec, Feature) else Feature.from_json(key, spec))
        return cls(tuple(user))

    def __getitem__(self, key: str) -> Feature:
        return self._by_key[key]

    def __contains__(self, key: str) -> bool:
        return key in self._by_key

    @property
    def all(self) -> tuple[Feature, ...]:
        return self.user + DEFAULT_FEATURES

    @property
    def video_keys(self) -> list[str]:
        return [f.key for f in self.user if f.is_video]

    @property
    def image_keys(self) -> list[str]:
        return [f.key for f in self.user if f.dtype == "image"]

    @property
    def column_features(self) -> tuple[Feature, ...]:
        """Features stored as parquet columns (everything but video), in file order."""
        return tuple(f for f in self.all if not f.is_video)

    def with_video_info(self, infos: Mapping[str, dict]) -> "FeatureSet":
        return FeatureSet(tuple(
            Feature(f.key, f.dtype, f.shape, f.names, infos.get(f.key, f.info)) for f in self.user
        ))

    def to_json(self) -> dict:
        return {f.key: f.to_json() for f in self.all}

    def check_same(self, other: "FeatureSet", where: str) -> None:
        mine, theirs = {f.key: f for f in self.user}, {f.key: f for f in other.user}
        for key in sorted(set(mine) | set(theirs)):
            if key not in mine or key not in theirs:
                raise SchemaMismatchError(f"{where}: feature {key!r} is in only one of the writer and the dataset")
            if not mine[key].same_schema(theirs[key]):
                raise SchemaMismatchError(
                    f"{where}: feature {key!r} is {theirs[key].to_json()} in the dataset, "
                    f"{mine[key].to_json()} in the writer")

    # --- Arrow / HF schemas of the data parquet (as LeRobot 0.6.1 writes them) -------------

    def arrow_type(self, f: Feature) -> pa.DataType:
        if f.dtype == "image":
            return pa.struct([("bytes", pa.binary()), ("path", pa.string())])
        if f.dtype == "string":
            return pa.string()
        if f.shape == (1,):
            return _element(f.dtype)
        return pa.list_(pa.field("element", _element(f.dtype)), f.shape[0])

    def hf_type(self, f: Feature) -> dict:
        if f.dtype == "image":
            return {"_type": "Image"}
        if f.dtype == "string":
            return _hf_value("string")
        if f.shape == (1,):
            return _hf_value(f.dtype)
        return {"feature": _hf_value(f.dtype), "length": f.shape[0], "_type": "List"}

    def data_schema(self) -> pa.Schema:
        cols = self.column_features
        hf = {"info": {"features": {f.key: self.hf_type(f) for f in cols}}}
        return pa.schema([pa.field(f.key, self.arrow_type(f)) for f in cols],
                         metadata={"huggingface": json.dumps(hf)})


# --- checking what the writer is given --------------------------------------------------------

def _check_array(episode: str, f: Feature, value: Any, frame: int | None) -> np.ndarray:
    """One frame's value of one feature; [1] features may be given as plain scalars."""
    arr = np.asarray(value)
    if f.is_visual:
        if arr.dtype != np.uint8:
            raise FrameError(episode, f.key, f"expected uint8 HWC RGB, got dtype {arr.dtype}", frame)
    elif f.dtype != "string" and arr.dtype != np.dtype(f.dtype):
        raise FrameError(episode, f.key, f"expected dtype {f.dtype}, got {arr.dtype}", frame)
    if f.shape == (1,) and not f.is_visual:
        if f.dtype != "string" and arr.shape not in ((), (1,)):
            raise FrameError(episode, f.key, f"expected a scalar, got shape {list(arr.shape)}", frame)
    elif arr.shape != f.shape:
        raise FrameError(episode, f.key, f"expected shape {list(f.shape)}, got {list(arr.shape)}", frame)
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise FrameError(episode, f.key, "contains NaN or inf", frame)
    return arr


def columns_from_frames(episode: str, features: FeatureSet, frames: Sequence[Mapping]) -> tuple[dict, list[str]]:
    """Per-frame dicts (each with every feature and a "task") -> stacked columns and tasks."""
    if len(frames) == 0:
        raise FrameError(episode, "*", "the episode has no frames")
    keys = {f.key for f in features.user}
    columns: dict[str, list] = {k: [] for k in keys}
    tasks = []
    for i, frame in enumerate(frames):
        extra = set(frame) - keys - {"task"}
        if extra:
            raise FrameError(episode, sorted(extra)[0], "unknown feature (not declared for this dataset)", i)
        for f in features.user:
            if f.key not in frame:
                raise FrameError(episode, f.key, "missing from this frame", i)
            columns[f.key].append(_check_array(episode, f, frame[f.key], i))
        if not isinstance(frame.get("task"), str) or not frame["task"]:
            raise FrameError(episode, "task", "every frame needs a non-empty task string", i)
        tasks.append(frame["task"])
    return {k: np.stack(v) for k, v in columns.items()}, tasks


def check_columns(episode: str, features: FeatureSet, columns: Mapping[str, Any],
                  tasks: str | Sequence[str], encoded: frozenset[str] = frozenset()) -> tuple[dict[str, np.ndarray], list[str]]:
    """Validate a columnar episode ({feature: [T, ...]}) and return it with per-frame tasks.

    Errors name the episode, the first bad frame and the feature; nothing is written before this
    passes, so a bad episode never touches the store. Video keys in `encoded` come as encoded
    files instead of columns (their frames are checked when staged).
    """
    extra = set(columns) - {f.key for f in features.user}
    if extra:
        raise FrameError(episode, sorted(extra)[0], "unknown feature (not declared for this dataset)")
    out: dict[str, np.ndarray] = {}
    length = None
    for f in features.user:
        if f.key in encoded and f.is_video and f.key not in columns:
            continue
        if f.key not in columns:
            raise FrameError(episode, f.key, "missing from the episode")
        arr = np.asarray(columns[f.key])
        if arr.ndim == 0:
            raise FrameError(episode, f.key, "expected one value per frame")
        if length is None:
            length = arr.shape[0]
            if length == 0:
                raise FrameError(episode, f.key, "the episode has no frames")
        elif arr.shape[0] != length:
            raise FrameError(episode, f.key, f"has {arr.shape[0]} frames, other features have {length}",
                             min(arr.shape[0], length))
        # Per-frame checks only where the whole-array check fails, so errors name the frame.
        try:
            _check_array(episode, f, arr[0], 0)
            if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
                raise ValueError
        except (FrameError, ValueError):
            for i in range(arr.shape[0]):
                _check_array(episode, f, arr[i], i)
        if not f.is_visual and f.shape == (1,):
            arr = arr.reshape(length)  # LeRobot stores [1] features as plain scalar columns
        out[f.key] = arr
    if length is None:  # every feature came encoded: the tasks give the length
        length = 1 if isinstance(tasks, str) else len(tasks)
    if isinstance(tasks, str):
        tasks = [tasks] * length
    tasks = list(tasks)
    if len(tasks) != length:
        raise FrameError(episode, "task", f"{len(tasks)} task strings for {length} frames")
    for i, t in enumerate(tasks):
        if not isinstance(t, str) or not t:
            raise FrameError(episode, "task", "every frame needs a non-empty task string", i)
    return out, tasks
