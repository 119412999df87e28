"""The order `lola-data bench` measures in, the ratios it derives, and the summary it prints
(measurements themselves: lola_data/stream/bench.py)."""

from __future__ import annotations

import json
import time

from lola_data.stream import bench as b
from lola_data.stream.bench_stores import BenchStore, write_store
from lola_data.stream.loader import pool_batches


def _log(*parts: object) -> None:
    print(time.strftime("%H:%M:%S"), *parts, flush=True)


def end_to_end(build_s: float, first_s: float, ours_sps: float, peer: dict, n: int) -> dict:
    """Seconds from a converted store to n samples: ours with the cache build, LeRobot from opening the dataset."""
    ours = build_s + first_s + n / ours_sps
    theirs = peer["import_seconds"] + peer["open_seconds"] + n / peer["sps"]
    per = 1 / peer["sps"] - 1 / ours_sps
    fixed = build_s + first_s - peer["import_seconds"] - peer["open_seconds"]
    return {"samples": n, "ours_seconds": round(ours, 1), "lerobot_seconds": round(theirs, 1),
            "ratio": round(theirs / ours, 2), "break_even_samples": max(0, round(fixed / per)) if per > 0 else None}


def _target(opt: b.BenchOptions, t: b.Target, frames: int, cameras: int, fig: dict, save) -> dict:
    f: dict = {"store": str(t.store)}
    fig[t.name] = f

    def _say(*parts: object) -> None:  # and keep what is measured so far
        _log(*parts)
        save(fig)

    f["build"] = b.build_cost(t.store, frames, cameras, t.dataset)
    _say(t.name, "cache build", f["build"])
    f["floor"], f["stream"] = {}, {f"workers_{w}": {} for w in opt.workers}
    peer = opt.lerobot_python and t.name in opt.peer_kinds
    if peer:
        f["lerobot"] = {}

    def stream(w: int, cold: str) -> None:
        f["stream"][f"workers_{w}"][cold] = b.repeated(lambda: b.stream_run(t, opt.batch, w, opt.samples, cold),
                                                       opt.repeats)
        _say(t.name, f"stream {w} workers", cold, f["stream"][f"workers_{w}"][cold])

    # Most wanted first, so that a run cut short still has the comparisons.
    for cold in ("none", "start"):
        stream(0, cold)
        if peer and cold in opt.peer_cold:
            f["lerobot"][cold] = b.peer(opt, t, opt.batch, opt.samples, cold)
            _say(t.name, "LeRobot", cold, f["lerobot"][cold])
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
    if peer and "every_batch" in opt.peer_cold:
        f["lerobot"]["every_batch"] = b.peer(opt, t, opt.batch, opt.samples, "every_batch")
        _say(t.name, "LeRobot", "every_batch", f["lerobot"]["every_batch"])
    f["first_batch"] = {"warm": b.first_batch(t, opt.batch, cold=False), "cold": b.first_batch(t, opt.batch, cold=True)}
    _say(t.name, "first batch", f["first_batch"])
    f["ratios"] = _ratios(opt, f)
    return f


def _ratios(opt: b.BenchOptions, f: dict) -> dict:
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
    for c in f.get("lerobot", {}):
        r[f"stream_over_lerobot_{c}"] = round(s0[c]["sps"] / f["lerobot"][c]["sps"], 1)
        r[f"lerobot_over_stream_cpu_per_sample_{c}"] = round(f["lerobot"][c]["cpu_ms_per_sample"] /
                                                             s0[c]["cpu_ms_per_sample"], 1)
    if "start" in f.get("lerobot", {}):
        r["stream_every_batch_over_lerobot_start"] = round(s0["every_batch"]["sps"] / f["lerobot"]["start"]["sps"], 1)
        r["end_to_end"] = end_to_end(f["build"]["seconds"], f["first_batch"]["cold"]["process_seconds"],
                                     s0["start"]["sps"], f["lerobot"]["start"], opt.end_to_end_samples)
    return r


