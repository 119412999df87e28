"""The teleop control loop on the simulated FR3 in wall-clock time: achieved control and
recording rates, period jitter and the work of one control step (mapping, limits, IK step,
command), at 50 Hz and at 20 Hz, with the 4 cameras rendered and JPEG-encoded at 30 Hz in the
same thread, and with the cameras at 0.2 Hz (the loop's own timing, as with camera drivers in
processes of their own).

    .venv/bin/python benchmarks/bench_teleop_rate.py [--seconds 5] [--out build/bench-teleop]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from teleop.inputs import ScriptedInput
from teleop.recorder import Rates, record
from teleop.sim import SimFranka


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--out", default="build/bench-teleop")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    steps = [{"seconds": args.seconds, "left_y": 0.6, "right_x": 0.3}]
    print(f"{'cameras Hz':>10} {'control Hz':>10} {'achieved':>9} {'jitter std':>11} {'jitter max':>11} {'rec Hz':>7} "
          f"{'step p50':>9} {'step p99':>9} {'overruns':>8}")
    for cams, hz in ((30.0, 50.0), (30.0, 20.0), (0.2, 50.0)):
        r = record(SimFranka(), ScriptedInput(steps=steps), out / f"teleop-{hz:g}hz.mcap", "bench",
                   seconds=args.seconds, rates=Rates(control=hz, camera=cams), realtime=True)
        c, rec, w = r["timing"]["control"], r["timing"]["record"], r["timing"]["control_step_compute"]
        print(f"{cams:>10g} {hz:>10g} {c['achieved_hz']:>9} {c['jitter_ms_std']:>9} ms {c['jitter_ms_max']:>8} ms "
              f"{rec['achieved_hz']:>7} {w['p50_ms']:>6} ms {w['p99_ms']:>6} ms {w['overruns']:>8}")


if __name__ == "__main__":
    main()
