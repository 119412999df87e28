"""`view --spec` against `mix` on the same samples: the target is view <= 2x mix.

    python benchmarks/bench_view.py --store build/demo/store [--spec mixtures/demo.yaml]
        [--samples 1000] [--repeats 3] [--out benchmarks/results/view.json]

Both sides run the same spec, store, seed and sample count through the same code (`view`
runs `mix` and records each batch it assembles), with the same DataLoader worker count (mix's
default), in this one process, timed with perf_counter from the call to its return: view's time
includes writing and closing the .rrd file. Runs alternate (mix, view, mix, view, ...) so load
on the shared machine falls on both sides alike; medians are reported, with every run and the
load average before and after, and the CPU seconds each side used (this process and its
workers), which the load of a shared machine does not inflate as it does wall time. The .rrd of
each run is deleted once its size is taken.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

from lola_data.store.atomic import atomic_write_json
from lola_data.stream.run import MixOptions, run_mix
from lola_data.view.stream import view_stream

TARGET = 2.0


def cpu_seconds() -> float:
    """User + system CPU of this process and of its finished children (the DataLoader workers)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--store", type=Path, required=True)
    p.add_argument("--spec", type=Path, default=Path(__file__).parents[1] / "mixtures" / "demo.yaml")
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "view.json")
    a = p.parse_args()
    load_start = list(os.getloadavg())
    mix_s, view_s, mix_cpu, view_cpu, rrd_bytes, workers = [], [], [], [], [], None
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "stream.rrd"
        for _ in range(a.repeats):
            t0, c0 = time.perf_counter(), cpu_seconds()
            report = run_mix(a.spec, a.store, MixOptions(samples=a.samples, progress=False))
            mix_s.append(time.perf_counter() - t0)
            mix_cpu.append(cpu_seconds() - c0)
            workers = report["workers"]
            t0, c0 = time.perf_counter(), cpu_seconds()
            view_stream(a.spec, a.store, MixOptions(samples=a.samples, progress=False), rrd)
            view_s.append(time.perf_counter() - t0)
            view_cpu.append(cpu_seconds() - c0)
            rrd_bytes.append(rrd.stat().st_size)
            rrd.unlink()
    ratio = statistics.median(view_s) / statistics.median(mix_s)
    result = {"command": f"python benchmarks/bench_view.py --store {a.store} --spec {a.spec} --samples {a.samples} "
                         f"--repeats {a.repeats}",
              "machine": {"cpus": os.cpu_count(), "load_average_at_start": load_start,
                          "load_average_at_end": list(os.getloadavg())},
              "samples": a.samples, "workers": workers, "spec": str(a.spec),
              "mix_seconds": [round(s, 3) for s in mix_s], "view_seconds": [round(s, 3) for s in view_s],
              "mix_median_s": round(statistics.median(mix_s), 3), "view_median_s": round(statistics.median(view_s), 3),
              "view_over_mix": round(ratio, 3),
              "mix_cpu_seconds": [round(s, 3) for s in mix_cpu], "view_cpu_seconds": [round(s, 3) for s in view_cpu],
              "view_over_mix_cpu": round(statistics.median(view_cpu) / statistics.median(mix_cpu), 3),
              "target": f"view <= {TARGET}x mix", "met": ratio <= TARGET,
              "rrd_mib": round(statistics.median(rrd_bytes) / 2**20, 1)}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(a.out, result)
    print(f"| samples | workers | mix s (median) | view s (median) | view / mix | view / mix, CPU | .rrd MiB |\n"
          f"|---|---|---|---|---|---|---|\n| {a.samples} | {workers} | {result['mix_median_s']} | "
          f"{result['view_median_s']} | {ratio:.2f}x | {result['view_over_mix_cpu']:.2f}x | {result['rrd_mib']} |\n"
          f"-> {a.out}")


if __name__ == "__main__":
    main()
