"""`lola-data convert franka SRC --out STORE [--topics map.yaml] [--cameras auto|none] [--fps 20] [--skip-bad]`.

Each log (an .mcap or .db3 file, or a rosbag2 folder) is read, resampled (resample.py) and written as one
store episode per run of consecutive frames, keyed `<log name>/run-<k>`, into the dataset
`franka_teleop`. A re-run skips keys already written.

- state (15): fr3 joints 1-7 (rad), gripper width (m), TCP x, y, z (m) and quaternion x, y, z, w
  (base frame; from the pose topic, or FK of the joints when the log has none);
- action (7): the next frame's TCP motion, [dx, dy, dz] and [droll, dpitch, dyaw] of
  R_next · R^T (base frame), then the next frame's gripper opening width / 0.08 (1 = open): the
  delta-EEF + gripper encoding of the OXE part of the mixture. The last frame of a run has no
  next frame and is dropped (counted);
- cameras: primary (right), secondary (left), top, wrist, as the topic map names them (or as
  `--cameras auto` names them from the topics); image topics in no view are listed. A frame
  that does not decode counts as a missing message: the as-of sampling falls back to the
  camera's previous frame within its tolerance, else the frame is dropped; counted per camera;
- task text per frame: the operator's sub-task marks split the episode; segment k gets the k-th
  sub-task name when the log lists them, else the instruction. The instruction, sub-tasks, marks
  and drop counts go to `lola/franka_episodes.jsonl`.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from converters.franka.cameras import decode_frame
from converters.franka.read import Episode, LogError, Stream, read_episode
from converters.franka.resample import Resampled, Run, resample
from converters.franka.topics import TopicMap, load_topic_map
from converters.report import write_report
from lola_data.cache import build_store_cache
from lola_data.errors import LolaDataError
from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet
from lola_data.store import layout as store_layout
from lola_data.store import sidecar
from teleop import kinematics as kin

NAME = "franka_teleop"
META_FILE = "franka_episodes.jsonl"
GRIPPER_MAX = 0.08
STATE_NAMES = [f"joint_{i}" for i in range(1, 8)] + ["gripper_width", "ee_x", "ee_y", "ee_z", "ee_qx", "ee_qy",
                                                     "ee_qz", "ee_qw"]
ACTION_NAMES = ["delta_ee_x", "delta_ee_y", "delta_ee_z", "delta_ee_roll", "delta_ee_pitch", "delta_ee_yaw",
                "gripper_open"]


CAMERA_MODES = ("map", "auto", "none")  # the topic map's views, views named from the topics, no cameras


@dataclass
class FrankaOptions:
    topics: Path | None = None
    fps: int = 20
    instruction: str | None = None  # for logs without our episode metadata
    cameras: str = "map"  # one of CAMERA_MODES
    skip_bad: bool = False  # list a bad log in the report and convert the rest
    progress: bool = True
    cache: bool = True


def _is_log(p: Path) -> bool:
    return (p.is_file() and p.suffix in (".mcap", ".db3")) or (p / "metadata.yaml").exists()


def find_logs(src: Path) -> list[Path]:
    if src.is_file():
        return [src]
    if (src / "metadata.yaml").exists():
        return [src]  # one rosbag2 folder
    if src.is_dir():
        logs = sorted(p for p in src.iterdir() if _is_log(p))
        if logs:
            return logs
    raise LogError(f"{src}: no .mcap file or rosbag2 folder (metadata.yaml) or .db3 file here")


def _poses(streams: dict[str, Stream], run: Run) -> tuple[np.ndarray, np.ndarray]:
    """TCP positions [T, 3] and rotation matrices [T, 3, 3] of a run's frames."""
    if "pose" in run.index:
        vals = streams["pose"].values
        pos = np.array([vals[i][0] for i in run.index["pose"]])
        rot = np.array([kin.quat_matrix(vals[i][1]) for i in run.index["pose"]])
        return pos, rot
    arm = streams["arm"].values
    tcp = [kin.fk(arm[i]) for i in run.index["arm"]]
    return np.array([t[:3, 3] for t in tcp]), np.array([t[:3, :3] for t in tcp])


