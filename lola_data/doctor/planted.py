"""Datasets with planted defects, one dataset per defect class, written through the store writer:
what the doctor's tests and `benchmarks/bench_doctor.py` run the doctor and its peers on.

A clean episode is a 6-joint arm (angles in radians) with a gripper, commanded by absolute joint
targets (`action.joint_k[t]` = `state.joint_k[t + 1]`, the encoding that lets a peer compare
action and state dim by dim) and a gripper command in [0, 1] (1 = open), seen by two 64 px
cameras whose scene moves every frame. `plant(name, ...)` alters chosen episodes of a dataset in
exactly one way per class (below); everything is a pure function of (class, seed, episode).

The one defect the writer cannot take is a timestamp off the 1/fps grid (it writes
`frame_index / fps` itself): that class is planted by rewriting the written data file's
`timestamp` column, as a hand-edited or foreign-written dataset would have it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lola_data.store import sidecar
from lola_data.store.features import FeatureSet
from lola_data.store.seal import DatasetSchema
from lola_data.store.video import VideoEncoding
from lola_data.store.writer import DatasetWriter, episode_key

JOINTS = [f"joint_{i}" for i in range(1, 7)]
STATE_NAMES = JOINTS + ["gripper_width"]
ACTION_NAMES = JOINTS + ["gripper_open"]
CAMERAS = ("primary", "wrist")
TASKS = {1: "pick up the red block", 2: "put the cup in the sink", 3: "open the top drawer",
         4: "stack the green cube on the blue one"}
SIZE = 64
META_FILE = "planted_episodes.jsonl"

# class -> (what is planted, the doctor's rules that detect it)
CLASSES = {
    "frozen_action": "the action repeats one vector for a third of the episode",
    "frozen_state": "the state repeats one vector for half the episode, mid-episode",
    "jerky_action": "a one-frame spike of 1.2 rad in every joint command, which the arm follows",
    "angle_wrap": "joint_3's angle crosses pi and is stored wrapped to (-pi, pi]",
    "gripper_range": "the gripper command reads 1.8 (its range is [0, 1]) on three frames",
    "gripper_inert": "the gripper never moves in a 'pick up' episode",
    "stuck_dim": "joint_2 never moves in the episode (it moves in every other)",
    "saturated": "joint_4 is clipped below its commanded target for 40% of the episode",
    "action_state_mismatch": "joint_1's command is mirrored about its mean (a sign error)",
    "timestamp_drift": "the timestamps run 2% slow (rewritten after the writer)",
    "short_episode": "the episode has 8 frames (0.8 s)",
    "duration_outlier": "the episode is 5x the others' length",
    "duplicate_episode": "the episode is a copy of episode 0",
    "instruction_missing": "the instruction is blank",
    "placeholder_instruction": "the instruction is a placeholder ('test', 'asdf', 'todo', 'task 3')",
    "instruction_shared": "two source tasks carry one instruction text",
    "history_clamped": "the episode has 20 frames: most anchors' 25-frame history precedes its start",
    "horizon_past_end": "the episode has 12 frames: most anchors' 16-step chunk runs past its end",
    "camera_black": "the primary camera is black",
    "camera_overexposed": "the primary camera is white",
    "camera_flat": "the primary camera is one flat grey",
    "camera_frozen": "the wrist camera repeats one frame for half the episode while the primary moves",
}
CAMERA_CLASSES = ("camera_black", "camera_overexposed", "camera_flat", "camera_frozen")
LOLA_CLASSES = ("history_clamped", "horizon_past_end", "instruction_missing", "instruction_shared")


@dataclass(frozen=True)
class Planted:
    name: str
    klass: str | None  # None: a clean dataset
    episodes: int
    planted: tuple[int, ...]  # episode indices carrying the defect


def features(cameras: tuple[str, ...] = CAMERAS) -> FeatureSet:
    spec = {"observation.state": {"dtype": "float32", "shape": [len(STATE_NAMES)], "names": STATE_NAMES},
            "action": {"dtype": "float32", "shape": [len(ACTION_NAMES)], "names": ACTION_NAMES}}
    for cam in cameras:
        spec[f"observation.images.{cam}"] = {"dtype": "video", "shape": [SIZE, SIZE, 3]}
    return FeatureSet.from_dict(spec)


def _trajectory(rng: np.random.Generator, length: int, fps: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(length + 1) / fps
    amp, freq = rng.uniform(0.3, 0.8, 6), rng.uniform(0.1, 0.3, 6)
    phase, centre = rng.uniform(0, 2 * np.pi, 6), rng.uniform(-1.0, 1.0, 6)
    q = centre + amp * np.sin(2 * np.pi * freq * t[:, None] + phase)  # [T + 1, 6]
    close = int(length * rng.uniform(0.3, 0.5))
    open_ = int(length * rng.uniform(0.7, 0.9))
    command = np.ones(length + 1)
    command[close:open_] = 0.0
    width = 0.08 * np.convolve(command, np.ones(3) / 3, mode="same")  # the fingers follow within a few frames
    width[:2], width[-2:] = 0.08 * command[:2], 0.08 * command[-2:]
    state = np.concatenate([q, width[:, None]], axis=1)[:length]
    action = np.concatenate([q[1:], command[:-1, None]], axis=1)  # targets: the next state
    return state, action


def _render(state: np.ndarray, camera: int, seed: int) -> np.ndarray:
    """[T, 64, 64, 3]: a lit table, a disc that follows joints 1-2, a bar that sweeps with time."""
    T = len(state)
    yy, xx = np.mgrid[0:SIZE, 0:SIZE].astype(np.float32)
    rng = np.random.default_rng(seed * 7 + camera)
    texture = rng.uniform(-12, 12, (SIZE, SIZE, 1)).astype(np.float32)
    base = np.array([[90, 120, 160], [150, 110, 80]][camera], np.float32) * (0.6 + 0.4 * yy[..., None] / SIZE)
    cx = SIZE * (0.5 + 0.35 * np.sin(state[:, 0] + camera))[:, None, None]
    cy = SIZE * (0.5 + 0.35 * np.sin(state[:, 1]))[:, None, None]
    disc = ((xx - cx) ** 2 + (yy - cy) ** 2 < 100)[..., None]
    bar = (np.abs(xx - (np.arange(T)[:, None, None] * 3 % SIZE)) < 3)[..., None]
    img = np.where(disc, np.float32([220, 40, 40]), base + texture)
    img = np.where(bar, np.float32([30, 30, 30]), img)
    return np.clip(img, 0, 255).astype(np.uint8)


def _episode(klass: str | None, e: int, planted: bool, seed: int, fps: int, length: int,
             cameras: tuple[str, ...]) -> dict:
    rng = np.random.default_rng([seed, e])
    if planted and klass == "short_episode":
        length = 8
    elif planted and klass == "duration_outlier":
        length *= 5
    elif planted and klass == "history_clamped":
        length = 20
    elif planted and klass == "horizon_past_end":
        length = 12
    state, action = _trajectory(rng, length, fps)
    task_id = 1 + e % 4
    task = TASKS[task_id]
    images = {}
    third, mid = length // 3, length // 2
    if planted:
        if klass == "frozen_action":
            action[third:2 * third] = action[third]
        elif klass == "frozen_state":
            state[length // 4:length // 4 + mid] = state[length // 4]
        elif klass == "jerky_action":
            action[mid, :6] += 1.2
            state[mid + 1, :6] += 1.2
        elif klass == "angle_wrap":
            q3 = np.concatenate([state[:, 2], action[-1:, 2]])
            q3 = q3 + (np.pi + 0.05 - q3[mid])  # crosses pi near the middle of the episode
            q3 = (q3 + np.pi) % (2 * np.pi) - np.pi
            state[:, 2], action[:, 2] = q3[:-1], q3[1:]
        elif klass == "gripper_range":
            action[mid:mid + 3, 6] = 1.8
        elif klass == "gripper_inert":
            state[:, 6], action[:, 6] = 0.08, 1.0
            task_id, task = 1, TASKS[1]
        elif klass == "stuck_dim":
            state[:, 1] = state[0, 1]
            action[:, 1] = state[0, 1]
        elif klass == "saturated":
            limit = np.quantile(state[:, 3], 0.6)
            state[:, 3] = np.minimum(state[:, 3], limit)  # the command (the action) still asks for more
        elif klass == "action_state_mismatch":
            action[:, 0] = 2 * action[:, 0].mean() - action[:, 0]  # joint_1's command is mirrored
        elif klass == "instruction_missing":
            task = "   "
        elif klass == "placeholder_instruction":
            task = ("test", "asdf", "todo", "task 3")[e % 4]
        elif klass == "instruction_shared":
            task_id, task = 5 + e % 2, "tidy up the table"  # two unrelated source tasks, one text
    for c, cam in enumerate(CAMERAS):
        if cam in cameras:
            images[cam] = _render(state, c, seed * 1000 + e)
    if planted and klass == "camera_black":
        images["primary"][:] = 0
    elif planted and klass == "camera_overexposed":
        images["primary"][:] = 255
    elif planted and klass == "camera_flat":
        images["primary"][:] = 128
    elif planted and klass == "camera_frozen":
        images["wrist"][length // 4:length // 4 + mid] = images["wrist"][length // 4]
    columns = {"observation.state": state.astype(np.float32), "action": action.astype(np.float32),
               **{f"observation.images.{cam}": img for cam, img in images.items()}}
    return {"columns": columns, "task": task, "task_id": task_id}


def _planted_episodes(klass: str | None, episodes: int) -> tuple[int, ...]:
    if klass is None:
        return ()
    if klass == "duration_outlier":
        return (episodes // 2,)
    if klass == "instruction_shared":
        return tuple(range(1, episodes, 3)) + tuple(range(2, episodes, 3))
    return tuple(range(1, episodes, 3))


def plant(store: Path, name: str, klass: str | None, *, episodes: int = 6, length: int = 40, fps: int = 10,
          seed: int = 0, cameras: tuple[str, ...] = CAMERAS, vcodec: str = "libsvtav1") -> Planted:
    """Write dataset `name` with `klass` planted (None: clean) and return which episodes carry it.
    `cameras=()` writes no video (fast, for the numeric classes); `vcodec` as `VideoEncoding`'s."""
    if klass is not None and klass not in CLASSES:
        raise ValueError(f"unknown defect class {klass!r}")
    if klass in CAMERA_CLASSES and set(cameras) != set(CAMERAS):
        raise ValueError(f"class {klass!r} is planted in the cameras {CAMERAS}")
    planted = tuple(sorted(_planted_episodes(klass, episodes)))
    _write(store, name, {e: klass for e in planted}, episodes=episodes, length=length, fps=fps, seed=seed,
           cameras=cameras, vcodec=vcodec)
    return Planted(name, klass, episodes, planted)


