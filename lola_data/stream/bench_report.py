"""The order `lola-data bench` measures in, the ratios it derives, and what the report records
about the run (measurements themselves: bench.py, bench_compare.py; the tables of
docs/benchmarks.md: bench_render.py)."""

from __future__ import annotations

import platform
import time
from importlib import metadata

from lola_data.stream import bench as b
from lola_data.stream import bench_compare
from lola_data.stream.bench_stores import BenchStore, write_store
from lola_data.stream.loader import pool_batches


def _log(*parts: object) -> None:
    print(time.strftime("%H:%M:%S"), *parts, flush=True)


def _sayer(fig: dict, save):
    def say(*parts: object) -> None:  # and keep what is measured so far
        _log(*parts)
        save(fig)

    return say


def _target(opt: b.BenchOptions, t: b.Target, fig: dict, save) -> dict:
    """Our stream alone on one target (the LeRobot comparisons ran before, on every target)."""
    f = fig[t.name]
    _say = _sayer(fig, save)
    f["floor"], f["stream"] = {}, {f"workers_{w}": {} for w in opt.workers}

    def stream(w: int, cold: str) -> None:
        f["stream"][f"workers_{w}"][cold] = b.repeated(lambda: b.stream_run(t, opt.batch, w, opt.samples, cold),
                                                       opt.repeats)
        _say(t.name, f"stream {w} workers", cold, f["stream"][f"workers_{w}"][cold])

    for cold in ("none", "start"):
        stream(0, cold)
    f["batch_sweep"] = {}
    for size in opt.batch_sizes:
        samples = max(opt.samples, 8 * size)
        f["batch_sweep"][str(size)] = b.repeated(lambda: b.stream_run(t, size, 0, samples, "none"), opt.repeats)
        _say(t.name, "batch", size, f["batch_sweep"][str(size)])
    # Workers against in-process, in turn (0, 1, 2, 0, 1, 2, ...), each run after its pools are
    # filled (pool_batches): a steady state, and drift between runs moves all counts alike.
    f["workers"] = {}
    for cold in ("none", "start"):
        got = b.interleaved({w: (lambda w=w: b.stream_run(t, opt.batch, w, opt.worker_samples, cold,
                                                          warmup=pool_batches(w))) for w in opt.workers}, opt.repeats)
        f["workers"][cold] = {str(w): m for w, m in got.items()}
        for w, m in got.items():
            if w:
                f["stream"][f"workers_{w}"][cold] = m
        _say(t.name, "workers", cold, f["workers"][cold])
    stream(0, "every_batch")  # workers read ahead: a per-batch eviction cannot be placed between their reads
    for cold in b.COLD:
        f["floor"][cold] = b.repeated(lambda: b.floor_run(t, opt.batch, opt.samples, cold), opt.repeats)
        _say(t.name, "floor", cold, f["floor"][cold])
    f["first_batch"] = {"warm": b.first_batch(t, opt.batch, cold=False), "cold": b.first_batch(t, opt.batch, cold=True)}
    _say(t.name, "first batch", f["first_batch"])
    f["ratios"] = _ratios(f)
    return f


def _ratios(f: dict) -> dict:
    s0 = f["stream"]["workers_0"]
    r: dict = {f"floor_over_stream_{c}": round(f["floor"][c]["sps"] / s0[c]["sps"], 2) for c in b.COLD}
    w = f.get("workers", {}).get("none", {})
    if "0" in w and "1" in w:
        r["one_worker_over_in_process"] = round(w["1"]["sps"] / w["0"]["sps"], 2)
    if "1" in w and "2" in w:
        r["two_workers_over_one"] = round(w["2"]["sps"] / w["1"]["sps"], 2)
    sweep = f["batch_sweep"]
    if "16" in sweep and "128" in sweep:
        r["batch_128_over_16"] = round(sweep["128"]["sps"] / sweep["16"]["sps"], 2)
    return r


def _versions() -> dict:
    out = {}
    for name in ("torch", "av", "numpy", "opencv-python-headless", "pyarrow"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _frames(opt: b.BenchOptions, t: b.Target) -> tuple[int, int]:
    """(frames, cameras) of a target's dataset."""
    if t.name != "bridge":
        return opt.episodes * opt.length, 3
    from lola_data.store import DatasetReader

    r = DatasetReader(t.store / t.dataset)
    try:
        return r.num_frames, sum(1 for x in r.features.user if x.is_visual)
    finally:
        r.close()


def run_all(opt: b.BenchOptions, save) -> dict:
    fig: dict = {"command": opt.command, "started_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
                 "machine": {"cpus": b.os.cpu_count(), "usable_cpus": len(b.os.sched_getaffinity(0)),
                             "processor": platform.processor() or platform.machine(),
                             "load_average_at_start": [round(x, 2) for x in b.os.getloadavg()]},
                 "versions": _versions(), "sample": b.SAMPLE, "batch": opt.batch,
                 "samples_per_run": opt.samples, "worker_samples_per_run": opt.worker_samples, "repeats": opt.repeats, "warmup_batches": b.WARMUP_BATCHES,
                 "peer_workers": list(opt.peer_workers)}
    # Most wanted first, so that a run cut short still has the comparisons: every target's cache
    # build and LeRobot pairs, then our stream alone on each.
    for t in b.targets(opt):
        fig[t.name] = {"store": str(t.store), "build": b.build_cost(t.store, *_frames(opt, t), t.dataset)}
        _sayer(fig, save)(t.name, "cache build", fig[t.name]["build"])
        if opt.lerobot_python:
            fig[t.name]["lerobot"] = bench_compare.compare(opt, t, _sayer(fig, save))
    for t in b.targets(opt):
        _target(opt, t, fig, save)
        save(fig)
    if opt.large_build:
        large = BenchStore("realistic", 4, 50, 480, 640)
        fig["build_480x640"] = b.build_cost(write_store(large, opt.out), large.frames, 3)
        _log("cache build 480x640", fig["build_480x640"])
        save(fig)
    if opt.rss_samples and "realistic" in opt.kinds:
        t = next(x for x in b.targets(opt) if x.name == "realistic")
        fig["rss"] = b.rss_growth(t, opt.batch, opt.rss_samples)
        _log("RSS", fig["rss"])
    fig["machine"]["load_average_at_end"] = [round(x, 2) for x in b.os.getloadavg()]
    fig["finished_utc"] = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())
    return fig
