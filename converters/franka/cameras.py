"""Image topics -> camera views: which topic feeds which view (the topic map, `--cameras auto`, or
`--cameras none`), what is left unmapped, and frame decoding (compressed and raw encodings).

Every image topic of a log (sensor_msgs Image and CompressedImage, Foxglove CompressedImage and
RawImage) is either mapped to a view or listed as unmapped. Auto naming reads the topic's words:
wrist/hand/gripper -> `wrist`, top/overhead -> `top`; of the rest, one named right/front/main
(else the first not named left/side, else the first by name) -> `primary`, left/side (else the
next) -> `secondary`, and any
further camera keeps a descriptive name from its topic (`/cam_extra/image` -> `extra`).
Depth and infrared streams (realsense2_camera's `depth/`, `infra1/`, ...) are never auto views;
they are listed as unmapped, as is the raw twin `T` of a camera recorded as `T/compressed` too.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import cv2
import numpy as np

from converters.franka.roles import is_image_type
from lola_data.errors import LolaDataError

GENERIC_WORDS = {"camera", "cameras", "cam", "image", "images", "raw", "compressed", "color", "rgb",
                 "rect", "img", "video", "usb", "realsense", "sensor", "sensors", "data", "stream", "frames"}
ROLE_WORDS = {"wrist": {"wrist", "hand", "gripper", "eih", "inhand"}, "top": {"top", "overhead", "ceiling", "birdseye"}}
PRIMARY_WORDS = {"right", "front", "main", "primary", "exterior", "external", "scene"}
SECONDARY_WORDS = {"left", "side", "secondary"}
RAW_ENCODINGS = {  # sensor_msgs/image_encodings -> (channels, bytes per channel, conversion to RGB)
    "rgb8": (3, 1, None), "bgr8": (3, 1, cv2.COLOR_BGR2RGB), "8UC3": (3, 1, cv2.COLOR_BGR2RGB),
    "rgba8": (4, 1, cv2.COLOR_RGBA2RGB), "bgra8": (4, 1, cv2.COLOR_BGRA2RGB), "8UC4": (4, 1, cv2.COLOR_BGRA2RGB),
    "mono8": (1, 1, cv2.COLOR_GRAY2RGB), "8UC1": (1, 1, cv2.COLOR_GRAY2RGB), "mono16": (1, 2, cv2.COLOR_GRAY2RGB),
    "yuv422": (2, 1, cv2.COLOR_YUV2RGB_UYVY), "uyvy": (2, 1, cv2.COLOR_YUV2RGB_UYVY),
    "yuv422_yuy2": (2, 1, cv2.COLOR_YUV2RGB_YUYV), "yuyv": (2, 1, cv2.COLOR_YUV2RGB_YUYV),
    "bayer_rggb8": (1, 1, cv2.COLOR_BayerBG2RGB), "bayer_bggr8": (1, 1, cv2.COLOR_BayerRG2RGB),
    "bayer_gbrg8": (1, 1, cv2.COLOR_BayerGR2RGB), "bayer_grbg8": (1, 1, cv2.COLOR_BayerGB2RGB),
}


def decode_frame(payload: tuple) -> np.ndarray | None:
    """HWC uint8 RGB, or None for a frame whose bytes do not decode (a dropped frame)."""
    if payload[0] == "compressed":
        img = cv2.imdecode(np.frombuffer(payload[2], np.uint8), cv2.IMREAD_COLOR_RGB) if payload[2] else None
        return img
    _, encoding, h, w, step, big, data = payload
    if encoding not in RAW_ENCODINGS:
        raise LolaDataError(f"raw image encoding {encoding!r} is not a colour camera encoding "
                            f"(read: {', '.join(RAW_ENCODINGS)})")
    ch, size, conversion = RAW_ENCODINGS[encoding]
    if h <= 0 or w <= 0 or step < w * ch * size or len(data) < step * h:
        return None
    rows = np.frombuffer(data, np.uint8)[:step * h].reshape(h, step)[:, :w * ch * size]
    if size == 2:
        px = rows.copy().view(">u2" if big else "<u2").reshape(h, w)
        img = (px >> 8).astype(np.uint8)
    else:
        img = np.ascontiguousarray(rows.reshape(h, w, ch) if ch > 1 else rows.reshape(h, w))
    return img.reshape(h, w, 3).copy() if conversion is None else cv2.cvtColor(img, conversion)


def _words(topic: str) -> list[str]:
    return [w for w in re.split(r"[/_\-.]+", topic.lower()) if w and w not in GENERIC_WORDS]


def descriptive_name(topic: str) -> str:
    return "_".join(re.sub(r"[^a-z0-9]", "", w) for w in _words(topic)) or "camera"


def auto_views(topics: list[str]) -> dict[str, str]:
    """View name -> topic for the given image topics (the rule in the module docstring)."""
    views: dict[str, str] = {}
    rest = []
    for topic in sorted(topics):
        words = set(_words(topic))
        role = next((r for r, ws in ROLE_WORDS.items() if words & ws), None)
        if role and role not in views:
            views[role] = topic
        else:
            rest.append(topic)
    def take(*preferences) -> str | None:
        for prefer in preferences:
            topic = next((t for t in rest if prefer(set(_words(t)))), None)
            if topic is not None:
                rest.remove(topic)
                return topic
        return None

    anything = lambda words: True  # noqa: E731
    for view, topic in (("primary", take(lambda w: w & PRIMARY_WORDS, lambda w: not w & SECONDARY_WORDS, anything)),
                        ("secondary", take(lambda w: w & SECONDARY_WORDS, anything))):
        if topic is not None:
            views[view] = topic
    for topic in rest:
        name, k = descriptive_name(topic), 2
        while name in views:
            name, k = f"{descriptive_name(topic)}_{k}", k + 1
        views[name] = topic
    order = ("primary", "secondary", "top", "wrist")
    return {v: views[v] for v in sorted(views, key=lambda v: (order.index(v) if v in order else len(order), v))}


# realsense2_camera's non-colour streams and image_transport's depth codec
AUXILIARY_PREFIXES = ("depth", "infra", "disparity", "confidence", "compresseddepth")


def is_auxiliary(topic: str) -> bool:
    """Depth, infrared and similar streams: image topics, never colour views."""
    return any(w.startswith(AUXILIARY_PREFIXES) or w == "ir" for w in _words(topic))


@dataclass
class CameraPlan:
    views: dict[str, str]  # view -> topic
    unmapped: dict[str, str] = field(default_factory=dict)  # image topic -> its type, in no view


def colour_cameras(images: list[str]) -> list[str]:
    """One topic per colour camera: no auxiliary streams, and of a camera recorded both raw and
    through image_transport's compressed plugin (`T` and `T/compressed`), the compressed one."""
    have = set(images)
    return [t for t in images if not is_auxiliary(t) and f"{t}/compressed" not in have]