def frame_tasks(ep: Episode, run: Run, start_ns: int, default: str) -> list[str]:
    instruction = ep.metadata.get("instruction") or default
    subtasks = json.loads(ep.metadata.get("subtasks", "[]"))
    marks = np.array(json.loads(ep.metadata.get("marks_s", "[]")), float)
    t = (run.times - start_ns) / 1e9
    k = np.searchsorted(marks, t, side="right")  # marks passed so far
    return [subtasks[i] if i < len(subtasks) else instruction for i in k]


def run_columns(streams: dict[str, Stream], run: Run, views: list[str]) -> dict[str, np.ndarray]:
    """State, action and images of a run, minus its last frame (which has no next frame)."""
    arm, grip = streams["arm"].values, streams["gripper"].values
    joints = np.array([arm[i] for i in run.index["arm"]])
    width = np.array([grip[i] for i in run.index["gripper"]])
    pos, rot = _poses(streams, run)
    quat = np.array([kin.matrix_quat(r) for r in rot])
    state = np.concatenate([joints, width[:, None], pos, quat], 1)[:-1].astype(np.float32)
    drot = np.array([kin.matrix_rpy(rot[i + 1] @ rot[i].T) for i in range(len(rot) - 1)])
    action = np.concatenate([pos[1:] - pos[:-1], drot, np.clip(width[1:] / GRIPPER_MAX, 0, 1)[:, None]], 1)
    cols = {"observation.state": state, "action": action.astype(np.float32)}
    for view in views:
        frames = streams[f"camera:{view}"].values
        picks = run.index[f"camera:{view}"][:-1]
        cols[f"observation.images.{view}"] = np.stack([decode_frame(frames[i]) for i in picks])
    return cols


def schema_for(views: dict[str, tuple[int, int]], fps: int, topics: dict[str, str]) -> DatasetSchema:
    spec: dict = {"observation.state": {"dtype": "float32", "shape": [15], "names": STATE_NAMES},
                  "action": {"dtype": "float32", "shape": [7], "names": ACTION_NAMES}}
    for view, (h, w) in views.items():
        spec[f"observation.images.{view}"] = {"dtype": "video", "shape": [h, w, 3]}
    source = {"converter": "converters.franka", "dataset": NAME, "robot": "Franka Research 3",
              "action_encoding": "next-frame TCP delta xyz + rpy (base frame) + next-frame gripper width / 0.08 "
                                 "(1 = open)", "episode_meta": f"lola/{META_FILE}", "topics": topics}
    return DatasetSchema(fps=fps, features=FeatureSet.from_dict(spec), robot_type="franka_fr3", source=source)


@dataclass
class Checked:
    """A log resampled with its undecodable camera frames taken out."""
    streams: dict[str, Stream]
    res: Resampled
    shapes: dict[str, tuple[int, int]]  # view -> (height, width)
    undecodable: dict[str, int]  # view -> frames that did not decode


def _resample(ep: Episode, streams: dict[str, Stream], topics: TopicMap, fps: int) -> Resampled:
    required = ["arm", "gripper"] + (["pose"] if "pose" in streams else []) + \
        [f"camera:{v}" for v in ep.cameras.views]
    tol = {r: int(topics.tolerance(r) * 1e9) for r in required}
    return resample(streams, required, topics.reference, fps, tol, int(topics.max_gap_s * 1e9))


