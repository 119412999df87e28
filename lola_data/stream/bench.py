"""`lola-data bench`: what the stream costs a user, against LeRobot 0.6.1 doing the same work.

Both sides build the paper's sample (mixtures/pretrain.yaml: 3 current views at 224, 25
consecutive history frames of `primary` at 112, 16 actions, state, q01/q99-normalized and
padded to 48) for the same anchors from the same store. The comparisons with LeRobot
(bench_compare.py) pair the same processes timed the same way: ours in-process against
LeRobot's loop, ours with N workers against LeRobot's DataLoader with N workers, the loop
after a warm-up on both sides and the whole process on both sides, and the end-to-end time
with our cache build included, all run, none computed from a rate.

Ours alone, here: `samples` timed after a 2-batch warm-up, `repeats` times, median reported,
every run listed. Worker counts are compared in turn (`interleaved`), each run after its batch
pools are filled. The decode-only floor is timed the same way. Every figure is taken warm
(files in page cache), cold at the start (the files evicted before each run) and cold
throughout (evicted before every batch, clock paused: a cache far larger than memory), on
realistic frames (bench_stores.py; synthetic ones on request), and on a converted Bridge
sample when one is given. Also: the cache build's cost per camera size, time to the first
batch, bytes read per sample, samples/s against the per-rank batch, and RSS over a long run.
"""

from __future__ import annotations

import gc
import json
import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from lola_data.cache import build_store_cache, layout
from lola_data.stream.bench_stores import DATASET, BenchStore, write_store
from lola_data.stream.loader import LolaDataLoader, StreamPlan
from lola_data.stream.pagecache import evict, files_under, read_bytes, resident_bytes

COLD = ("none", "start", "every_batch")
SAMPLE = {"views": ["primary", "secondary", "wrist"], "image_size": 224,
          "history": {"frames": 25, "spacing": {"frames": 1}, "view": "primary", "size": 112}, "resize": "stretch",
          "action_horizon": 16, "state_width": 48, "action_width": 48, "normalization": "q01_q99"}
WARMUP_BATCHES = 2


@dataclass
class BenchOptions:
    out: Path = Path("build/bench")
    samples: int = 1024  # timed samples per run, both sides
    worker_samples: int = 2048  # per run of the workers-against-in-process comparison
    repeats: int = 3
    workers: tuple[int, ...] = (0, 1, 2)
    batch: int = 64  # per-rank batch of the main figures
    batch_sizes: tuple[int, ...] = (16, 32, 64, 128, 256)
    rss_samples: int = 20_000
    lerobot_python: str | None = None  # runs the LeRobot comparisons (bench_compare.py) when set
    peer_workers: tuple[int, ...] = (0, 2)  # worker counts compared with LeRobot, the same on both sides
    # Timed samples per run of the LeRobot comparisons (whole batches, after the 2-batch warm-up),
    # per target: LeRobot builds ~10-20 samples/s at 224 on one core, so its runs stay under a minute.
    peer_samples: dict = field(default_factory=lambda: {"realistic": 192, "synthetic": 192, "bridge": 1920})
    episodes: int = 16
    length: int = 150
    kinds: tuple[str, ...] = ("realistic",)
    large_build: bool = True  # the cache build's cost at 480x640 too
    bridge: Path | None = None  # a store holding the converted Bridge sample
    report: Path | None = None
    command: str | None = None  # the command line that made the report, recorded in it
    figures: dict = field(default_factory=dict)


def spec_text(dataset: str, batch: int, views: dict | None = None) -> str:
    entry = {"name": dataset, "weight": 1} | ({"views": views} if views else {})
    return yaml.safe_dump({"name": "bench", "seed": 0, "batch_size": batch, "sample": SAMPLE, "datasets": [entry]})