def snippet(image_topics: list[str]) -> str:
    pairs = ", ".join(f"{v}: {t}" for v, t in auto_views(colour_cameras(image_topics)).items())
    return f"cameras: {{{pairs}}}"


def plan_cameras(where: str, types: dict[str, str], cameras: dict[str, tuple[str, ...]], mode: str,
                 explicit: bool) -> CameraPlan:
    """Views of one log. `types`: every topic -> message type; `cameras`: the topic map's views;
    `mode`: map (the topic map), auto or none; `explicit`: the user gave the topic map's cameras."""
    images = sorted(t for t, ty in types.items() if is_image_type(ty))
    if mode == "none":
        return CameraPlan({}, {t: types[t] for t in images})
    if mode == "auto":
        views = auto_views(colour_cameras(images))
    else:
        views = {v: next(t for t in cands if t in types) for v, cands in cameras.items()
                 if any(t in types for t in cands)}
        unmatched = [v for v in cameras if v not in views]
        stray = [t for t in colour_cameras(images) if t not in views.values()]
        if unmatched and (explicit or stray):  # a default view may be absent when nothing is left unmapped
            found = ", ".join(f"{t} ({types[t]})" for t in images) or "none"
            raise LolaDataError(
                f"{where}: camera {', '.join(unmatched)}: no topic of the topic map is in the log; its image topics: "
                f"{found}. Put them in a --topics map.yaml: `{snippet(images)}`, or pass --cameras auto"
                + ("" if images else " (or --cameras none for a dataset without cameras)"))
    if not views:
        raise LolaDataError(f"{where}: no camera topic" + (f" (image topics: {', '.join(images)})" if images else "")
                            + "; pass --cameras none to convert it without cameras")
    return CameraPlan(views, {t: types[t] for t in images if t not in views.values()})
