"""Open a ROS 2 / MCAP log as raw messages per topic: an .mcap file, a .db3 file, or a rosbag2
folder (metadata.yaml + mcap or sqlite3 storage files).

- MCAP: one streaming pass with the `mcap` library, in file order (so a clock jump can be
  placed); a truncated file yields what precedes the damage, with a warning. Per-channel counts
  are checked against the file's Statistics record when it has one.
- sqlite3: rosbags' reader on the bare .db3 file, with a default ROS 2 typestore for bags that
  embed no message definitions (every rosbag2 before Iron).
- rosbag2 folders: the storage files metadata.yaml lists, each read as above, in order; the
  metadata's per-topic counts must equal what the files hold. zstd compression (rosbag2's
  `--compression-mode file|message`) is undone: whole files into a temporary folder, or each
  message's bytes. rosbags' folder reader is not
  used: it yields zero messages for some folders whose files it reads fully, and a service-event
  schema anywhere in an MCAP folder stops it from opening.

Every topic is counted; only the messages of topics `want(topic, msgtype)` selects are kept.
A topic's decoder is built only when asked for, so schemas of topics nobody uses (service
events, unknown types) are never parsed.
"""

from __future__ import annotations

import json
import shutil
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

from converters.franka.decode import cdr_decoder, db3_decoder
from lola_data.errors import LolaDataError

Want = Callable[[str, str], bool]


class LogError(LolaDataError):
    """A log cannot be read or lacks the topics a role needs."""


@dataclass
class Topic:
    name: str
    msgtype: str  # the schema's type name as the file gives it ('' for a schemaless channel)
    encoding: str  # message encoding: cdr, json, protobuf, ...
    count: int = 0  # messages read (or held by the storage, for topics not kept)
    expected: int | None = None  # the file's or the metadata's own count
    decoder: Callable[[], Callable[[bytes], Any]] | None = None  # builds the decoder on demand


@dataclass
class LogContents:
    path: Path
    topics: dict[str, Topic]
    messages: dict[str, list[tuple[int, int, bytes]]]  # kept topic -> (file position, log time ns, data)
    metadata: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def decoder(self, topic: str) -> Callable[[bytes], Any]:
        t = self.topics[topic]
        if t.decoder is None:
            raise LogError(f"{self.path}: topic {topic} has no decoder for message encoding {t.encoding!r}; "
                           "supported: cdr (ROS 2), json, protobuf")
        return t.decoder()


def _mcap_decoder(path: Path, topic: str, encoding: str, schema) -> Callable[[], Callable[[bytes], Any]] | None:
    if encoding == "cdr":
        return lambda: cdr_decoder(path, topic, schema)
    if encoding == "json":
        return lambda: json.loads
    if encoding == "protobuf" and schema is not None:
        def protobuf():
            from mcap_protobuf.decoder import DecoderFactory  # the schema's FileDescriptorSet decodes it

            return DecoderFactory().decoder_for("protobuf", schema)
        return protobuf
    return None


