"""Which frames a LoLA sample's history reads: the one rule that maps history times to frames.

Here, not in the stream, so that what reads it without streaming (the doctor) does not import
torch with the stream package.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np

from lola_data.store import layout
from lola_data.store import metadata as md


def timebase_fps(root: Path, fps: int) -> Fraction:
    """The true frame rate, exactly: `lola/source.json` records it where the source's nominal rate
    is not an integer (DobbE, 3.75 Hz, is stored at fps 4 with every frame kept)."""
    path = root / layout.SOURCE_PATH
    rate = md.read_json(path).get("true_fps", fps) if path.exists() else fps
    return Fraction(str(rate))  # the decimal as written, so 3.75 is 15/4


def history_offsets(frames: int, rate: Fraction, *, spacing_s: float | None = None,
                    spacing_frames: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(frame offsets back from t, oldest first; seconds relative to t) of the history window.

    With spacing in frames, history step j is `j * spacing_frames` frames back. With spacing in
    seconds, it is the frame nearest to `t - j * spacing_s`, ties going to the older frame:
    `floor(j * spacing_s * rate + 1/2)` frames back, in exact rational arithmetic (no binary
    rounding of 0.1 or 3.75, no half-to-even). The seconds returned are those of the frames
    used, so a model sees the true spacing where the rate cannot give the asked one.
    """
    if (spacing_s is None) == (spacing_frames is None):
        raise ValueError("give exactly one of spacing_s and spacing_frames")
    steps = range(frames - 1, -1, -1)
    if spacing_frames is not None:
        back = [j * spacing_frames for j in steps]
    else:
        per_step = Fraction(str(spacing_s)) * rate
        back = [math.floor(j * per_step + Fraction(1, 2)) for j in steps]
    back = np.array(back, np.int64)
    return back, np.array([float(-Fraction(int(b)) / rate) for b in back], np.float32)
