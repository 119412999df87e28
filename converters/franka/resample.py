"""Streams -> frames on a fixed fps clock.

1. Clock jumps: the reference stream's stamps, in file order, stepping backwards or forwards by
   more than `max_gap_s` cut the log into segments. A message goes to the segment whose
   reference time span (widened by `max_gap_s`) holds its stamp; where spans overlap (a clock
   that went backwards) its position in the file decides. Within a segment messages are sorted
   by stamp (out-of-order messages).
2. Per segment, frame times run from the reference's first stamp to its last at 1/fps.
3. Each stream is sampled as-of: its latest message at or before the frame time, if no older
   than its tolerance. A frame with any required stream missing or stale is dropped and counted
   (by stream and reason); nothing is interpolated or filled.
4. Kept frames split into runs of consecutive clock ticks: a dropped frame ends a run, because a
   LeRobot episode's time is frame_index / fps and must not skip.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from converters.franka.read import Stream


@dataclass
class Run:
    times: np.ndarray  # ns, frame times
    index: dict[str, np.ndarray]  # role -> message index (into the stream) per frame


@dataclass
class Resampled:
    runs: list[Run]
    grid_frames: int = 0
    dropped: Counter = field(default_factory=Counter)  # "camera:wrist stale" -> frames
    clock_jumps: int = 0


def segment_cuts(ref: Stream, max_gap_ns: int) -> list[int]:
    """File positions (exclusive upper bounds) where the reference clock jumps."""
    steps = np.diff(ref.times)
    jumps = np.nonzero((steps < 0) | (steps > max_gap_ns))[0]
    return [int(ref.order[j + 1]) for j in jumps]


def assign_segments(s: Stream, ref: Stream, cuts: list[int], max_gap_ns: int) -> np.ndarray:
    """Segment number of every message of stream `s`."""
    bounds = np.array([-1] + cuts + [np.iinfo(np.int64).max])
    by_position = np.searchsorted(bounds, s.order, side="right") - 1
    ref_seg = np.searchsorted(bounds, ref.order, side="right") - 1
    spans = [(ref.times[ref_seg == k].min() - max_gap_ns, ref.times[ref_seg == k].max() + max_gap_ns)
             for k in range(len(bounds) - 1)]
    inside = np.stack([(s.times >= a) & (s.times <= b) for a, b in spans], 1)  # [messages, segments]
    unique = inside.sum(1) == 1
    out = by_position.copy()
    out[unique] = np.argmax(inside[unique], 1)
    return out


def resample(streams: dict[str, Stream], required: list[str], reference: str, fps: int, tolerance_ns: dict[str, int],
             max_gap_ns: int) -> Resampled:
    ref = streams[reference]
    cuts = segment_cuts(ref, max_gap_ns)
    out = Resampled([], clock_jumps=len(cuts))
    period = 1e9 / fps
    segments = {role: assign_segments(streams[role], ref, cuts, max_gap_ns) for role in required}
    for k in range(len(cuts) + 1):
        seg = {}
        for role in required:
            s = streams[role]
            sel = np.nonzero(segments[role] == k)[0]
            order = sel[np.argsort(s.times[sel], kind="stable")]
            seg[role] = (s.times[order], order)
        ref_t = seg[reference][0]
        if len(ref_t) == 0:
            continue
        grid = ref_t[0] + np.round(np.arange(int((ref_t[-1] - ref_t[0]) // period) + 1) * period).astype(np.int64)
        out.grid_frames += len(grid)
        ok = np.ones(len(grid), bool)
        picks = {}
        for role in required:
            times, order = seg[role]
            i = np.searchsorted(times, grid, side="right") - 1
            missing = i < 0
            stale = ~missing & (grid - times[np.maximum(i, 0)] > tolerance_ns[role])
            for reason, mask in (("missing", missing & ok), ("stale", stale & ok)):
                if mask.any():
                    out.dropped[f"{role} {reason}"] += int(mask.sum())
            ok &= ~missing & ~stale
            picks[role] = order[np.maximum(i, 0)]
        starts = np.nonzero(ok & ~np.concatenate([[False], ok[:-1]]))[0]
        for s0 in starts:
            e = s0
            while e < len(ok) and ok[e]:
                e += 1
            out.runs.append(Run(grid[s0:e], {r: p[s0:e] for r, p in picks.items()}))
    return out