def read_mcap(path: Path, want: Want, position0: int = 0) -> LogContents:
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Metadata, Schema, Statistics
    from mcap.stream_reader import StreamReader

    schemas, channels, metadata, warnings = {}, {}, {}, []
    counts: dict[int, int] = {}
    stats = None
    kept: dict[int, list] = {}
    keep: dict[int, bool] = {}
    position = 0
    try:
        with open(path, "rb") as f:
            for rec in StreamReader(f).records:
                if isinstance(rec, Message):
                    counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                    if keep.get(rec.channel_id):
                        kept[rec.channel_id].append((position0 + position, rec.log_time, rec.data))
                    position += 1
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                    schema = schemas.get(rec.schema_id)
                    keep[rec.id] = want(rec.topic, schema.name if schema else "")
                    kept.setdefault(rec.id, [])
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Metadata):
                    metadata.update(rec.metadata)
                elif isinstance(rec, Statistics):
                    stats = rec
    except (McapError, EOFError, ValueError, OSError, struct.error) as exc:  # struct: a file under 8 bytes
        if position == 0 and not channels:
            raise LogError(f"{path}: not a readable MCAP file ({type(exc).__name__}: {exc})") from exc
        warnings.append(f"{path.name}: truncated or damaged after {position} messages "
                        f"({type(exc).__name__}); converting what precedes it")
    topics: dict[str, Topic] = {}
    messages: dict[str, list] = {}
    per_channel = stats is not None and bool(stats.channel_message_counts or not stats.message_count)
    for cid, ch in channels.items():
        schema = schemas.get(ch.schema_id)
        expected = stats.channel_message_counts.get(cid, 0) if per_channel else None
        t = topics.get(ch.topic)
        if t is None:  # one topic may span several channels (a republished schema)
            t = topics[ch.topic] = Topic(ch.topic, schema.name if schema else "", ch.message_encoding,
                                         decoder=_mcap_decoder(path, ch.topic, ch.message_encoding, schema))
        t.count += counts.get(cid, 0)
        if expected is not None:
            t.expected = (t.expected or 0) + expected
        if keep.get(cid):
            messages.setdefault(ch.topic, []).extend(kept[cid])
    if not warnings:  # a truncated file has no statistics; an intact one must hold what it says
        for t in topics.values():
            if t.expected is not None and t.expected != t.count:
                raise LogError(f"{path}: topic {t.name}: the file's statistics count {t.expected} messages, "
                               f"{t.count} were read")
        if stats is not None and not per_channel and stats.message_count != position:  # totals only
            raise LogError(f"{path}: the file's statistics count {stats.message_count} messages, {position} were read")
    for msgs in messages.values():
        msgs.sort(key=lambda m: m[0])
    return LogContents(path, topics, messages, metadata, warnings)


def read_db3(path: Path, want: Want, position0: int = 0) -> LogContents:
    from rosbags.highlevel import AnyReader

    from converters.franka.decode import default_typestore

    try:
        reader = AnyReader([path], default_typestore=default_typestore())
        reader.open()
    except Exception as exc:  # rosbags raises several types for unreadable files
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise LogError(f"{path}: not a readable rosbag2 sqlite3 file ({type(exc).__name__}: {first})") from exc
    try:
        ts = reader.typestore  # closing the reader resets it
        topics = {c.topic: Topic(c.topic, c.msgtype, c.ext.serialization_format, c.msgcount, c.msgcount,
                                 decoder=db3_decoder(path, ts, c.topic, c.msgtype))
                  for c in reader.connections}
        conns = [c for c in reader.connections if want(c.topic, c.msgtype)]
        messages: dict[str, list] = {c.topic: [] for c in conns}
        for position, (conn, log_time, data) in enumerate(reader.messages(connections=conns) if conns else ()):
            messages[conn.topic].append((position0 + position, log_time, bytes(data)))
    finally:
        reader.close()
    for topic, msgs in messages.items():
        if len(msgs) != topics[topic].expected:
            raise LogError(f"{path}: topic {topic}: the file holds {topics[topic].expected} messages, "
                           f"{len(msgs)} were read")
        topics[topic].count = len(msgs)
    return LogContents(path, topics, messages)


