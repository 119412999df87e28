"""A small MCAP writer for ROS 2 typed channels, without ROS: CDR serialization and message
definitions from rosbags' typestore, the container (chunks, indexes, metadata records) from the
`mcap` library. Files open in Foxglove and read with rosbags, mcap_ros2 and ros2 bag."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
from mcap.writer import Writer

_TS = None


def typestore():
    global _TS
    if _TS is None:
        from rosbags.typesys import Stores, get_typestore

        _TS = get_typestore(Stores.ROS2_HUMBLE)
    return _TS


def header(stamp_ns: int, frame_id: str = ""):
    t = typestore().types
    return t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000,
                                                                           nanosec=stamp_ns % 1_000_000_000),
                                    frame_id=frame_id)


class Ros2Mcap:
    def __init__(self, path: Path):
        self.file = open(path, "wb")
        self.w = Writer(self.file, chunk_size=64 * 1024)  # small chunks: a crash loses little
        self.w.start(profile="ros2", library="lola-data teleop")
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, tuple[int, str]] = {}
        self.seq: dict[str, int] = {}
        self.lock = threading.Lock()

    def _channel(self, topic: str, msgtype: str) -> int:
        if topic not in self.channels:
            if msgtype not in self.schemas:
                text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
                self.schemas[msgtype] = self.w.register_schema(name=msgtype, encoding="ros2msg", data=text.encode())
            self.channels[topic] = (self.w.register_channel(topic=topic, message_encoding="cdr",
                                                            schema_id=self.schemas[msgtype]), msgtype)
        return self.channels[topic][0]

    def register(self, topic: str, msgtype: str) -> None:
        """The channel (and its schema) ahead of its first message."""
        with self.lock:
            self._channel(topic, msgtype)

    def write(self, topic: str, msgtype: str, msg, log_time_ns: int) -> None:
        data = typestore().serialize_cdr(msg, msgtype)
        with self.lock:  # the recorder's camera thread writes too
            cid = self._channel(topic, msgtype)
            self.seq[topic] = self.seq.get(topic, 0) + 1
            self.w.add_message(channel_id=cid, log_time=log_time_ns, data=bytes(data), publish_time=log_time_ns,
                               sequence=self.seq[topic])

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.w.add_metadata(name, {k: str(v) for k, v in data.items()})

    def close(self) -> None:
        self.w.finish()
        self.file.close()


def joint_state(stamp_ns: int, names: list[str], position) -> object:
    t = typestore().types
    return t["sensor_msgs/msg/JointState"](header=header(stamp_ns), name=list(names),
                                           position=np.asarray(position, np.float64), velocity=np.zeros(0),
                                           effort=np.zeros(0))


def pose_stamped(stamp_ns: int, pos, quat_xyzw, frame: str = "base") -> object:
    t = typestore().types
    return t["geometry_msgs/msg/PoseStamped"](
        header=header(stamp_ns, frame),
        pose=t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=float(pos[0]), y=float(pos[1]),
                                                                               z=float(pos[2])),
                                         orientation=t["geometry_msgs/msg/Quaternion"](
                                             x=float(quat_xyzw[0]), y=float(quat_xyzw[1]), z=float(quat_xyzw[2]),
                                             w=float(quat_xyzw[3]))))


def compressed_image(stamp_ns: int, jpeg: bytes, frame: str) -> object:
    t = typestore().types
    return t["sensor_msgs/msg/CompressedImage"](header=header(stamp_ns, frame), format="jpeg",
                                                data=np.frombuffer(jpeg, np.uint8))


def joy(stamp_ns: int, axes, buttons) -> object:
    t = typestore().types
    return t["sensor_msgs/msg/Joy"](header=header(stamp_ns), axes=np.asarray(axes, np.float32),
                                    buttons=np.asarray(buttons, np.int32))


def twist_stamped(stamp_ns: int, lin, ang) -> object:
    t = typestore().types
    v = t["geometry_msgs/msg/Vector3"]
    return t["geometry_msgs/msg/TwistStamped"](header=header(stamp_ns, "base"), twist=t["geometry_msgs/msg/Twist"](
        linear=v(x=float(lin[0]), y=float(lin[1]), z=float(lin[2])),
        angular=v(x=float(ang[0]), y=float(ang[1]), z=float(ang[2]))))
