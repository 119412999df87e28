"""Read one log (an .mcap file, a .db3 file or a rosbag2 folder) into time-stamped streams by role.

`sources` opens the log and keeps the raw messages of candidate topics; here each role gets its
topic (the first candidate present; several roles may share one topic), the topic's message
type is checked against what the role accepts before anything is decoded, and every message is
decoded once per topic and reduced to what each role takes (joints by name, the pose, the
image payload). Stamps: the message header's stamp when set (a protobuf `timestamp` for
Foxglove-style messages), else the log time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from converters.franka import roles as R
from converters.franka.cameras import CameraPlan, plan_cameras
from converters.franka.sources import LogContents, LogError, Topic, open_log
from converters.franka.topics import TopicMap
from lola_data.errors import LolaDataError

__all__ = ["Episode", "LogError", "Stream", "read_episode"]


@dataclass
class Stream:
    topic: str
    times: np.ndarray  # int64 ns, in file order
    order: np.ndarray  # int64 position of each message in the file (all topics)
    values: list

    def without(self, positions: set[int]) -> "Stream":
        keep = np.array([int(p) not in positions for p in self.order], bool)
        return Stream(self.topic, self.times[keep], self.order[keep], [v for v, k in zip(self.values, keep) if k])


@dataclass
class Episode:
    path: Path
    streams: dict[str, Stream]
    metadata: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    topics: dict[str, Topic] = field(default_factory=dict)  # every topic in the log: type and counts
    cameras: CameraPlan = field(default_factory=lambda: CameraPlan({}))


def _stamp(msg: Any, log_time: int) -> int:
    h = R.field(msg, "header") if R.has(msg, "header") else None
    if h is None:
        ts = getattr(msg, "timestamp", None)  # Foxglove-style protobuf: google.protobuf.Timestamp
        if ts is not None and hasattr(ts, "seconds"):
            t = int(ts.seconds) * 1_000_000_000 + int(ts.nanos)
            return t if t > 0 else log_time
        return log_time
    st = R.field(h, "stamp")
    t = int(R.field(st, "sec")) * 1_000_000_000 + int(R.field(st, "nanosec"))
    return t if t > 0 else log_time


def _extractor(role: str, where: str, topics: TopicMap) -> Callable[[Any, int], Any]:
    kind = R.role_kind(role)
    if kind == "arm":
        return R.JointPicker(where, "arm", topics.arm_joints)
    if kind == "gripper":  # each finger is half the opening width
        pick = R.JointPicker(where, "gripper", topics.gripper_joints)
        return lambda msg, k: float(np.sum(pick(msg, k)))
    if kind == "pose":
        return lambda msg, k: R.pose(msg)
    if kind == "camera":
        return lambda msg, k: R.image(msg)
    return lambda msg, k: R.joy(msg)


def _pick(roles: dict[str, tuple[str, ...]], present: dict[str, str]) -> dict[str, str]:
    return {role: next(t for t in cands if t in present) for role, cands in roles.items()
            if any(t in present for t in cands)}


def _decode_topic(log: LogContents, topic: str, roles: list[str], topics: TopicMap) -> dict[str, Stream]:
    decode = log.decoder(topic)
    where = f"{log.path}: topic {topic}"
    extract = {r: _extractor(r, where, topics) for r in roles}
    items = log.messages.get(topic, [])
    cols: dict[str, list] = {r: [] for r in roles}
    stamps = []
    for k, (_, log_time, data) in enumerate(items):
        try:
            msg = decode(data)
        except Exception as exc:  # the CDR/JSON/protobuf decoders raise many types
            raise LogError(f"{where}: message {k} does not decode as {log.topics[topic].msgtype} "
                           f"({type(exc).__name__})") from exc
        stamps.append(_stamp(msg, log_time))
        for r in roles:
            try:
                cols[r].append(extract[r](msg, k))
            except (AttributeError, KeyError, TypeError, ValueError) as exc:
                raise LogError(f"{where}: message {k}: not what the {r} role reads ({type(exc).__name__}: {exc})") \
                    from exc
    times = np.array(stamps, np.int64)
    order = np.array([p for p, _, _ in items], np.int64)
    return {r: Stream(topic, times, order, cols[r]) for r in roles}


def _check_types(path: Path, chosen: dict[str, str], types: dict[str, str]) -> None:
    for role, topic in chosen.items():
        if not R.accepts(role, types[topic]):
            raise LogError(f"{path}: topic {topic} carries {types[topic] or 'schemaless messages'}; the {role} role "
                           f"takes {' or '.join(R.ROLE_TYPES[R.role_kind(role)])}")


def read_episode(path: Path, topics: TopicMap, camera_mode: str = "map", required: tuple[str, ...] = ("arm", "gripper"),
                 optional: tuple[str, ...] = ("pose",)) -> Episode:
    """The streams of the `required` roles, the `optional` ones the log has, and the cameras."""
    roles = {r: c for r, c in topics.roles().items() if r in required or r in optional}
    candidates = {t for cands in roles.values() for t in cands} | {t for c in topics.cameras.values() for t in c}
    auto = camera_mode == "auto"
    log = open_log(path, lambda topic, msgtype: topic in candidates or (auto and R.is_image_type(msgtype)))
    types = {name: t.msgtype for name, t in log.topics.items()}
    chosen = _pick(roles, types)
    missing = [r for r in required if r not in chosen]
    if missing:
        need = "; ".join(f"{r}: one of {', '.join(roles[r])}" for r in missing)
        found = ", ".join(f"{t} ({ty or 'no schema'})" for t, ty in sorted(types.items())) or "none"
        raise LogError(f"{path}: missing topics for {need}. The file has: {found}")
    _check_types(path, chosen, types)  # before anything is decoded
    plan = plan_cameras(str(path), types, topics.cameras, camera_mode, topics.explicit_cameras)
    cams = {f"camera:{v}": t for v, t in plan.views.items()}
    _check_types(path, cams, types)
    chosen.update(cams)
    warnings = list(log.warnings)
    for role, topic in list(chosen.items()):
        if log.topics[topic].count:
            continue
        if role in required or role.startswith("camera:"):
            raise LogError(f"{path}: topic {topic} ({role}) holds no messages")
        del chosen[role]  # an optional stream: the pose comes from FK of the joints instead
        warnings.append(f"{path.name}: topic {topic} ({role}) holds no messages; not used")
    by_topic: dict[str, list[str]] = {}
    for role, topic in chosen.items():
        by_topic.setdefault(topic, []).append(role)
    streams: dict[str, Stream] = {}
    for topic, rs in by_topic.items():
        try:
            streams.update(_decode_topic(log, topic, rs, topics))
        except LolaDataError as exc:
            if any(r in required or r.startswith("camera:") for r in rs):
                raise
            raise LogError(f"{exc} (the {', '.join(rs)} role is optional: `{rs[0]}: []` in a --topics map leaves "
                           "it out)") from exc
    return Episode(path, streams, log.metadata, warnings, log.topics, plan)
