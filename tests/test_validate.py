"""`validate` names the first violated invariant of a damaged dataset."""

from __future__ import annotations

import json
import shutil

import pytest

from helpers import write_dataset
from lola_data.errors import ValidationError
from lola_data.store import validate_dataset


@pytest.fixture
def ds(tmp_path, schema):
    write_dataset(tmp_path, "ds", schema, [5, 7, 6])
    return tmp_path / "ds"


def _edit_json(path, fn):
    d = json.loads(path.read_text())
    fn(d)
    path.write_text(json.dumps(d))


def test_clean_dataset_passes(ds):
    assert validate_dataset(ds) == {"episodes": 3, "frames": 18, "tasks": 5, "cache": "absent"}


def test_total_frames_mismatch(ds):
    _edit_json(ds / "meta/info.json", lambda d: d.__setitem__("total_frames", 19))
    with pytest.raises(ValidationError, match="info.json says total_frames=19"):
        validate_dataset(ds)


def test_missing_data_file(ds):
    next(ds.glob("data/*/*.parquet")).unlink()
    with pytest.raises(ValidationError, match=r"file-000.parquet: missing \(episode 0 points to it\)"):
        validate_dataset(ds)


def test_truncated_video(ds):
    video = next(ds.glob("videos/*/*/*.mp4"))
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 3])
    with pytest.raises(ValidationError, match="file-000.mp4"):
        validate_dataset(ds)


def test_nan_in_stats(ds):
    _edit_json(ds / "meta/stats.json", lambda d: d["action"].__setitem__("mean", [float("nan"), 0.0]))
    with pytest.raises(ValidationError, match="feature 'action', stat 'mean' is not finite"):
        validate_dataset(ds)


def test_missing_stats_feature(ds):
    _edit_json(ds / "meta/stats.json", lambda d: d.pop("observation.state"))
    with pytest.raises(ValidationError, match="no stats for feature 'observation.state'"):
        validate_dataset(ds)


def test_missing_tasks_file(ds):
    (ds / "meta/tasks.parquet").unlink()
    with pytest.raises(ValidationError, match="tasks.parquet"):
        validate_dataset(ds)


def test_wrong_codebase_version(ds):
    _edit_json(ds / "meta/info.json", lambda d: d.__setitem__("codebase_version", "v2.1"))
    with pytest.raises(ValidationError, match="codebase_version 'v2.1'"):
        validate_dataset(ds)


def test_no_episode_files(ds):
    shutil.rmtree(ds / "meta/episodes")
    with pytest.raises(ValidationError, match="no episode files"):
        validate_dataset(ds)