def median(runs: list[float]) -> float:
    return sorted(runs)[len(runs) // 2]


@dataclass
class Target:
    """One store and spec under measurement, and the files each side reads."""

    name: str
    store: Path
    dataset: str
    views: dict | None
    out: Path

    def spec(self, batch: int) -> Path:
        path = self.out / f"bench-{self.name}-b{batch}.yaml"
        path.write_text(spec_text(self.dataset, batch, self.views))
        return path

    def plan(self, batch: int) -> StreamPlan:
        return StreamPlan(self.store, self.spec(batch))

    @property
    def cache_files(self) -> list[Path]:
        return files_under(layout.cache_dir(self.store / self.dataset))


def _timed(plan: StreamPlan, batches: Callable[[], object], steps: int, cold: str,
           files: list[Path]) -> tuple[float, float]:
    """(samples/s, bytes read from storage per sample) over `steps` batches."""
    seconds = 0.0
    before = read_bytes()
    for _ in range(steps):
        if cold == "every_batch":
            for src in plan.assembler.sources:
                src.cache.close()  # unmapped, so the eviction can drop its pages
            evict(files)
        t = time.perf_counter()
        batches()
        seconds += time.perf_counter() - t
    n = steps * plan.global_batch
    return n / seconds, (read_bytes() - before) / n


def _cold_start(plan: StreamPlan, cold: str, files: list[Path]) -> int | None:
    if cold == "none":
        return None
    gc.collect()  # an earlier run's memory maps would pin their pages
    evict(files)
    return resident_bytes(files)[0]


def _cpu_seconds() -> float:
    """CPU time of this process and of its children that have exited (DataLoader workers, once joined)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def stream_run(target: Target, batch: int, workers: int, samples: int, cold: str,
               warmup: int = WARMUP_BATCHES) -> dict:
    plan = target.plan(batch)
    steps = max(1, samples // batch)
    files = target.cache_files
    resident = _cold_start(plan, cold, files)
    cpu = _cpu_seconds()
    it = iter(LolaDataLoader(plan, 0, 1, workers, steps=steps + warmup))
    for _ in range(warmup):
        next(it)
    sps, per_sample = _timed(plan, lambda: next(it), steps, cold if workers == 0 else "none", files)
    assert next(it, None) is None  # the loader ends, so its workers are joined and their CPU time counted
    cpu = (_cpu_seconds() - cpu) / ((steps + warmup) * batch)
    out = {"sps": sps, "resident_after_evict": resident, "cpu_ms_per_sample": 1000 * cpu}
    if workers == 0:
        out["read_bytes_per_sample"] = per_sample
    return out


def floor_run(target: Target, batch: int, samples: int, cold: str) -> dict:
    """The same frames (current views at 224, history at 112) read into preallocated arrays, nothing else."""
    plan = target.plan(batch)
    src, s = plan.assembler.sources[0], plan.spec.sample
    steps = max(1, samples // batch)
    files = target.cache_files
    resident = _cold_start(plan, cold, files)
    rows = iter([plan.schedule.rows(step) for step in range(steps + WARMUP_BATCHES)])
    cur = np.empty((1, 3, s.image_size, s.image_size), np.uint8)
    hist = np.empty((s.history_frames, 3, s.history_size, s.history_size), np.uint8)

    def one() -> None:
        r = next(rows)
        for e, f in zip(r.episode, r.frame):
            first = int(src.episodes[e, 0])
            for cam in src.slots:
                if cam is not None:
                    src.cache.frames(cam, s.image_size, np.array([first + f]), cur)
            src.cache.frames(src.history_camera, s.history_size, first + np.maximum(f - src.history_back, 0), hist)

    for _ in range(WARMUP_BATCHES):
        one()
    cpu = time.process_time()
    sps, per_sample = _timed(plan, one, steps, cold, files)
    cpu = 1000 * (time.process_time() - cpu) / (steps * batch)  # eviction included: a few ms per batch
    return {"sps": sps, "resident_after_evict": resident, "read_bytes_per_sample": per_sample,
            "cpu_ms_per_sample": cpu}


def repeated(run: Callable[[], dict], repeats: int) -> dict:
    return _summary([run() for _ in range(repeats)])


def interleaved(runs: dict, repeats: int) -> dict:
    """`repeated` for several configurations, run in turn (a, b, c, a, b, c, ...): a machine whose
    speed drifts between runs moves them alike, so the ratios between them hold."""
    got: dict = {k: [] for k in runs}
    for _ in range(repeats):
        for k, run in runs.items():
            got[k].append(run())
    return {k: _summary(v) for k, v in got.items()}


def _summary(runs: list[dict]) -> dict:
    rates = [r["sps"] for r in runs]
    out = {"sps": round(median(rates), 1), "runs": [round(x, 1) for x in sorted(rates)]}
    for key in ("read_bytes_per_sample", "resident_after_evict", "cpu_ms_per_sample"):
        values = [r[key] for r in runs if r.get(key) is not None]
        if values:
            out[key] = round(median(values), 2)
    return out


_FIRST_BATCH = """
import json, sys, time
t0 = time.perf_counter()
from lola_data.stream.loader import LolaDataLoader, StreamPlan
t1 = time.perf_counter()
plan = StreamPlan(sys.argv[1], sys.argv[2])
loader = LolaDataLoader(plan, 0, 1, 0, steps=1)
t2 = time.perf_counter()
next(iter(loader))
t3 = time.perf_counter()
print(json.dumps({"import_seconds": t1 - t0, "plan_seconds": t2 - t1, "first_batch_seconds": t3 - t2}))
"""


def first_batch(target: Target, batch: int, cold: bool) -> dict:
    """A fresh process: interpreter, imports, plan (spec, bind, caches opened), first batch."""
    if cold:
        evict(target.cache_files)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _FIRST_BATCH, str(target.store), str(target.spec(batch))],
                          capture_output=True, text=True, check=True)
    out = {k: round(v, 3) for k, v in json.loads(proc.stdout.strip().splitlines()[-1]).items()}
    return out | {"process_seconds": round(time.perf_counter() - t, 3)}


def build_cost(store: Path, frames: int, cameras: int, dataset: str = DATASET) -> dict:
    """Rebuild the cache from the LeRobot part: wall and CPU time (all threads of this process)."""
    cpu = time.process_time()
    t = time.perf_counter()
    build_store_cache(store, force=True, progress=False)
    wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    cache = files_under(layout.cache_dir(store / dataset))
    return {"frames": frames, "camera_frames": frames * cameras, "seconds": round(wall, 2),
            "cpu_seconds": round(cpu, 2), "frames_per_second": round(frames / wall, 1),
            "camera_frames_per_cpu_second": round(frames * cameras / cpu, 1),
            "cache_bytes": sum(p.stat().st_size for p in cache)}


MIX_ENTRY = "from lola_data.cli import entry\nentry()"  # the `lola-data` command itself


def rss_marks(store: Path, spec: Path, samples: int) -> list[dict]:
    """In this process (0 workers): RSS after a 1000-sample warm-up and then every ~2000 samples,
    each read after `malloc_trim(0)` so freed memory the allocator kept does not count."""
    import ctypes

    trim = ctypes.CDLL("libc.so.6").malloc_trim
    plan = StreamPlan(store, spec)
    g = plan.global_batch
    marks, done = [], 0
    for _ in LolaDataLoader(plan, 0, 1, 0, start_step=0, steps=samples // g):
        done += g
        if (done >= 1000 and not marks) or done // 2000 > (done - g) // 2000:
            trim(0)
            marks.append({"samples": done, **_rss_mib()})
    return marks


def _rss_mib() -> dict[str, float]:
    """Anonymous (heap: what a leak grows) and file-backed (memory-mapped cache pages) resident memory."""
    out = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        key = line.split(":")[0]
        if key in ("VmRSS", "RssAnon", "RssFile"):
            out[key] = round(int(line.split()[1]) / 1024, 1)
    return out


def rss_growth(target: Target, batch: int, samples: int) -> dict:
    code = (f"import json; from pathlib import Path; from lola_data.stream.bench import rss_marks; "
            f"print(json.dumps(rss_marks(Path({str(target.store)!r}), Path({str(target.spec(batch))!r}), {samples})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    marks = json.loads(out.strip().splitlines()[-1])
    x = np.array([m["samples"] for m in marks], float)
    y = np.array([m["RssAnon"] for m in marks], float)
    slope = np.polyfit(x, y, 1)[0] if len(x) > 1 else 0.0
    return {"samples": samples, "marks": marks, "growth": round(slope * (x[-1] - x[0]) / y[0], 4)}


def run_bench(opt: BenchOptions) -> dict:
    from lola_data.stream.bench_report import run_all

    os.environ.setdefault("OMP_NUM_THREADS", "1")  # inherited by every process of both sides
    opt.command = opt.command or " ".join(["lola-data", *sys.argv[1:]])
    opt.out.mkdir(parents=True, exist_ok=True)
    def save(fig: dict) -> None:  # after every target: a run cut short keeps what it measured
        if opt.report:
            opt.report.parent.mkdir(parents=True, exist_ok=True)
            tmp = opt.report.with_name(opt.report.name + ".tmp")
            tmp.write_text(json.dumps(fig, indent=2) + "\n")
            tmp.replace(opt.report)

    fig = run_all(opt, save)
    save(fig)
    from lola_data.stream.bench_render import render

    print(render(fig))
    return fig


def targets(opt: BenchOptions) -> list[Target]:
    out = []
    for kind in opt.kinds:
        store = write_store(BenchStore(kind, opt.episodes, opt.length), opt.out)
        out.append(Target(kind, store, DATASET, None, opt.out))
    if opt.bridge:
        out.append(Target("bridge", Path(opt.bridge), "bridge_dataset", {"wrist": None}, opt.out))
    return out
