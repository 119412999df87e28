"""The damage campaign: edits and damage to a source, a store or a spec, each ending in a one-line
error naming the file or line, a recorded skip in a report, or a visible audit entry; never a
silently different sample stream. docs/reliability.md is this table in prose.

Each case damages a fresh copy of one store (or its own small source), runs the command a user
would, and checks the outcome kind and the message; `traceback` never appears.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from lola_data.cache import build_store_cache
from lola_data.cli import main
from lola_data.store import DatasetWriter, episode_key, validate_dataset
from cache_damage import invert_history_row, invert_jpeg_frame, swap_two_action_rows
from stream_helpers import indexed_episode, indexed_features, spec_text, write_indexed


@dataclass(frozen=True)
class Case:
    name: str
    damage: Callable[[Path, Path], list[str]]  # (store, work dir) -> the argv to run afterwards
    outcome: str  # "error": exit 1 + one line; "skip": exit 0 + a skip in the report; "audit": exit 0 + an audit entry
    expect: str  # a fragment of the error line, the skip reason or the audit entry


def _spec(work: Path, datasets=None, **sample) -> Path:
    path = work / "spec.yaml"
    path.write_text(spec_text(datasets or [{"name": "arm", "weight": 2}, {"name": "duo", "weight": 1}], **sample))
    return path


def _mix(store: Path, spec: Path, *extra: str) -> list[str]:
    return ["mix", "--spec", str(spec), "--store", str(store), "--samples", "48", "--report",
            str(spec.parent / "report.json"), *extra]


def _data_file(store: Path, name: str = "arm") -> Path:
    return sorted((store / name / "data").glob("*/*.parquet"))[0]


def _rewrite_column(path: Path, column: str, change: Callable[[np.ndarray], np.ndarray]) -> None:
    table = pq.read_table(path)
    i = table.schema.get_field_index(column)
    values = change(np.stack(table.column(column).to_numpy(zero_copy_only=False)).astype(np.float32))
    arr = pa.FixedSizeListArray.from_arrays(pa.array(values.ravel(), pa.float32()), values.shape[1])
    pq.write_table(table.set_column(i, table.schema.field(i), arr), path)


def rewritten_actions(store, work):
    _rewrite_column(_data_file(store), "action", lambda a: a * 2)
    return _mix(store, _spec(work))


def edited_stats(store, work):
    path = store / "arm/meta/stats.json"
    stats = json.loads(path.read_text())
    stats["observation.state"]["std"] = [1.0 for _ in stats["observation.state"]["std"]]
    path.write_text(json.dumps(stats))
    return _mix(store, _spec(work))


def deleted_mp4(store, work):
    sorted((store / "arm/videos").glob("*/*/*.mp4"))[0].unlink()
    return ["validate", str(store)]


def truncated_mp4(store, work):
    path = sorted((store / "arm/videos").glob("*/*/*.mp4"))[0]
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return ["validate", str(store)]


def truncated_parquet(store, work):
    path = _data_file(store)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return ["validate", str(store)]


def non_monotonic_timestamps(store, work):
    path = _data_file(store)
    table = pq.read_table(path)
    ts = table.column("timestamp").to_numpy().copy()
    ts[[2, 3]] = ts[[3, 2]]
    i = table.schema.get_field_index("timestamp")
    pq.write_table(table.set_column(i, table.schema.field(i), pa.array(ts, pa.float32())), path)
    return ["validate", str(store)]


def truncated_cache_jpeg(store, work):
    blob = store / "arm/lola/cache/primary.224.jpg"
    with open(blob, "r+b") as fh:
        fh.truncate(blob.stat().st_size - 64)
    return _mix(store, _spec(work))


def same_size_edit_mtime_restored(store, work):
    swap_two_action_rows(_data_file(store))
    return _mix(store, _spec(work))


def inverted_bytes_in_cached_history(store, work):
    invert_history_row(store / "arm/lola/cache", 24)
    return ["validate", str(store), "--deep"]


def inverted_bytes_in_cached_jpeg(store, work):
    invert_jpeg_frame(store / "arm/lola/cache", 3)
    return ["validate", str(store), "--deep"]


def stale_cache_after_a_seal(store, work):
    with DatasetWriter(store, "arm", None) if False else _writer(store) as w:
        cols, tasks = indexed_episode(("primary", "secondary", "wrist"), 9, 7)
        w.add_episode(episode_key(9), cols, tasks)
    return _mix(store, _spec(work))


def _writer(store: Path) -> DatasetWriter:
    from lola_data.store import DatasetSchema

    return DatasetWriter(store, "arm", DatasetSchema(fps=10, features=indexed_features(("primary", "secondary", "wrist")),
                                                     robot_type="indexed"))


def renamed_camera(store, work):
    """The spec still maps the camera by its old name after the dataset's camera was renamed."""
    return _mix(store, _spec(work, [{"name": "arm", "weight": 1, "views": {"wrist": "gripper_cam"}}]))


