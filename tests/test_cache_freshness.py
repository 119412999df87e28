"""A cache is used only while every file it derives from is unchanged and its own bytes are intact."""

from __future__ import annotations

import json
import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from helpers import FPS, small_features, write_dataset
from lola_data.cache import SampleCache, build_cache
from lola_data.cache.check import cache_state
from lola_data.cli import main
from lola_data.errors import StoreError, ValidationError
from lola_data.store import DatasetSchema, validate_dataset


@pytest.fixture()
def cached(tmp_path):
    write_dataset(tmp_path / "store", "ds", DatasetSchema(fps=FPS, features=small_features(size=48)), [10, 6])
    root = tmp_path / "store" / "ds"
    build_cache(root, progress=False)
    return root


def _rewrite_actions(root):
    """What a user's pandas/pyarrow edit does: the same file, new action values, rewritten in place."""
    path = sorted((root / "data").glob("*/*.parquet"))[0]
    table = pq.read_table(path)
    actions = np.stack(table.column("action").to_numpy(zero_copy_only=False)) + 1.0
    i = table.schema.get_field_index("action")
    column = pa.FixedSizeListArray.from_arrays(pa.array(actions.ravel(), pa.float32()), actions.shape[1])
    pq.write_table(table.set_column(i, table.schema.field(i), column), path)
    return path


def _edit_stats(root):
    path = root / "meta/stats.json"
    stats = json.loads(path.read_text())
    stats["action"]["mean"] = [m + 0.5 for m in stats["action"]["mean"]]
    path.write_text(json.dumps(stats, indent=4))
    return path


def _delete_video(root):
    path = sorted((root / "videos").glob("*/*/*.mp4"))[0]
    path.unlink()
    return path


def _same_size_same_time_info_edit(root):
    path = root / "meta/info.json"
    st = path.stat()
    text = path.read_text()
    path.write_text(text.replace('"fps": 10', '"fps": 20') if '"fps": 10' in text else text.replace("v3.0", "v3.1"))
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    return path


EDITS = [_rewrite_actions, _edit_stats, _delete_video, _same_size_same_time_info_edit]


@pytest.mark.parametrize("edit", EDITS, ids=[e.__name__.strip("_") for e in EDITS])
def test_any_edit_to_a_source_file_makes_the_cache_stale_naming_the_file(cached, edit):
    SampleCache(cached)  # fresh before
    changed = edit(cached)
    rel = changed.relative_to(cached).as_posix()
    with pytest.raises(StoreError) as err:
        SampleCache(cached)
    msg = str(err.value)
    assert "stale sampling cache" in msg and rel in msg and "lola-data cache build" in msg and "\n" not in msg
    assert cache_state(cached)[0] == "stale"


def test_a_touched_video_with_the_same_bytes_is_served_and_remembered(cached):
    path = sorted((cached / "videos").glob("*/*/*.mp4"))[0]
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 1_000_000))
    assert cache_state(cached) == ("fresh", None)
    seen = json.loads((cached / "lola/cache/verified.json").read_text())["seen"]
    st = path.stat()
    assert seen == {path.relative_to(cached).as_posix(): [st.st_size, st.st_mtime_ns, st.st_ctime_ns]}
    SampleCache(cached)


def test_a_rebuild_after_an_edit_serves_the_new_values(cached):
    before = SampleCache(cached).action[0].copy()
    _rewrite_actions(cached)
    build_cache(cached, progress=False)
    np.testing.assert_array_equal(SampleCache(cached).action[0], before + 1.0)


def test_the_stream_normalizes_with_the_stats_the_cache_was_built_with(cached):
    stats = json.loads((cached / "meta/stats.json").read_text())
    cache = SampleCache(cached)
    np.testing.assert_array_equal(cache.stats["action"]["mean"], np.asarray(stats["action"]["mean"]))
    np.testing.assert_array_equal(cache.stats["observation.state"]["std"],
                                  np.asarray(stats["observation.state"]["std"]))


def _truncate_jpeg(root):
    blob = root / "lola/cache/primary.224.jpg"
    with open(blob, "r+b") as fh:
        fh.truncate(blob.stat().st_size - 100)
    return blob


def _flip_jpeg_bytes(root):
    """Same size, garbage inside one frame: only a decode finds it."""
    blob = next((root / "lola/cache").glob("primary.224.jpg"))
    offsets = np.load(str(blob) + ".idx.npy")
    with open(blob, "r+b") as fh:
        fh.seek(int(offsets[-2]))
        fh.write(b"\x00" * int(offsets[-1] - offsets[-2]))
    return blob


def test_validate_reports_a_truncated_cache_file_and_cache_build_repairs_it(cached, capsys):
    _truncate_jpeg(cached)
    with pytest.raises(ValidationError, match="damaged sampling cache: .*jpg: .* bytes"):
        validate_dataset(cached)
    with pytest.raises(StoreError, match="damaged sampling cache .* bytes, the build wrote"):  # before any decode
        cache = SampleCache(cached)
        cache.frames("primary", 224, np.array([0]), np.empty((1, 3, 224, 224), np.uint8))
    assert main(["cache", "build", str(cached.parent)]) == 0
    assert validate_dataset(cached)["cache"] == "fresh"


def test_a_frame_that_no_longer_decodes_is_found_by_the_quick_check(cached):
    _flip_jpeg_bytes(cached)
    assert cache_state(cached)[0] == "damaged"
    with pytest.raises(StoreError, match="frame row 15 is damaged .*; run `lola-data cache build .* --verify`"):
        cache = SampleCache(cached)
        last = int(cache.episodes[-1].sum()) - 1
        cache.frames("primary", 224, np.array([last]), np.empty((1, 3, 224, 224), np.uint8))
    build_cache(cached, progress=False)
    assert cache_state(cached, deep=True) == ("fresh", None)
