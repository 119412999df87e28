"""Ours against LeRobot 0.6.1 doing the same work with the same processes, timed the same way.

For each worker count W compared (0 and N), the same anchors (the plan's first steps: a
warm-up of WARMUP_BATCHES batches, then the timed ones) are built by both sides, in turn
(ours, LeRobot, ours, LeRobot, ...), `repeats` times, medians reported and every run listed:
a shared machine whose speed drifts moves both sides alike. Three figures per W:

- **loop**: samples/s over the timed batches after the warm-up, on both sides. W = 0: our
  `LolaDataLoader` in this process against LeRobot's loop in its one process; W = N: ours
  with N DataLoader workers against `torch.utils.data.DataLoader(LeRobotDataset,
  num_workers=N)`.
- **process**: the whole process, wall clock from outside on both sides, a fresh process each
  run: `lola-data mix --workers W --samples S` (interpreter, imports, plan, every batch, the
  report) against the peer's process (interpreter, imports, open, the same S anchors, W
  workers). S is warm-up + timed: the peer's one process gives its loop figure and its whole
  process, which halves the slow side's runs.
- **end to end**: `lola-data cache build --force` and then that `mix` process, each timed as a
  process, against the same LeRobot process: from a converted store to S samples.

The warm-up is the same on both sides. With workers it ends before our pools are full
(`pool_batches`), so some of our timed batches still pay a freshly allocated storage: a cost
on our side only, kept so that the slow side's runs stay short. The peer runs LeRobot's own
default video backend, and every result records the backend LeRobot resolved. Rejected: a
time computed from a rate, or our whole process against LeRobot's loop after open (each side
charged for different work): every figure here is a run. Another peer (another loader) is one
more `peer_*` function returning the same record.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lola_data.stream import bench as b
from lola_data.stream.peer_config import anchor_rows, peer_config

PEER_SCRIPT = Path(__file__).with_name("lerobot_peer.py")


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def run_peer(python: str, cfg: dict) -> tuple[dict, float]:
    """The peer's own report and the wall seconds of its whole process, timed from here."""
    with tempfile.TemporaryDirectory() as tmp:
        config, out = Path(tmp) / "config.json", Path(tmp) / "peer.json"
        config.write_text(json.dumps(cfg))
        t = time.perf_counter()
        proc = subprocess.run([python, str(PEER_SCRIPT), str(config), str(out)], capture_output=True, text=True,
                              timeout=3600)
        seconds = time.perf_counter() - t
        if proc.returncode:
            raise RuntimeError(f"LeRobot peer failed:\n{proc.stderr[-3000:]}")
        return json.loads(out.read_text()), seconds


def peer_lerobot(opt: b.BenchOptions, target: b.Target, workers: int, timed: int) -> dict:
    plan = target.plan(opt.batch)
    steps = timed // opt.batch
    cfg = peer_config(plan, anchor_rows(plan, 0, b.WARMUP_BATCHES), anchor_rows(plan, b.WARMUP_BATCHES, steps),
                      workers=workers, batch=opt.batch)
    res, seconds = run_peer(opt.lerobot_python, cfg)
    keep = ("workers", "sample_processes", "video_backend", "video_backend_asked", "versions")
    return ({k: res[k] for k in keep} | {"samples": len(cfg["warmup"]) + res["samples"], "timed_samples": res["samples"]} |
            {k: round(res[k], 3) for k in ("sps", "cpu_ms_per_sample", "import_seconds", "open_seconds",
                                           "first_batch_seconds")} | {"process_seconds": round(seconds, 3)})


def _lola(*args: str) -> float:
    """Wall seconds of one `lola-data` command in a fresh process, as a user types it."""
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", b.MIX_ENTRY, *args], capture_output=True, text=True,
                          env=os.environ | {"TQDM_DISABLE": "1"})
    seconds = time.perf_counter() - t
    if proc.returncode:
        raise RuntimeError(f"lola-data {' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    return seconds


def ours(opt: b.BenchOptions, target: b.Target, workers: int, timed: int) -> dict:
    """The loop here, then `lola-data cache build --force` and `lola-data mix`, each a fresh process."""
    loop = b.stream_run(target, opt.batch, workers, timed, "none")
    samples = (b.WARMUP_BATCHES + timed // opt.batch) * opt.batch
    build = _lola("cache", "build", str(target.store), "--datasets", target.dataset, "--force")
    mix = _lola("mix", "--spec", str(target.spec(opt.batch)), "--store", str(target.store), "--samples", str(samples),
                "--workers", str(workers))
    return {"workers": workers, "samples": samples, "timed_samples": timed, "sps": round(loop["sps"], 1),
            "cpu_ms_per_sample": round(loop["cpu_ms_per_sample"], 3), "build_seconds": round(build, 3),
            "process_seconds": round(mix, 3)}


def _side(runs: list[dict]) -> dict:
    out: dict = {"runs": runs}
    for key in ("sps", "cpu_ms_per_sample", "process_seconds", "build_seconds"):
        if key in runs[0]:
            out[key] = b.median([r[key] for r in runs])
    if "build_seconds" in runs[0]:
        out["end_to_end_seconds"] = round(b.median([r["build_seconds"] + r["process_seconds"] for r in runs]), 3)
    if "video_backend" in runs[0]:
        backends = {r["video_backend"] for r in runs}
        if len(backends) != 1:
            raise RuntimeError(f"LeRobot resolved different video backends across runs: {sorted(backends)}")
        out["video_backend"] = backends.pop()
    return out


def pair(opt: b.BenchOptions, target: b.Target, workers: int) -> dict:
    timed = opt.peer_samples[target.name]
    got: dict = {"ours": [], "lerobot": [], "load_average_before_each": []}
    for _ in range(opt.repeats):
        got["load_average_before_each"].append(_load())
        got["ours"].append(ours(opt, target, workers, timed))
        got["lerobot"].append(peer_lerobot(opt, target, workers, timed))
    o, t = _side(got["ours"]), _side(got["lerobot"])
    return {"workers": workers, "warmup_batches": b.WARMUP_BATCHES, "timed_samples": timed,
            "samples": got["ours"][0]["samples"], "ours": o, "lerobot": t,
            "load_average_before_each": got["load_average_before_each"],
            "loop_ours_over_lerobot": round(o["sps"] / t["sps"], 2),
            "process_lerobot_over_ours": round(t["process_seconds"] / o["process_seconds"], 2),
            "end_to_end_lerobot_over_ours": round(t["process_seconds"] / o["end_to_end_seconds"], 2)}


def compare(opt: b.BenchOptions, target: b.Target, say) -> dict:
    """`pair` for each worker count of `opt.peer_workers`."""
    got = {}
    for w in opt.peer_workers:
        got[f"workers_{w}"] = m = pair(opt, target, w)
        say(target.name, f"{w} workers, ours vs LeRobot: loop {m['ours']['sps']} vs {m['lerobot']['sps']} samples/s, "
            f"process {m['ours']['process_seconds']} (+ build {m['ours']['build_seconds']}) vs "
            f"{m['lerobot']['process_seconds']} s, {m['lerobot']['video_backend']}")
    return got
