"""The realtime teleop loop really runs at its control rate on the wall clock.

The rate and jitter are measured here, independently of the recorder's own timing record: the
Joy source notes `time.perf_counter()` each time the control loop reads it. Bounds are loose
(the test machine is shared and loaded: at a load average of 10 on 2 cores the median period
error reached 5 ms) but still tell 50 Hz from 25 Hz or an unthrottled loop (20 ms errors).
"""

from __future__ import annotations

import time

import numpy as np

from teleop.inputs import ScriptedInput
from teleop.recorder import record
from teleop.sim import SimFranka

SECONDS, HZ = 1.0, 50.0


class TimedInput(ScriptedInput):
    """A scripted Joy source that notes the wall-clock time of every read."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.reads: list[float] = []

    def read(self, t: float):
        self.reads.append(time.perf_counter())
        return super().read(t)


def _measure(path) -> tuple[list[str], dict]:
    """One realtime recording; the bounds it misses (none: it ran at 50 Hz) and its result."""
    source = TimedInput(steps=[{"seconds": SECONDS, "left_y": 0.5}])
    began = time.perf_counter()
    r = record(SimFranka(height=48, width=64), source, path, "go", seconds=SECONDS, start_ns=10**18, realtime=True)
    wall = time.perf_counter() - began
    reads = np.asarray(source.reads)
    assert len(reads) == int(SECONDS * HZ) == r["control_steps"]
    achieved = (len(reads) - 1) / (reads[-1] - reads[0])
    error_ms = float(np.median(np.abs(np.diff(reads) - 1 / HZ)) * 1e3)
    missed = []
    if not 0.8 * HZ <= achieved <= 1.2 * HZ:
        missed.append(f"control loop at {achieved:.1f} Hz on the wall clock")
    if error_ms >= 8.0:  # 25 Hz or unthrottled: about 20 ms
        missed.append(f"median period error {error_ms:.2f} ms")
    if wall < 0.95 * (len(reads) - 1) / HZ:
        missed.append(f"{len(reads)} steps in {wall:.2f} s: not paced")
    if abs(r["timing"]["control"]["achieved_hz"] - achieved) >= 0.02 * HZ:  # the timing record tells the truth
        missed.append(f"timing record says {r['timing']['control']['achieved_hz']} Hz, measured {achieved:.1f}")
    return missed, r


def test_realtime_control_loop_runs_at_50hz_on_the_wall_clock(tmp_path):
    """Up to 3 recordings: on the shared machine a starved process can fall behind once (0.25 s of
    CPU per second of loop); a loop paced wrong misses the bounds every time."""
    tries = []
    for k in range(3):
        missed, r = _measure(tmp_path / f"rt{k}.mcap")
        assert r["timing"]["clock"] == "wall"
        if not missed:
            return
        tries.append("; ".join(missed))
    raise AssertionError(f"3 recordings missed 50 Hz +-20%: {' | '.join(tries)}")
