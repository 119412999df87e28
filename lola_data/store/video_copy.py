"""An episode's camera stream out of a LeRobot mp4 (any version, ours included): packets
copied, or frames decoded. Used by `convert lerobot`, `export` and `edit`.

LeRobot places row k of an episode at `from_timestamp + timestamp_k` in the camera's file and
accepts the frame whose pts is within `TOLERANCE_S` of it; both paths below pick frames the
same way. The copy path keeps the source's compressed packets and only restamps them to
k / fps, so the store's file holds the very bitstream the source had. It applies when the
picked packets are one run that starts on a keyframe of a stream without frame reordering;
every camera of a dataset is copied or re-encoded as a whole (files are joined by packet
copy, so a camera's episodes must share one stream format).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from lola_data.errors import StoreError
from lola_data.lazy_module import lazy_module

av = lazy_module("av")  # loaded when a video is first opened: mix and train never open one

TOLERANCE_S = 1e-4  # LeRobot's tolerance_s default, for loading and training alike
COPYABLE_CODECS = ("av1", "h264", "hevc", "mpeg4", "vp9")


class VideoDefect(StoreError):
    """The episode's video cannot give its rows' frames (the message names the file and why)."""


@dataclass(frozen=True)
class StreamFormat:
    codec: str
    width: int
    height: int
    pix_fmt: str
    reorders: bool  # B-frames: decode order differs from presentation order
    extradata: str  # hash of the codec's global header: equal streams join by packet copy

    def copy_refusal(self) -> str | None:
        if self.codec not in COPYABLE_CODECS:
            return f"codec {self.codec} is not one LeRobot's decoders are known to read"
        if self.pix_fmt != "yuv420p":
            return f"pixel format {self.pix_fmt}, not yuv420p"
        if self.reorders:
            return "the stream reorders frames (B-frames)"
        return None


def probe(path: Path) -> StreamFormat:
    try:
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            cc = s.codec_context
            extra = bytes(cc.extradata or b"")
            return StreamFormat(cc.codec.canonical_name, s.width, s.height,
                                str(cc.pix_fmt), bool(cc.has_b_frames), hashlib.sha1(extra).hexdigest())
    except (av.FFmpegError, OSError, IndexError) as exc:
        raise VideoDefect(f"{path}: cannot open video ({exc})") from None


def _picks(times: np.ndarray, targets: np.ndarray, path: Path) -> np.ndarray:
    """Index into `times` (sorted seconds) of the frame LeRobot would return for each target."""
    if len(times) == 0:
        raise VideoDefect(f"{path}: no frames between {targets[0]:.4f}s and {targets[-1]:.4f}s")
    right = np.clip(np.searchsorted(times, targets), 0, len(times) - 1)
    left = np.clip(right - 1, 0, len(times) - 1)
    pos = np.where(np.abs(targets - times[left]) <= np.abs(times[right] - targets), left, right)
    miss = np.nonzero(np.abs(times[pos] - targets) > TOLERANCE_S)[0]
    if miss.size:
        k = int(miss[0])
        raise VideoDefect(f"{path}: no frame within {TOLERANCE_S}s of row {k} (t={targets[k]:.4f}s; "
                          f"nearest frame at {times[pos[k]]:.4f}s)")
    return pos


def first_unframed(times: np.ndarray, targets: np.ndarray) -> int | None:
    """The first target with no time of `times` (sorted) within `TOLERANCE_S`, or None."""
    if len(times) == 0:
        return 0 if len(targets) else None
    right = np.clip(np.searchsorted(times, targets), 0, len(times) - 1)
    left = np.clip(right - 1, 0, len(times) - 1)
    miss = np.nonzero(np.minimum(np.abs(times[left] - targets), np.abs(times[right] - targets)) > TOLERANCE_S)[0]
    return int(miss[0]) if miss.size else None


def _window_packets(c, s, start: float, end: float) -> list:
    """Packets with pts in [start, end] seconds (presentation order equals decode order here)."""
    c.seek(max(0, int(start / s.time_base) - 1), stream=s, backward=True, any_frame=False)
    out = []
    for p in c.demux(s):
        if p.pts is None:
            continue
        t = float(p.pts * s.time_base)
        if t > end:
            break
        if t >= start:
            out.append(p)
    return out


def frame_times(path: Path, start: float, end: float | None) -> np.ndarray:
    """Presentation times (seconds, sorted) of the frames in [start, end) of a file, from its
    packets (nothing decoded); `end` None: to the file's end."""
    try:
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            stop = float("inf") if end is None else end - TOLERANCE_S
            packets = _window_packets(c, s, start - TOLERANCE_S, stop) if end is None or stop > start else []
            return np.sort(np.array([float(p.pts * s.time_base) for p in packets], dtype=np.float64))
    except (av.FFmpegError, OSError, IndexError) as exc:
        raise VideoDefect(f"{path}: cannot open video ({exc})") from None


