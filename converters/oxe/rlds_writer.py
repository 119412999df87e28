"""Write RLDS datasets in the real on-disk format, without TensorFlow: tensorflow-datasets'
own example serializer, our TFRecord framing (tfrecord.py), and tfds' DatasetInfo writer.

The demo and the tests generate their sources with this (fixtures from the published
feature specs in ../shared/fixtures/oxe-specs); `fake_episode` fills any feature structure
with plausible values of the declared shapes and dtypes.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Sequence

import cv2
import numpy as np

from converters.oxe.tfrecord import write_records

TEMPLATE = "{DATASET}-{SPLIT}.{FILEFORMAT}-{SHARD_X_OF_Y}"
ImageFn = Callable[[str, int, tuple[int, ...]], np.ndarray]  # (key path, step, shape) -> uint8 image


def load_features(path: str | Path):
    import tensorflow_datasets as tfds

    return tfds.features.FeatureConnector.from_json(json.loads(Path(path).read_text()))


def _encode_image(img: np.ndarray, fmt: str | None) -> bytes:
    ext = ".jpg" if fmt == "jpeg" else ".png"
    if img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2BGRA)
    ok, buf = cv2.imencode(ext, img)
    assert ok
    return buf.tobytes()


def fake_episode(features, length: int, rng: np.random.Generator, *, image: ImageFn | None = None,
                 text: Callable[[str, int], str] | None = None,
                 overrides: dict[str, Callable[[int], Any]] | None = None) -> dict[str, Any]:
    """An episode for `features` (a tfds FeaturesDict with a `steps` Dataset): `length` steps.

    `overrides` maps a key path ("steps/observation/instruction") to a function of the step
    that returns its value; everything else gets random values of the declared shape and dtype.
    """
    import tensorflow_datasets as tfds

    def value(feat, path: str, t: int):
        if overrides and path in overrides:
            return overrides[path](t)
        if isinstance(feat, tfds.features.FeaturesDict):
            return {k: value(v, f"{path}/{k}" if path else k, t) for k, v in feat.items()}
        if isinstance(feat, tfds.features.Dataset):
            return [value(feat.feature, path, s) for s in range(length)]
        if isinstance(feat, tfds.features.Image):
            shape = tuple(feat.shape)
            if feat.np_dtype != np.uint8:  # float Image (depth): written as RGBA PNG bytes, see serializer_features
                depth = rng.random(shape[:2] + (1,), dtype=np.float32)
                return _encode_image(depth.view(np.uint8).reshape(shape[0], shape[1], 4), "png")
            img = image(path, t, shape) if image else rng.integers(0, 256, shape, dtype=np.uint8)
            return _encode_image(img, getattr(feat, "_encoding_format", None))
        if isinstance(feat, tfds.features.Text) or feat.np_dtype == object:
            return (text(path, t) if text else f"{path} {t}").encode()
        shape, dtype = tuple(feat.shape), feat.np_dtype
        if dtype == np.bool_:
            return rng.random(shape) < 0.5 if shape else bool(t == length - 1)
        if np.issubdtype(dtype, np.integer):
            info = np.iinfo(dtype)
            arr = rng.integers(max(info.min, 0), min(info.max, 2), size=shape, dtype=np.int64).astype(dtype)
            return arr if shape else dtype.type(arr)
        arr = rng.uniform(-1, 1, size=shape).astype(dtype)
        return arr if shape else dtype.type(arr)

    return value(features, "", 0)


def serializer_features(features):
    """A copy of `features` whose float Images are uint8 RGBA PNGs: the same bytes on the wire,
    and serializable without TensorFlow (tensorflow-datasets encodes float arrays through TF)."""
    import tensorflow_datasets as tfds

    def swap(feat):
        if isinstance(feat, tfds.features.FeaturesDict):
            return tfds.features.FeaturesDict({k: swap(v) for k, v in feat.items()})
        if isinstance(feat, tfds.features.Dataset):
            return tfds.features.Dataset(swap(feat.feature))
        if isinstance(feat, tfds.features.Image) and feat.np_dtype != np.uint8:
            h, w = feat.shape[:2]
            return tfds.features.Image(shape=(h, w, 4), dtype=np.uint8, encoding_format="png")
        return feat

    return swap(features)


def write_rlds(root: Path, name: str, version: str, features, splits: dict[str, Sequence[Sequence[dict]]],
               template: str = TEMPLATE) -> Path:
    """Write `root/name/version/` with one tfrecord shard per inner list of episodes, per split,
    named by `template` (TFDS's default, or e.g. `{DATASET}-{SPLIT}.{FILEFORMAT}-{SHARD_INDEX}`)."""
    import tensorflow_datasets as tfds

    out = Path(root) / name / version
    out.mkdir(parents=True, exist_ok=True)
    writer = serializer_features(features)
    infos = []
    for split, shards in splits.items():
        names = tfds.core.ShardedFileTemplate(data_dir=out, template=template, dataset_name=name, split=split,
                                              filetype_suffix="tfrecord")
        paths = names.sharded_filepaths(len(shards))
        size = 0
        for path, episodes in zip(paths, shards):
            write_records(Path(path), (writer.serialize_example(e) for e in episodes))
            size += Path(path).stat().st_size
        infos.append(tfds.core.SplitInfo(name=split, shard_lengths=[len(s) for s in shards], num_bytes=size,
                                         filename_template=names))
    ident = tfds.core.dataset_info.DatasetIdentity(name=name, version=tfds.core.Version(version), data_dir=str(out),
                                                   module_name="converters.oxe.rlds_writer")
    info = tfds.core.DatasetInfo(builder=ident, features=features)
    info.set_splits(tfds.core.SplitDict(infos))
    info.set_file_format("tfrecord")
    info.write_to_directory(str(out))
    return out
