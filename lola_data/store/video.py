"""Video: encode one episode's camera stream (or copy a source stream that already fits), join
episodes into one mp4 by stream copy, and decode frames by timestamp.

The writer encodes each episode once into its own small mp4 (a "segment") and, when the
episodes are committed, remuxes segments back to back into LeRobot's concatenated files,
shifting packet timestamps; no frame is ever decoded or re-encoded twice. Every segment of a
camera has the same codec, pixel format and size, so the joined file is one valid stream whose
frame `k` of an episode sits at `from_timestamp + k / fps`, exactly as LeRobot reads it. A
source stream with that codec, format and size may be copied in as a segment instead of being
re-encoded (`copy_segment`); its keyframe spacing and quality are then the source's.
"""

from __future__ import annotations

import logging
import os
from collections import OrderedDict
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from lola_data.errors import StoreError
from lola_data.lazy_module import lazy_module

av = lazy_module("av")  # loaded when a video is first opened: mix and train never open one

logging.getLogger("libav").setLevel(logging.ERROR)
os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its whole config per encoder otherwise


@dataclass(frozen=True)
class VideoEncoding:
    """Encoder settings; the defaults are LeRobot 0.6.1's (`RGBEncoderConfig`)."""

    vcodec: str = "libsvtav1"  # or "libx264" (also accepted as "h264")
    pix_fmt: str = "yuv420p"
    g: int = 2  # a keyframe every 2 frames: cheap random access
    crf: int = 30
    preset: int | str = 12
    fast_decode: int = 0
    extra_options: dict = field(default_factory=dict)

    def codec_options(self) -> dict[str, str]:
        if self.vcodec == "libsvtav1":
            opts = {"g": str(self.g), "crf": str(self.crf), "preset": str(self.preset),
                    "svtav1-params": f"fast-decode={self.fast_decode}"}
        elif self.vcodec in ("libx264", "h264"):
            # No B-frames: segments then join with strictly increasing dts.
            preset = self.preset if isinstance(self.preset, str) else "veryfast"
            opts = {"g": str(self.g), "crf": str(self.crf), "preset": preset, "bf": "0"}
        else:
            raise StoreError(f"video codec {self.vcodec!r} is not supported (libsvtav1 or libx264)")
        opts.update({k: str(v) for k, v in self.extra_options.items()})
        return opts

    def info_fields(self) -> dict:
        """The encoder part of info.json's video `info` block (LeRobot 0.6.1 keys)."""
        d = asdict(self)
        return {"video.g": d["g"], "video.crf": d["crf"], "video.preset": d["preset"],
                "video.fast_decode": d["fast_decode"], "video.video_backend": "pyav",
                "video.extra_options": d["extra_options"]}


def encode_segment(frames: np.ndarray, path: Path, fps: int, enc: VideoEncoding) -> None:
    """Encode uint8 [T, H, W, 3] RGB frames into one mp4 at `path`."""
    codec = "libx264" if enc.vcodec == "h264" else enc.vcodec
    h, w = frames.shape[1:3]
    with av.open(str(path), "w", options={"movflags": "faststart"}) as out:
        stream = out.add_stream(codec, rate=fps, options=enc.codec_options())
        stream.pix_fmt, stream.width, stream.height = enc.pix_fmt, w, h
        for img in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)


def copy_refusal(src: Path, fps: int, frames: int, height: int, width: int, enc: VideoEncoding) -> str | None:
    """Why `src` cannot become a segment by packet copy (None: it can).

    A copied segment must join the camera's other segments as one valid stream: the store's
    codec and pixel format, the feature's size, `frames` packets in presentation order (no
    reordering), and a time base that places frame k at exactly k / fps.
    """
    want = av.codec.Codec("libx264" if enc.vcodec == "h264" else enc.vcodec, "w").canonical_name
    try:
        with av.open(str(src)) as c:
            s = c.streams.video[0]
            codec, pix_fmt = s.codec_context.codec.canonical_name, s.codec_context.pix_fmt
            size, tb = (s.height, s.width), s.time_base
            pts = [p.pts for p in c.demux(s) if p.pts is not None]
    except (av.FFmpegError, OSError, IndexError) as exc:
        return f"{src.name} cannot be demuxed ({exc})"
    if codec != want or pix_fmt != enc.pix_fmt:
        return f"{src.name} is {codec} {pix_fmt}, the store's videos are {want} {enc.pix_fmt}"
    if size != (height, width):
        return f"{src.name} is {size[1]}x{size[0]}, the feature is {width}x{height}"
    if len(pts) != frames:
        return f"{src.name} has {len(pts)} packets for {frames} frames"
    if any(b <= a for a, b in zip(pts, pts[1:])):
        return f"{src.name} has packets out of presentation order"
    if (Fraction(1, fps) / tb).denominator != 1:
        return f"{src.name}: time base {tb} cannot place frames at 1/{fps} s"
    return None