def _bag_info(folder: Path) -> dict:
    try:
        doc = yaml.safe_load((folder / "metadata.yaml").read_text())
        info = doc["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise LogError(f"{folder / 'metadata.yaml'}: not a rosbag2 metadata file ({type(exc).__name__})") from exc
    mode = str(info.get("compression_mode") or "").lower()
    if mode not in ("", "none", "file", "message") or (mode in ("file", "message")
                                                        and info.get("compression_format") != "zstd"):
        raise LogError(f"{folder}: rosbag2 compression {info.get('compression_format')!r} in mode {mode!r} is not "
                       "read (read: zstd, file or message mode)")
    return info


def _zstd():
    try:
        from compression import zstd  # Python 3.14+
    except ImportError:
        from backports import zstd  # what rosbags itself writes compressed bags with
    return zstd


def _unzstd_file(path: Path, into: Path) -> Path:
    out = into / path.name.removesuffix(".zstd")
    try:
        with _zstd().open(path, "rb") as src, open(out, "wb") as dst:
            shutil.copyfileobj(src, dst, 1 << 20)
    except Exception as exc:  # the decompressor raises its own error types for damaged frames
        raise LogError(f"{path}: not a readable zstd file ({type(exc).__name__}: {exc})") from exc
    return out


def _unzstd_messages(folder: Path, messages: dict[str, list]) -> None:
    zstd = _zstd()
    for topic, msgs in messages.items():
        try:
            msgs[:] = [(p, t, zstd.decompress(d)) for p, t, d in msgs]
        except Exception as exc:  # the decompressor raises its own error types for damaged frames
            raise LogError(f"{folder}: topic {topic}: a message is not a readable zstd frame ({exc})") from exc


def _storage_files(folder: Path, info: dict) -> list[Path]:
    names = info.get("relative_file_paths") or []
    files = []
    for name in names:  # early versions wrote paths with the folder's name in front
        p = folder / name if (folder / name).exists() else folder / Path(name).name
        if not p.exists():
            raise LogError(f"{folder}: metadata.yaml lists {name}, which is not there")
        files.append(p)
    return files or sorted(p for p in folder.iterdir() if p.suffix in (".mcap", ".db3"))


def _merge(out: LogContents, part: LogContents, position: int) -> int:
    """Append one storage file's contents; the file position the next one starts at."""
    out.metadata.update(part.metadata)
    out.warnings += part.warnings
    for name, t in part.topics.items():
        have = out.topics.setdefault(name, Topic(name, t.msgtype, t.encoding, decoder=t.decoder))
        have.count += t.count
    for name, msgs in part.messages.items():
        out.messages.setdefault(name, []).extend(msgs)
    return position + sum(t.count for t in part.topics.values())


def read_rosbag2(folder: Path, want: Want) -> LogContents:
    info = _bag_info(folder)
    storage = info.get("storage_identifier")
    readers = {"mcap": read_mcap, "sqlite3": read_db3}
    if storage not in readers:
        raise LogError(f"{folder}: storage {storage!r} is not read (supported: mcap, sqlite3)")
    declared = {}
    for entry in info.get("topics_with_message_count") or []:
        meta = entry.get("topic_metadata", {})
        declared[meta.get("name")] = (meta.get("type", ""), meta.get("serialization_format", "cdr"),
                                      int(entry.get("message_count", 0)))

    def want_declared(topic: str, msgtype: str) -> bool:  # the folder's own type names decide
        return want(topic, declared[topic][0] if topic in declared else msgtype)

    out = LogContents(folder, {}, {})
    files = _storage_files(folder, info)
    if not files:
        raise LogError(f"{folder}: no storage files (.mcap or .db3) in the rosbag2 folder")
    mode = str(info.get("compression_mode") or "").lower()
    position = 0
    with tempfile.TemporaryDirectory(prefix="lola-rosbag2-") as tmp:
        for f in files:
            part = readers[storage](_unzstd_file(f, Path(tmp)) if mode == "file" else f, want_declared, position)
            if mode == "message":
                _unzstd_messages(folder, part.messages)
            position = _merge(out, part, position)
    for name, (msgtype, fmt, count) in declared.items():
        t = out.topics.setdefault(name, Topic(name, msgtype, fmt))
        t.msgtype, t.expected = msgtype or t.msgtype, count
        if fmt != "cdr":  # the recorder's serialization plugin: only CDR is decodable
            t.encoding, t.decoder = fmt, None
        if t.count != count and not out.warnings:
            raise LogError(f"{folder}: topic {name}: metadata.yaml counts {count} messages, the storage files "
                           f"hold {t.count}")
    return out


def open_log(path: Path, want: Want) -> LogContents:
    """Every topic of a log (type, encoding, counts) and the raw messages of the wanted ones."""
    if path.is_dir():
        if not (path / "metadata.yaml").exists():
            raise LogError(f"{path}: not a rosbag2 folder (no metadata.yaml)")
        return read_rosbag2(path, want)
    if path.suffix == ".db3":
        return read_db3(path, want)
    return read_mcap(path, want)