def mixed(store: Path, name: str, classes, *, clean: int = 8, length: int = 40, fps: int = 10,
          vcodec: str = "libx264") -> dict[str, tuple[int, ...]]:
    """One dataset holding every class in `classes`, each in its own episode(s) among `clean` clean
    ones (episode 0 is clean, the original of the duplicate): a small corpus in one write, for
    tests. Returns the planted episodes per class."""
    where: dict[str, tuple[int, ...]] = {}
    plan: dict[int, str] = {}
    e = clean
    for klass in classes:
        n = 2 if klass == "instruction_shared" else 1  # two source tasks share one text
        where[klass] = tuple(range(e, e + n))
        plan.update({k: klass for k in where[klass]})
        e += n
    _write(store, name, plan, episodes=e, length=length, fps=fps, seed=0, cameras=CAMERAS, vcodec=vcodec)
    return where


def _write(store: Path, name: str, plan: dict[int, str], *, episodes: int, length: int, fps: int, seed: int,
           cameras: tuple[str, ...], vcodec: str) -> None:
    klasses = sorted(set(plan.values()))
    schema = DatasetSchema(fps=fps, features=features(cameras), robot_type="planted_arm", video=VideoEncoding(vcodec),
                           source={"converter": "lola_data.doctor.planted", "dataset": name, "defects": klasses,
                                   "action_encoding": "absolute joint targets (radians), gripper command 1 = open"})
    eps = [_episode(plan.get(e), e, e in plan, seed, fps, length, cameras) for e in range(episodes)]
    for e, klass in plan.items():
        if klass == "duplicate_episode":
            eps[e] = {**eps[0], "columns": {k: v.copy() for k, v in eps[0]["columns"].items()}}
    with DatasetWriter(store, name, schema) as writer:
        for e, ep in enumerate(eps):
            key = episode_key(e)
            sidecar.stage_meta(writer.store, name, key, {"task_id": ep["task_id"], "instruction": ep["task"]})
            writer.add_episode(key, ep["columns"], ep["task"])
    sidecar.merge_meta(Path(store), name, META_FILE)
    drift = {e for e, k in plan.items() if k == "timestamp_drift"}
    if drift:
        _slow_clock(Path(store) / name, drift, fps)