def check_frames(ep: Episode, topics: TopicMap, fps: int) -> Checked:
    """Decode every camera frame the runs pick; a frame that fails is taken out of its stream (as
    if it never arrived) and the log resampled, until every frame picked decodes."""
    streams = dict(ep.streams)
    bad: dict[str, set[int]] = {v: set() for v in ep.cameras.views}
    good: dict[str, set[int]] = {v: set() for v in ep.cameras.views}
    shapes: dict[str, tuple[int, int]] = {}
    while True:
        res = _resample(ep, streams, topics, fps)
        new = False
        for view, topic in ep.cameras.views.items():
            s = streams[f"camera:{view}"]
            for run in res.runs:
                for i in run.index[f"camera:{view}"]:  # the last frames too: they decide where runs end
                    position = int(s.order[i])
                    if position in good[view] or position in bad[view]:
                        continue
                    try:
                        img = decode_frame(s.values[i])
                    except LolaDataError as exc:
                        raise LogError(f"{ep.path}: camera {view} ({topic}): {exc}") from exc
                    if img is None:
                        bad[view].add(position)
                        new = True
                        continue
                    if shapes.setdefault(view, img.shape[:2]) != img.shape[:2]:
                        raise LogError(f"{ep.path}: camera {view} ({topic}): frame size {img.shape[1]}x{img.shape[0]} "
                                       f"after {shapes[view][1]}x{shapes[view][0]}")
                    good[view].add(position)
        if not new:
            return Checked(streams, res, shapes, {v: len(b) for v, b in bad.items() if b})
        streams.update({f"camera:{v}": ep.streams[f"camera:{v}"].without(b) for v, b in bad.items()})


def convert_log(path: Path, topics: TopicMap, opt: FrankaOptions, writer_for) -> dict:
    # a pose reference needs the pose topic; otherwise the pose is optional (FK of the joints)
    required = ("arm", "gripper") + (("pose",) if topics.reference == "pose" else ())
    ep = read_episode(path, topics, opt.cameras, required=required)
    chk = check_frames(ep, topics, opt.fps)
    used = {role: s.topic for role, s in ep.streams.items()}
    res, start = chk.res, int(ep.streams[topics.reference].times.min())
    messages = {name: {"type": t.msgtype, "read": t.count, "expected": t.expected} for name, t in ep.topics.items()}
    result = {"log": str(path), "cameras": dict(ep.cameras.views), "unmapped_image_topics": dict(ep.cameras.unmapped),
              "messages": messages,
              "undecodable_frames": chk.undecodable, "topics": used, "grid_frames": res.grid_frames,
              "dropped": dict(res.dropped), "clock_jumps": res.clock_jumps, "runs": len(res.runs),
              "runs_too_short": sum(len(r.times) < 2 for r in res.runs), "episodes_written": 0,
              "frames": int(sum(max(0, len(r.times) - 1) for r in res.runs)), "warnings": _warnings(ep, chk),
              "teleop_timing": json.loads(ep.metadata["timing"]) if "timing" in ep.metadata else None}
    if not result["frames"]:  # nothing to write: the dataset's schema is not this log's to fix
        result["warnings"].append(f"{path.name}: no frame has every stream fresh; nothing written")
        return result
    writer: DatasetWriter = writer_for({v: chk.shapes[v] for v in ep.cameras.views}, used)  # frames: all decoded
    # every check before the first episode, so a log that fails leaves nothing staged
    have = {k.rsplit(".", 1)[-1]: tuple(writer.schema.features[k].shape[:2]) for k in writer.schema.features.video_keys}
    if chk.shapes != have:
        def show(views: dict) -> str:
            return ", ".join(f"{v} {h}x{w}" for v, (h, w) in sorted(views.items())) or "none"
        raise LogError(f"{path}: cameras {show(chk.shapes)} (height x width); the dataset has {show(have)} "
                       f"(from its first log)")
    default = opt.instruction or path.stem.replace("_", " ")
    for k, run in enumerate(res.runs):
        key = f"{path.stem}/run-{k:03d}"
        if len(run.times) < 2 or writer.done(key):
            continue
        tasks = frame_tasks(ep, run, start, default)[:-1]
        meta = {"log": str(path), "instruction": ep.metadata.get("instruction") or default,
                "subtasks": json.loads(ep.metadata.get("subtasks", "[]")),
                "marks_s": json.loads(ep.metadata.get("marks_s", "[]")), "run": k,
                "start_s": round((int(run.times[0]) - start) / 1e9, 6)}
        sidecar.stage_meta(writer.store, NAME, key, meta)
        writer.add_episode(key, run_columns(chk.streams, run, sorted(have)), tasks)
        result["episodes_written"] += 1
    return result


