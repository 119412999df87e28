"""`lola-data bench`: samples/s of the default LoLA sample with 0/1/2 DataLoader workers, the
decode-only floor for the same frames, RSS growth over a long run, and LeRobot 0.6.1's
`LeRobotDataset` + `delta_timestamps` producing the same samples from the same store.

The store is generated (3 cameras 224x224 AV1 at LeRobot's defaults, 10 fps) once under
`--out` and reused. Every figure is from this one run on this machine.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lola_data import synthetic
from lola_data.cache import build_store_cache
from lola_data.store import DatasetSchema, DatasetWriter, episode_key
from lola_data.stream.loader import LolaDataLoader, StreamPlan

BENCH_SPEC = """name: bench
seed: 0
batch_size: 32
sample:
  views: [primary, secondary, wrist]
  history: {frames: 25, spacing_s: 0.1, view: primary, size: 112}
  action_horizon: 16
  state_width: 32
  action_width: 32
datasets:
  - {name: bench_arm, weight: 1}
"""


@dataclass
class BenchOptions:
    out: Path = Path("build/bench")
    samples: int = 2048
    workers: tuple[int, ...] = (0, 1, 2)
    rss_samples: int = 20_000
    lerobot_python: str | None = None
    lerobot_samples: int = 200
    episodes: int = 40
    length: int = 150
    report: Path | None = None
    figures: dict = field(default_factory=dict)


def _rss_mib() -> dict[str, float]:
    """Anonymous (heap: what a leak grows) and file-backed (memory-mapped cache pages: page cache,
    shared, reclaimable, bounded by the cache's size) resident memory of this process."""
    out = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        key = line.split(":")[0]
        if key in ("VmRSS", "RssAnon", "RssFile"):
            out[key] = round(int(line.split()[1]) / 1024, 1)
    return out


def make_store(opt: BenchOptions) -> Path:
    store = opt.out / f"store-{opt.episodes}x{opt.length}"
    if not (store / "bench_arm" / "meta" / "info.json").exists():
        spec = synthetic.SyntheticSpec()
        schema = DatasetSchema(fps=spec.fps, features=spec.features(), robot_type="synthetic_arm")
        print(f"writing the benchmark store: {opt.episodes} episodes x {opt.length} frames, 3 cameras 224x224 AV1")
        with DatasetWriter(store, "bench_arm", schema) as w:
            for i in range(opt.episodes):
                if not w.done(episode_key(i)):
                    cols, task = synthetic.episode(spec, 0, i, opt.length)
                    w.add_episode(episode_key(i), cols, task)
    build_store_cache(store)  # a no-op when the cache is fresh
    (opt.out / "bench.yaml").write_text(BENCH_SPEC)
    return store


def _stream_rate(plan: StreamPlan, workers: int, samples: int, repeats: int = 3) -> tuple[float, list[float]]:
    """Median samples/s over `repeats` runs (each after a 2-batch warm-up), and every run's figure."""
    runs = sorted(_one_rate(plan, workers, samples) for _ in range(repeats))
    return runs[len(runs) // 2], [round(r, 1) for r in runs]


def _one_rate(plan: StreamPlan, workers: int, samples: int) -> float:
    steps = samples // plan.global_batch
    loader = LolaDataLoader(plan, 0, 1, workers, start_step=0, steps=steps + 2)
    it = iter(loader)
    for _ in range(2):  # warm-up: worker start, page cache
        next(it)
    t = time.perf_counter()
    n = sum(len(b["instruction"]) for b in it)
    return n / (time.perf_counter() - t)


def _floor_rate(plan: StreamPlan, samples: int) -> float:
    """Read the same frames (current views at 224, history at 112) into preallocated arrays, nothing else."""
    src = plan.assembler.sources[0]
    s = plan.spec.sample
    steps = samples // plan.global_batch
    rows = [plan.schedule.rows(step) for step in range(steps)]
    cur = np.empty((1, 3, s.image_size, s.image_size), np.uint8)
    hist = np.empty((s.history_frames, 3, s.history_size, s.history_size), np.uint8)
    t = time.perf_counter()
    for r in rows:
        for e, f in zip(r.episode, r.frame):
            first = int(src.episodes[e, 0])
            for cam in src.slots:
                src.cache.frames(cam, s.image_size, np.array([first + f]), cur)
            src.cache.frames(src.history_camera, s.history_size, first + np.maximum(f - src.history_back, 0), hist)
    return steps * plan.global_batch / (time.perf_counter() - t)


def _rss_growth(store: Path, spec: Path, samples: int) -> dict:
    """In a fresh process (0 workers): RSS after a 1000-sample warm-up and then every ~2000
    samples, each read after `malloc_trim(0)` so freed batches the allocator kept do not count.
    Growth = the least-squares trend of anonymous RSS over the run, relative to the first mark."""
    code = (f"import json, sys; from pathlib import Path; from lola_data.stream.bench import rss_marks; "
            f"print(json.dumps(rss_marks(Path({str(store)!r}), Path({str(spec)!r}), {samples})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    marks = json.loads(out.strip().splitlines()[-1])
    x = np.array([m["samples"] for m in marks], float)
    y = np.array([m["RssAnon"] for m in marks], float)
    slope = np.polyfit(x, y, 1)[0] if len(x) > 1 else 0.0
    return {"samples": samples, "marks": marks, "growth": round(slope * (x[-1] - x[0]) / y[0], 4),
            "max_over_first": round(y.max() / y[0] - 1, 4)}


def rss_marks(store: Path, spec: Path, samples: int) -> list[dict]:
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


def _lerobot(opt: BenchOptions, store: Path, plan: StreamPlan) -> dict:
    anchors = []
    step = 0
    while len(anchors) < opt.lerobot_samples:
        r = plan.schedule.rows(step)
        anchors += [int(plan.assembler.sources[0].episodes[e, 0] + f) for e, f in zip(r.episode, r.frame)]
        step += 1
    peer = Path(__file__).with_name("lerobot_peer.py")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "peer.json"
        args = [opt.lerobot_python, str(peer), str(store / "bench_arm"), json.dumps(anchors[:opt.lerobot_samples]),
                str(out)]
        proc = subprocess.run(args, capture_output=True, text=True, timeout=1800)
        if proc.returncode:
            raise RuntimeError(f"LeRobot peer failed:\n{proc.stderr[-3000:]}")
        return json.loads(out.read_text())


def run_bench(opt: BenchOptions) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    store = make_store(opt)
    plan = StreamPlan(store, opt.out / "bench.yaml")
    fig: dict = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
                 "store": {"episodes": opt.episodes, "length": opt.length, "cameras": 3, "size": 224, "codec": "AV1 g2 crf30"},
                 "sample": "25 history frames of primary at 112 (0.1 s apart), 3 current views at 224, 16 actions, state"}
    fig["decode_floor_sps"] = round(_floor_rate(plan, opt.samples), 1)
    print(f"decode-only floor: {fig['decode_floor_sps']} samples/s")
    for w in opt.workers:
        median, runs = _stream_rate(plan, w, opt.samples)
        fig[f"workers_{w}_sps"], fig[f"workers_{w}_runs"] = round(median, 1), runs
        print(f"stream, {w} workers: {fig[f'workers_{w}_sps']} samples/s (median of {runs})")
    if opt.rss_samples:
        fig["rss"] = _rss_growth(store, opt.out / "bench.yaml", opt.rss_samples)
        print(f"RSS over {opt.rss_samples} samples (MiB): {fig['rss']['marks']}; anonymous RSS trend "
              f"{fig['rss']['growth']:+.1%} (max over first {fig['rss']['max_over_first']:+.1%})")
    if opt.lerobot_python:
        fig["lerobot"] = _lerobot(opt, store, plan)
        print(f"LeRobot 0.6.1: {fig['lerobot']['sps']:.1f} samples/s")
        fig["speedup_vs_lerobot"] = round(fig.get("workers_0_sps", 0) / fig["lerobot"]["sps"], 1)
    if "workers_1_sps" in fig and "workers_2_sps" in fig:
        fig["speedup_1_to_2_workers"] = round(fig["workers_2_sps"] / fig["workers_1_sps"], 2)
    if "workers_0_sps" in fig:
        fig["floor_over_stream"] = round(fig["decode_floor_sps"] / fig["workers_0_sps"], 2)
    print(json.dumps({k: v for k, v in fig.items() if k not in ("rss",)}, indent=1))
    if opt.report:
        opt.report.parent.mkdir(parents=True, exist_ok=True)
        opt.report.write_text(json.dumps(fig, indent=2))
    return fig