def _slow_clock(root: Path, episodes: set[int], fps: int) -> None:
    """Rewrite the timestamp column: the planted episodes' clock runs 2% slow."""
    for path in sorted((root / "data").glob("*/*.parquet")):
        t = pq.read_table(path)
        ep = t.column("episode_index").to_numpy()
        fi = t.column("frame_index").to_numpy()
        ts = np.where(np.isin(ep, list(episodes)), fi * 1.02 / fps, fi / fps).astype(np.float32)
        t = t.set_column(t.schema.get_field_index("timestamp"), "timestamp", pa.array(ts, pa.float32()))
        tmp = path.with_suffix(".tmp")
        pq.write_table(t, tmp)
        tmp.replace(path)


def corpus(store: Path, *, episodes: int = 6, length: int = 40, classes=None, clean: int = 1,
           numeric_cameras: tuple[str, ...] = CAMERAS, vcodec: str = "libsvtav1") -> list[Planted]:
    """One dataset per defect class (`planted_<class>`) and `clean` clean ones (`planted_clean_<i>`);
    `numeric_cameras=()` leaves the cameras out of the datasets whose defect is not a camera's."""
    out = [plant(store, f"planted_clean_{i}", None, episodes=episodes, length=length, seed=100 + i, vcodec=vcodec)
           for i in range(clean)]
    for i, klass in enumerate(classes or CLASSES):
        n = max(episodes, 12) if klass == "duration_outlier" else episodes  # z > 3 needs 11+ episodes
        cams = CAMERAS if klass in CAMERA_CLASSES else numeric_cameras
        out.append(plant(store, f"planted_{klass}", klass, episodes=n, length=length, seed=i, cameras=cams,
                         vcodec=vcodec))
    (Path(store) / "planted.json").write_text(json.dumps([p.__dict__ for p in out], indent=1))
    return out