def _warnings(ep: Episode, chk: Checked) -> list[str]:
    out = list(ep.warnings)
    if ep.cameras.unmapped:
        out.append(f"{ep.path.name}: image topics in no camera view: "
                   + ", ".join(f"{t} ({ty})" for t, ty in ep.cameras.unmapped.items()))
    return out + [f"{ep.path.name}: camera {v}: {n} frame(s) did not decode (treated as missing)"
                  for v, n in chk.undecodable.items()]


def run_franka(src: str | Path, store: str | Path, opt: FrankaOptions) -> dict:
    src, store = Path(src), Path(store)
    if opt.cameras not in CAMERA_MODES:
        raise LolaDataError(f"--cameras {opt.cameras!r}: one of auto, none (default: the topic map's views)")
    topics = load_topic_map(opt.topics)
    logs = find_logs(src)
    print(f"converting {len(logs)} Franka log(s) at {opt.fps} fps -> {store / NAME}")
    t0 = time.perf_counter()
    results, bad = [], []
    with ExitStack() as stack:  # the writer seals on a clean exit; on an error its episodes stay staged
        writers: list[DatasetWriter] = []

        def writer_for(views, used):  # the first log's cameras fix the dataset's schema
            if not writers:
                writers.append(stack.enter_context(DatasetWriter(store, NAME, schema_for(views, opt.fps, used))))
            return writers[0]

        for path in tqdm(logs, desc="franka", unit="log", disable=not opt.progress):
            try:
                results.append(convert_log(path, topics, opt, writer_for))
            except LolaDataError as exc:
                if not opt.skip_bad:
                    raise
                bad.append({"log": str(path), "error": str(exc)})
                tqdm.write(f"lola-data: skipped: {exc}", file=sys.stderr)
                continue
            if opt.cameras == "auto":
                views = ", ".join(f"{v} <- {t}" for v, t in results[-1]["cameras"].items())
                tqdm.write(f"{path.name}: cameras {views}")
            for w in results[-1]["warnings"]:
                tqdm.write(f"lola-data: warning: {w}", file=sys.stderr)
    if not results:
        raise LogError(f"{src}: none of {len(logs)} log(s) converted; the 'lola-data: skipped:' lines above say why")
    if not any(r["frames"] for r in results):
        drops = sum((Counter(r["dropped"]) for r in results), Counter())
        raise LogError(f"{src}: no frame has every stream fresh (dropped: "
                       f"{', '.join(f'{k} {v}' for k, v in sorted(drops.items())) or 'none'}); nothing written")
    sidecar.merge_meta(store, NAME, META_FILE)
    if opt.cache and (store / NAME / store_layout.INFO_PATH).exists():
        build_store_cache(store, [NAME], progress=opt.progress)
    report = {"src": str(src), "store": str(store), "dataset": NAME, "fps": opt.fps,
              "seconds": round(time.perf_counter() - t0, 3), "logs": results, "bad_logs": bad}
    path = write_report(store, "franka", report)
    frames = sum(r["frames"] for r in results)
    drops = sum(sum(r["dropped"].values()) for r in results)
    print(f"{sum(r['episodes_written'] for r in results)} episodes, {frames} frames; {drops} frames dropped "
          f"(stale or missing streams); {len(bad)} bad log(s) skipped; report: {path}")
    return report