def spec_dataset_typo(store, work):
    return _mix(store, _spec(work, [{"name": "arm", "weight": 1}, {"name": "dou", "weight": 1}]))


def spec_view_typo(store, work):
    return _mix(store, _spec(work, views=["primary", "secondary", "wristt"]))


def spec_weight_typo(store, work):
    path = work / "spec.yaml"
    path.write_text(spec_text([{"name": "arm", "weight": 1}]).replace("weight: 1", "weight: '1,5'"))
    return _mix(store, path)


def spec_field_typo(store, work):
    path = work / "spec.yaml"
    path.write_text(spec_text([{"name": "arm", "weight": 1}]).replace("action_horizon", "action_horizont"))
    return _mix(store, path)


def unmapped_cameras(store, work):
    """A dataset whose cameras fill none of the spec's slots."""
    write_indexed(store, "solo", [8], ("top",))
    build_store_cache(store, ["solo"], progress=False)
    return _mix(store, _spec(work, [{"name": "arm", "weight": 1}, {"name": "solo", "weight": 1}]))


def nan_state(store, work):
    _rewrite_column(_data_file(store), "observation.state", lambda s: np.where(np.arange(len(s))[:, None] == 3, np.nan, s))
    assert main(["cache", "build", str(store), "--datasets", "arm"]) == 0
    return _mix(store, _spec(work))


def empty_view_slot(store, work):
    return _mix(store, _spec(work))  # duo has no secondary camera: masked, and the audit says so


def duplicate_episode_keys(store, work):
    with _writer(store) as w:
        cols, tasks = indexed_episode(("primary", "secondary", "wrist"), 7, 6)
        w.add_episode(episode_key(7), cols, tasks)
        w.add_episode(episode_key(7), cols, tasks)
    return []


def agibot_missing_video(store, work):
    from converters.agibot.raw_writer import EpisodeSpec, write_release

    src = write_release(work / "agibot", {327: [EpisodeSpec(1, 12), EpisodeSpec(2, 12, drop_video="hand_left")]},
                        size=(48, 64))
    return ["convert", "agibot", str(src), "--out", str(work / "agibot-store"), "--no-cache", "--skip-bad"]


def tfrecord_bad_crc(store, work):
    from converters.oxe.demo_sources import write_demo_sources

    src = write_demo_sources(work / "oxe", episodes=2, length=4, size=32)
    shard = sorted(p for p in src.rglob("*.tfrecord*"))[0]
    data = bytearray(shard.read_bytes())
    data[40] ^= 0xFF
    shard.write_bytes(bytes(data))
    return ["convert", "oxe", str(src), "--out", str(work / "oxe-store"), "--no-cache"]


def franka_missing_topic(store, work):
    """A log without the arm's joint states (a recording started with the wrong launch file)."""
    from franka_helpers import write_chatter_bag

    write_chatter_bag(work / "chatter")
    return ["convert", "franka", str(work / "chatter"), "--out", str(work / "franka-store"), "--no-cache"]


def franka_unmapped_cameras(store, work):
    """franka_ros2 cameras named freely (/cam_right/...): the default map's camera roles match none."""
    from franka_helpers import write_rig_bag

    write_rig_bag(work / "rig", seconds=1.0)
    return ["convert", "franka", str(work / "rig"), "--out", str(work / "franka-store"), "--no-cache"]