def run_all(opt: b.BenchOptions, save) -> dict:
    fig: dict = {"machine": {"cpus": b.os.cpu_count(), "load_average_at_start": list(b.os.getloadavg())},
                 "sample": b.SAMPLE, "batch": opt.batch, "samples_per_run": opt.samples, "repeats": opt.repeats,
                 "warmup_batches": b.WARMUP_BATCHES}
    for t in b.targets(opt):
        frames = opt.episodes * opt.length if t.name != "bridge" else None
        if frames is None:
            from lola_data.store import DatasetReader

            r = DatasetReader(t.store / t.dataset)
            frames, cameras = r.num_frames, sum(1 for x in r.features.user if x.is_visual)
            r.close()
        else:
            cameras = 3
        _target(opt, t, frames, cameras, fig, save)
        save(fig)
        if t.name == "bridge":
            fig["bridge"]["mix_process"] = b.whole_mix(t, opt.mix_samples, opt.repeats)
            if opt.lerobot_python:
                loop = b.peer(opt, t, 64, opt.mix_samples, "none", warmup=False)
                fig["bridge"]["lerobot_loop"] = loop | {"seconds": round(opt.mix_samples / loop["sps"], 2)}
                fig["bridge"]["ratios"]["mix_process_over_lerobot_loop"] = round(
                    fig["bridge"]["lerobot_loop"]["seconds"] / fig["bridge"]["mix_process"]["seconds"], 1)
            _log("bridge mix process", fig["bridge"]["mix_process"], fig["bridge"].get("lerobot_loop"))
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
    fig["load_average_at_end"] = list(b.os.getloadavg())
    print(render_markdown(fig))
    print(json.dumps({k: v.get("ratios") for k, v in fig.items() if isinstance(v, dict) and "ratios" in v}, indent=1))
    return fig


def _cell(m: dict | None, cpu: bool = True) -> str:
    if not m:
        return "-"
    runs = ", ".join(f"{x:g}" for x in m["runs"])
    extra = f"; {m['cpu_ms_per_sample']:.2f} CPU-ms/sample" if cpu and "cpu_ms_per_sample" in m else ""
    return f"**{m['sps']:g}** ({runs}){extra}"


def render_markdown(fig: dict) -> str:
    """The tables of docs/benchmarks.md, from one run's figures."""
    lines = []
    for name in ("realistic", "synthetic", "bridge"):
        f = fig.get(name)
        if not f:
            continue
        lines += [f"### {name}", "", "| what | warm | cold at start | cold every batch |", "|---|---|---|---|"]
        rows = [("decode-only floor", f["floor"])] + [(f"our stream, {k.split('_')[1]} workers", v)
                                                        for k, v in f["stream"].items()]
        if "workers" in f:
            rows.insert(2, ("our stream, 0 workers, in turn with 1 and 2", {c: f["workers"][c]["0"] for c in f["workers"]}))
        if "lerobot" in f:
            rows.append(("LeRobot 0.6.1", f["lerobot"]))
        for label, by_cold in rows:
            lines.append(f"| {label} | " + " | ".join(_cell(by_cold.get(c)) for c in b.COLD) + " |")
        s0 = f["stream"]["workers_0"]
        lines.append("| bytes read from storage per sample, our stream | " +
                     " | ".join(f"{s0[c].get('read_bytes_per_sample', 0):,.0f}" if c in s0 else "-"
                                for c in b.COLD) + " |")
        lines += ["", "| per-rank batch | " + " | ".join(f["batch_sweep"]) + " |",
                  "|---" * (len(f["batch_sweep"]) + 1) + "|",
                  "| samples/s | " + " | ".join(_cell(v, cpu=False) for v in f["batch_sweep"].values()) + " |", ""]
        lines.append(f"cache build: {f['build']}; first batch: {f['first_batch']}; ratios: {f['ratios']}")
        lines.append("")
    return "\n".join(lines)

