"""CDR decoders for ROS 2 topics: from the definitions a file embeds (MCAP `ros2msg` / `ros2idl`
schemas, custom types such as `franka_msgs/msg/FrankaRobotState` included), or from the default
ROS 2 typestore (Humble, franka_ros2's distribution) for sqlite3 bags that embed none and MCAP
schemas that name a type but leave its definition empty."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, Callable

from lola_data.errors import LolaDataError


@functools.cache
def default_typestore():
    """ROS 2 Humble's standard types, and nothing a caller registered elsewhere."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _full(name: str) -> str:
    """`pkg/Type` -> `pkg/msg/Type` (older writers leave out the `msg`)."""
    return name if name.count("/") >= 2 else name.replace("/", "/msg/", 1)


def _msg_types(text: str, name: str) -> dict:
    """Parse a ros2msg schema: the main type, then `MSG: pkg/Type` blocks after `===` lines."""
    from rosbags.typesys import get_types_from_msg

    blocks, current, body = {}, _full(name), []
    for line in text.splitlines():
        if line.startswith("==="):
            blocks[current], body = "\n".join(body), []
        elif line.startswith("MSG: "):
            current = _full(line[5:].strip())
        else:
            body.append(line)
    blocks[current] = "\n".join(body)
    types: dict = {}
    for typename, msgdef in blocks.items():
        types.update(get_types_from_msg(msgdef, typename))
    return types


def cdr_decoder(path: Path, topic: str, schema) -> Callable[[bytes], Any]:
    """A decoder of one MCAP channel's CDR messages, from its own schema (a fresh typestore, so a
    file's definitions never clash with another file's)."""
    from rosbags.typesys import Stores, get_types_from_idl, get_typestore

    if schema is None:
        raise LolaDataError(f"{path}: topic {topic} has no schema to decode its CDR messages")
    if not schema.data.strip():  # a type name without its definition: the default typestore's, if it has it
        full, ts = _full(schema.name), default_typestore()
        if full not in ts.types:
            raise LolaDataError(f"{path}: topic {topic}: type {schema.name} comes without its definition and is not "
                                "in the default ROS 2 (Humble) typestore")
        return lambda data: ts.deserialize_cdr(data, full)
    ts = get_typestore(Stores.EMPTY)
    try:
        text = schema.data.decode()
        types = get_types_from_idl(text) if schema.encoding == "ros2idl" else _msg_types(text, schema.name)
        ts.register(types)
    except Exception as exc:  # the parsers raise several types for a definition they cannot read
        raise LolaDataError(f"{path}: topic {topic}: cannot parse its {schema.encoding} schema {schema.name!r} "
                            f"({type(exc).__name__})") from exc
    full = _full(schema.name)
    return lambda data: ts.deserialize_cdr(data, full)


def db3_decoder(path: Path, typestore, topic: str, msgtype: str) -> Callable[[], Callable[[bytes], Any]]:
    """Builds a decoder of one sqlite3 topic through the file's typestore (embedded or default)."""

    def build() -> Callable[[bytes], Any]:
        if msgtype not in typestore.types:
            raise LolaDataError(f"{path}: topic {topic}: type {msgtype} is defined neither in the file "
                                "nor in the default ROS 2 (Humble) typestore")
        return lambda data: typestore.deserialize_cdr(data, msgtype)
    return build