CASES = [
    Case("rewritten data parquet", rewritten_actions, "error", "stale sampling cache: data/chunk-000/file-000.parquet changed"),
    Case("edited stats", edited_stats, "error", "stale sampling cache: meta/stats.json changed"),
    Case("deleted mp4", deleted_mp4, "error", ".mp4"),
    Case("truncated mp4", truncated_mp4, "error", ".mp4"),
    Case("truncated parquet", truncated_parquet, "error", "file-000.parquet"),
    Case("non-monotonic timestamps", non_monotonic_timestamps, "error", "timestamp"),
    Case("truncated cache JPEG", truncated_cache_jpeg, "error", "primary.224.jpg"),
    Case("stale cache after a seal", stale_cache_after_a_seal, "error", "stale sampling cache"),
    Case("same-size data edit, mtime put back", same_size_edit_mtime_restored, "error",
         "data/chunk-000/file-000.parquet changed (same size, other content)"),
    Case("16 inverted bytes in a cached history array", inverted_bytes_in_cached_history, "error",
         "primary.112.u8.npy: frame row 24 (episode 1) fails its CRC-32C check"),
    Case("16 inverted bytes in a cached JPEG that still decodes", inverted_bytes_in_cached_jpeg, "error",
         "primary.224.jpg: frame row 3 (episode 0) fails its CRC-32C check"),
    Case("renamed camera", renamed_camera, "error", "dataset 'arm' has no camera 'gripper_cam'"),
    Case("spec dataset typo", spec_dataset_typo, "error", "did you mean 'duo'?"),
    Case("spec view typo", spec_view_typo, "error", "view slot 'wristt' is filled by no dataset"),
    Case("spec weight typo", spec_weight_typo, "error", "datasets[0].weight: must be float"),
    Case("spec field typo", spec_field_typo, "error", "did you mean 'action_horizon'?"),
    Case("unmapped cameras", unmapped_cameras, "error", "dataset 'solo' fills no view slot"),
    Case("NaN state", nan_state, "audit", "non_finite"),
    Case("empty view slot", empty_view_slot, "audit", "views_filled"),
    Case("duplicate episode keys", duplicate_episode_keys, "error", "given twice in this run"),
    Case("AgiBot episode with a missing video", agibot_missing_video, "skip", "hand_left"),
    Case("TFRecord with a bad CRC", tfrecord_bad_crc, "error", "CRC"),
    Case("Franka log missing a topic", franka_missing_topic, "error", "missing topics for arm"),
    Case("Franka cameras the topic map does not name", franka_unmapped_cameras, "error", "/cam_right/image/compressed"),
]


@pytest.fixture(scope="module")
def base_store(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign") / "store"
    write_indexed(root, "arm", [20, 9], ("primary", "secondary", "wrist"), fps=10)
    write_indexed(root, "duo", [14], ("primary", "wrist"), fps=5)
    build_store_cache(root, progress=False)
    return root


OBSERVED: dict[str, str | None] = {}  # case -> what the library said (None: the case failed)


def _run_case(case: Case, base_store: Path, tmp_path: Path, capsys) -> str:
    """Damage a copy of the store, run the command; returns the library's diagnosis (the error
    line, the skip reason or the audit entry), with this case's folder written as TMP."""
    store = tmp_path / "store"
    shutil.copytree(base_store, store, copy_function=shutil.copy2)  # copy2 keeps times: the copy's caches stay fresh
    work = tmp_path / "work"
    work.mkdir()
    try:
        argv = case.damage(store, work)
        code = main(argv) if argv else 0
    except Exception as exc:  # a library call in the damage itself (the writer) must fail the same clean way
        from lola_data.errors import LolaDataError

        assert isinstance(exc, LolaDataError), f"{type(exc).__name__}: {exc}"
        code, err = 1, f"lola-data: error: {exc}"
    else:
        err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("lola-data: error:")]
    if case.outcome == "error":
        assert code == 1 and len(lines) == 1, err
        assert case.expect in lines[0], lines[0]
        said = lines[0]
    else:
        assert code == 0 and not lines, err
        reports = sorted((work / "agibot-store" / ".reports").glob("*.json")) if case.outcome == "skip" else \
            [work / "report.json"]
        report = json.loads(reports[-1].read_text())
        if case.outcome == "skip":
            reasons = [s["reason"] for s in report["skipped"] if case.expect in s["reason"]]
            assert reasons, report["skipped"]
            said = reasons[0]
        else:
            fill = {r["dataset"]: r for r in report["fill"]}
            if case.name == "NaN state":
                assert fill["arm"]["non_finite"] > 0
                said = f"audit arm non_finite {fill['arm']['non_finite']}"
            else:
                assert fill["duo"]["views_filled"]["secondary"] == 0.0
                said = f"audit duo views_filled {fill['duo']['views_filled']}"
    # Whatever happened, the datasets nobody damaged are still valid.
    validate_dataset(store / "duo")
    return said.replace(str(tmp_path), "TMP")


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_damage_is_an_error_a_recorded_skip_or_an_audit_entry(case, base_store, tmp_path, capsys):
    OBSERVED[case.name] = None
    OBSERVED[case.name] = _run_case(case, base_store, tmp_path, capsys)


def test_the_library_tells_at_least_15_kinds_of_damage_apart(base_store, tmp_path_factory, capsys):
    """Counted from what the library said, not from the table: each case must have ended as
    expected, and the diagnoses must differ (one generic error for everything counts once).
    Cases the run above did not reach (this test run alone) are run here."""
    for case in CASES:
        if case.name not in OBSERVED:
            try:
                OBSERVED[case.name] = _run_case(case, base_store, tmp_path_factory.mktemp("case"), capsys)
            except AssertionError:
                OBSERVED[case.name] = None
    told = {name: said for name, said in OBSERVED.items() if said is not None}
    failed = sorted(set(OBSERVED) - set(told))
    distinct = set(told.values())
    assert len(distinct) >= 15, f"{len(distinct)} distinct diagnoses from {len(told)} cases (failed: {failed})"
