"""Read one episode (an .mcap file or a rosbag2 folder) into time-stamped streams by role.

MCAP files are read in one streaming pass with the `mcap` library (file order kept, so a clock
jump can be placed; a truncated file yields what precedes the damage, with a warning). CDR
messages are decoded with rosbags, from the message definitions embedded in the file; JSON
channels as JSON; protobuf channels with mcap_protobuf from the schema's descriptors (fields
named as in the ROS messages; stamps from `header.stamp` or a Foxglove-style `timestamp`). rosbag2 folders (metadata.yaml + mcap/db3) are read with rosbags'
AnyReader. Stamps: the message header's stamp when set, else the log time.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lola_data.errors import LolaDataError


class LogError(LolaDataError):
    """A log cannot be read or lacks the topics a role needs."""


@dataclass
class Stream:
    topic: str
    times: np.ndarray  # int64 ns, in file order
    order: np.ndarray  # int64 position of each message in the file (all topics)
    values: list


@dataclass
class Episode:
    path: Path
    streams: dict[str, Stream]
    metadata: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    topics: dict[str, str] = field(default_factory=dict)  # every topic in the file -> its type


def _stamp(msg: Any, log_time: int) -> int:
    h = getattr(msg, "header", None)
    if h is None and isinstance(msg, dict):
        h = msg.get("header")
    if h is None:
        ts = getattr(msg, "timestamp", None)  # Foxglove-style protobuf: google.protobuf.Timestamp
        if ts is not None and hasattr(ts, "seconds"):
            t = int(ts.seconds) * 1_000_000_000 + int(ts.nanos)
            return t if t > 0 else log_time
        return log_time
    st = h.stamp if not isinstance(h, dict) else h.get("stamp", {})
    sec = st.sec if not isinstance(st, dict) else st.get("sec", 0)
    nsec = st.nanosec if not isinstance(st, dict) else st.get("nanosec", 0)
    t = int(sec) * 1_000_000_000 + int(nsec)
    return t if t > 0 else log_time


def _field(msg: Any, name: str) -> Any:
    return msg[name] if isinstance(msg, dict) else getattr(msg, name)


def _has(msg: Any, name: str) -> bool:
    return name in msg if isinstance(msg, dict) else hasattr(msg, name)


def extract(role: str, msg: Any) -> Any:
    """The part of a message a role needs."""
    if role == "arm":
        names = list(_field(msg, "name"))
        pos = np.asarray(_field(msg, "position"), np.float64)
        if names and len(names) == len(pos):  # order by joint number, ignore anything else on the topic
            arm = sorted((n for n in names if n.rstrip("0123456789").endswith("joint") and "finger" not in n),
                         key=lambda n: int("".join(c for c in n if c.isdigit()) or 0))
            if len(arm) >= 7:
                pos = np.array([pos[names.index(n)] for n in arm[:7]])
        return pos[:7]
    if role == "gripper":  # fingers are each half the width
        return float(np.sum(np.asarray(_field(msg, "position"), np.float64)[:2]))
    if role == "pose":  # PoseStamped, or FrankaRobotState whose o_t_ee is the measured EE pose
        p = _field(_field(msg, "o_t_ee") if _has(msg, "o_t_ee") else msg, "pose")
        pos, ori = _field(p, "position"), _field(p, "orientation")
        return (np.array([_field(pos, k) for k in "xyz"], np.float64),
                np.array([_field(ori, k) for k in "xyzw"], np.float64))
    if role.startswith("camera:"):
        return bytes(np.asarray(_field(msg, "data"), np.uint8).tobytes())
    if role == "joy":
        return {"axes": np.asarray(_field(msg, "axes"), np.float32), "buttons": np.asarray(_field(msg, "buttons"), np.int32)}
    raise ValueError(role)


def _pick(roles: dict[str, tuple[str, ...]], present: dict[str, str]) -> dict[str, str]:
    return {role: next(t for t in cands if t in present) for role, cands in roles.items()
            if any(t in present for t in cands)}


def _register(ts, name: str, text: str) -> str:
    """Make the typestore know a ros2msg schema (main type + `MSG: pkg/Type` blocks); its full name."""
    from rosbags.typesys import get_types_from_msg

    full = name if "/msg/" in name else name.replace("/", "/msg/", 1)
    if full in ts.types:
        return full
    blocks, current, body = {}, full, []
    for line in text.splitlines():
        if line.startswith("==="):
            blocks[current], body = "\n".join(body), []
        elif line.startswith("MSG: "):
            dep = line[5:].strip()
            current = dep if "/msg/" in dep else dep.replace("/", "/msg/", 1)
        else:
            body.append(line)
    blocks[current] = "\n".join(body)
    types = {}
    for typename, msgdef in blocks.items():
        if typename not in ts.types:
            types.update(get_types_from_msg(msgdef, typename))
    ts.register(types)
    return full


def _read_mcap(path: Path, roles: dict[str, tuple[str, ...]]):
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    from teleop.mcap_out import typestore

    ts = typestore()
    schemas, channels, metadata, warnings = {}, {}, {}, []
    wanted = {t for cands in roles.values() for t in cands}
    raw: dict[int, list] = {}  # kept only for candidate topics (channels come before their messages)
    position = 0
    try:
        with open(path, "rb") as f:
            for rec in StreamReader(f).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Metadata):
                    metadata.update(rec.metadata)
                elif isinstance(rec, Message):
                    if channels.get(rec.channel_id) is not None and channels[rec.channel_id].topic in wanted:
                        raw.setdefault(rec.channel_id, []).append((position, rec.log_time, rec.data))
                    position += 1
    except (McapError, EOFError, ValueError, OSError, struct.error) as exc:
        if position == 0:
            raise LogError(f"{path}: not a readable MCAP file ({type(exc).__name__}: {exc})") from exc
        warnings.append(f"{path.name}: truncated or damaged after {position} messages "
                        f"({type(exc).__name__}); converting what precedes it")
    present = {c.topic: (schemas[c.schema_id].name if c.schema_id in schemas else "") for c in channels.values()}
    chosen = _pick(roles, present)
    streams = {}
    by_topic = {c.topic: c for c in channels.values()}
    for role, topic in chosen.items():
        ch = by_topic[topic]
        schema = schemas.get(ch.schema_id)
        if ch.message_encoding == "cdr":
            if schema is None:
                raise LogError(f"{path}: topic {topic} has no schema to decode its CDR messages")
            full = _register(ts, schema.name, schema.data.decode())
            decode = lambda data, full=full: ts.deserialize_cdr(data, full)  # noqa: E731
        elif ch.message_encoding == "json":
            decode = lambda data: json.loads(data)  # noqa: E731
        elif ch.message_encoding == "protobuf":
            from mcap_protobuf.decoder import DecoderFactory  # the schema's FileDescriptorSet decodes it

            decode = DecoderFactory().decoder_for("protobuf", schema)
        else:
            raise LogError(f"{path}: topic {topic} uses message encoding {ch.message_encoding!r}; "
                           f"supported: cdr (ROS 2), json, protobuf")
        items = raw.get(ch.id, [])
        msgs = [decode(d) for _, _, d in items]
        streams[role] = Stream(topic, np.array([_stamp(m, lt) for m, (_, lt, _) in zip(msgs, items)], np.int64),
                               np.array([p for p, _, _ in items], np.int64), [extract(role, m) for m in msgs])
    return streams, metadata, warnings, present


def _read_rosbag2(path: Path, roles: dict[str, tuple[str, ...]]):
    from rosbags.highlevel import AnyReader

    try:
        reader = AnyReader([path])
        reader.open()
    except Exception as exc:  # rosbags raises several types for unreadable bags
        raise LogError(f"{path}: cannot open the rosbag2 folder ({type(exc).__name__}: {exc})") from exc
    try:
        present = {c.topic: c.msgtype for c in reader.connections}
        chosen = _pick(roles, present)
        cols: dict[str, list] = {r: [] for r in chosen}
        wanted = {t: r for r, t in chosen.items()}
        conns = [c for c in reader.connections if c.topic in wanted]
        for position, (conn, log_time, data) in enumerate(reader.messages(connections=conns) if conns else ()):
            msg = reader.deserialize(data, conn.msgtype)
            role = wanted[conn.topic]
            cols[role].append((position, _stamp(msg, log_time), extract(role, msg)))
    finally:
        reader.close()
    streams = {r: Stream(chosen[r], np.array([t for _, t, _ in v], np.int64), np.array([p for p, _, _ in v], np.int64),
                         [x for _, _, x in v]) for r, v in cols.items()}
    return streams, {}, [], present


def read_episode(path: Path, roles: dict[str, tuple[str, ...]], required: tuple[str, ...]) -> Episode:
    if path.is_dir():
        if not (path / "metadata.yaml").exists():
            raise LogError(f"{path}: not a rosbag2 folder (no metadata.yaml)")
        streams, meta, warnings, present = _read_rosbag2(path, roles)
    else:
        streams, meta, warnings, present = _read_mcap(path, roles)
    missing = [r for r in required if r not in streams or not len(streams[r].times)]
    if missing:
        need = "; ".join(f"{r}: one of {', '.join(roles[r])}" for r in missing)
        found = ", ".join(f"{t} ({ty})" for t, ty in sorted(present.items())) or "none"
        raise LogError(f"{path}: missing topics for {need}. The file has: {found}")
    return Episode(path, streams, meta, warnings, present)