def copy_episode(path: Path, start: float, timestamps: np.ndarray, fps: int, out: Path) -> None:
    """Write the episode's frames as a 0-based mp4 at k / fps, by packet copy."""
    targets = start + np.asarray(timestamps, dtype=np.float64)
    slack = TOLERANCE_S * 2
    try:
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            packets = _window_packets(c, s, float(targets[0]) - slack, float(targets[-1]) + slack)
            times = np.array([float(p.pts * s.time_base) for p in packets])
            if len(times) > 1 and np.any(np.diff(times) <= 0):
                raise VideoDefect(f"{path}: packets out of presentation order between {targets[0]:.3f}s and "
                                  f"{targets[-1]:.3f}s (cannot be copied)")
            picks = _picks(times, targets, path)
            if not np.array_equal(picks, np.arange(picks[0], picks[0] + len(picks))):
                raise VideoDefect(f"{path}: the rows' frames are not one run of consecutive frames")
            chosen = [packets[i] for i in picks]
            if not chosen[0].is_keyframe:
                raise VideoDefect(f"{path}: the episode's first frame (t={targets[0]:.4f}s) is not a keyframe")
            with av.open(str(out), "w", options={"movflags": "faststart"}) as o:
                ostream = o.add_stream_from_template(s, opaque=True)
                ostream.time_base = Fraction(1, fps)
                for k, p in enumerate(chosen):
                    p.stream = ostream
                    p.time_base = Fraction(1, fps)
                    p.pts, p.dts, p.duration = k, k, 1
                    o.mux(p)
    except av.FFmpegError as exc:
        raise VideoDefect(f"{path}: cannot copy the episode's packets ({exc})") from None


def sample_frames(path: Path, length: int, fps: int, size: tuple[int, int], wanted: np.ndarray) -> np.ndarray:
    """Check that a 0-based segment holds exactly `length` frames of `size` (h, w) at k / fps, and
    return its frames at the indices `wanted` as uint8 [K, H, W, 3] RGB (only those are converted)."""
    keep = set(int(i) for i in wanted)
    got: dict[int, np.ndarray] = {}
    n = 0
    try:
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            if (s.height, s.width) != tuple(size):
                raise VideoDefect(f"{path}: frames are {s.height}x{s.width}, the feature is {size[0]}x{size[1]}")
            for f in c.decode(s):
                t = None if f.pts is None else float(f.pts * s.time_base)
                if t is None or abs(t - n / fps) > TOLERANCE_S:
                    raise VideoDefect(f"{path}: frame {n} is at {t}s, expected {n / fps:.4f}s")
                if n in keep:
                    got[n] = f.to_ndarray(format="rgb24")
                n += 1
    except av.FFmpegError as exc:
        raise VideoDefect(f"{path}: cannot decode ({exc})") from None
    if n != length:
        raise VideoDefect(f"{path}: the video gives {n} frames for {length} rows")
    return np.stack([got[int(i)] for i in wanted])


def decode_episode(path: Path, start: float, timestamps: np.ndarray) -> np.ndarray:
    """The frame LeRobot would return for each row, decoded: uint8 [T, H, W, 3] RGB."""
    targets = start + np.asarray(timestamps, dtype=np.float64)
    slack = TOLERANCE_S * 2
    try:
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            c.seek(max(0, int((targets[0] - slack) / s.time_base) - 1), stream=s, backward=True, any_frame=False)
            times, frames = [], []
            for f in c.decode(s):
                if f.pts is None:
                    continue
                t = float(f.pts * s.time_base)
                if t > targets[-1] + slack:
                    break
                if t >= targets[0] - slack:
                    times.append(t)
                    frames.append(f.to_ndarray(format="rgb24"))
    except av.FFmpegError as exc:
        raise VideoDefect(f"{path}: cannot decode ({exc})") from None
    order = np.argsort(times)
    picks = _picks(np.asarray(times)[order], targets, path)
    return np.stack([frames[order[i]] for i in picks])