def copy_segment(src: Path, dst: Path, fps: int) -> None:
    """Remux the first video stream of `src` into `dst` unchanged, retimed to frame k at k / fps
    (what re-encoding the decoded frames would give); `copy_refusal` must have accepted it."""
    with av.open(str(src)) as inp, av.open(str(dst), "w", options={"movflags": "faststart"}) as out:
        istream = inp.streams.video[0]
        ostream = out.add_stream_from_template(istream, opaque=True)
        ostream.time_base = tb = istream.time_base
        step = int(Fraction(1, fps) / tb)
        k = 0
        for packet in inp.demux(istream):
            if packet.pts is None:
                continue
            packet.pts = packet.dts = k * step
            packet.duration = step
            packet.stream = ostream
            out.mux(packet)
            k += 1


def concat_segments(segments: list[Path], lengths: list[int], out_path: Path, fps: int) -> None:
    """Join same-format segments into `out_path`, back to back, by packet copy.

    Segment i is shifted by the duration of the frames before it, `sum(lengths[:i]) / fps`,
    so timestamps stay 0-based and at a constant rate across the whole file.
    """
    with av.open(str(out_path), "w", options={"movflags": "faststart"}) as out:
        ostream = None
        offset = Fraction(0)
        for seg, length in zip(segments, lengths):
            with av.open(str(seg)) as src:
                istream = src.streams.video[0]
                if ostream is None:
                    ostream = out.add_stream_from_template(istream, opaque=True)
                    ostream.time_base = istream.time_base
                tb = istream.time_base
                shift = offset / tb
                if shift.denominator != 1:
                    raise StoreError(f"{seg}: time base {tb} cannot place frames at 1/{fps} s")
                for packet in src.demux(istream):
                    if packet.dts is None:
                        continue
                    packet.pts += int(shift)
                    packet.dts += int(shift)
                    packet.stream = ostream
                    out.mux(packet)
            offset += Fraction(length, fps)


def stream_facts(path: Path) -> dict:
    """The stream part of info.json's video `info` block, probed from a file."""
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        return {"video.height": s.height, "video.width": s.width,
                "video.codec": s.codec_context.codec.canonical_name,
                "video.pix_fmt": s.codec_context.pix_fmt, "video.fps": int(s.base_rate or s.average_rate),
                "video.channels": 3, "has_audio": bool(c.streams.audio)}


def count_frames(path: Path) -> tuple[int, float]:
    """(packets with a timestamp, duration in seconds) of the first video stream."""
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        n, end = 0, Fraction(0)
        for packet in c.demux(s):
            if packet.pts is None:
                continue
            n += 1
            end = max(end, (packet.pts + (packet.duration or 0)) * s.time_base)
        return n, float(end)


class VideoFrameReader:
    """Decode frames by timestamp, keeping a bounded number of files open (LRU)."""

    def __init__(self, max_open: int = 8):
        self.max_open = max_open
        self._open: OrderedDict[Path, av.container.InputContainer] = OrderedDict()

    def _container(self, path: Path):
        c = self._open.pop(path, None)
        if c is None:
            try:
                c = av.open(str(path))
            except (av.FFmpegError, OSError) as exc:
                raise StoreError(f"{path}: cannot open video ({exc})") from exc
            while len(self._open) >= self.max_open:
                self._open.popitem(last=False)[1].close()
        self._open[path] = c
        return c

    def frames_at(self, path: Path, timestamps: np.ndarray, fps: int) -> np.ndarray:
        """uint8 [K, H, W, 3] frames at the given file-relative timestamps (any order, repeats ok).

        One seek to the keyframe before the earliest time, then one forward decode to the
        latest; each request takes the frame whose pts is nearest (half a frame tolerance).
        """
        ts = np.asarray(timestamps, dtype=np.float64)
        c = self._container(path)
        s = c.streams.video[0]
        want = np.round(ts * fps).astype(np.int64)  # frame numbers in the file
        unique = np.unique(want)
        wanted = set(unique.tolist())
        first = Fraction(int(unique[0]), fps)
        c.seek(max(0, int(first / s.time_base) - 1), stream=s, backward=True, any_frame=False)
        got: dict[int, np.ndarray] = {}
        last = int(unique[-1])
        for frame in c.decode(s):
            if frame.pts is None:
                continue
            k = int(round(float(frame.pts * s.time_base) * fps))
            if k in got or k < unique[0]:
                continue
            if k in wanted:
                got[k] = frame.to_ndarray(format="rgb24")
            if k >= last:
                break
        missing = [int(k) for k in unique if int(k) not in got]
        if missing:
            raise StoreError(f"{path}: no frame at t={missing[0] / fps:.4f}s (file has fewer frames)")
        return np.stack([got[int(k)] for k in want])

    def close(self) -> None:
        while self._open:
            self._open.popitem()[1].close()
