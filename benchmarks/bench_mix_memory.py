"""Peak memory of `mix` with and without `--report --dump-index` (docs/stream.md, "Batch memory").

    .venv/bin/python benchmarks/bench_mix_memory.py [--samples 20000] [--batch-size 64] [--repeats 1]
        [--out build/bench-mix-memory] [--json benchmarks/results/mix_memory.json] [--code DIR]

The store: the real BridgeData V2 sample (../shared/fixtures, 25 episodes) converted once and
copied under the names of 5 datasets of mixtures/pretrain.yaml, sampled with that spec
(`--allow-missing`) at the default worker count. Each run is a fresh `lola-data mix` process,
the two variants alternating; while it runs, the whole process tree is sampled every 50 ms
from the kernel (tests/memory_probe.py): private memory (Pss_Anon) plus every shared-memory
object it holds open, counted once at its allocated pages, so batches that no process has
touched since a worker filled them count too, and nothing mapped twice counts twice. The
figure asked for is the ratio of the peaks, flags over plain.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from memory_probe import usage  # noqa: E402
from shared_fixtures import FIXTURES  # noqa: E402

BRIDGE = FIXTURES / "rlds" / "bridge_dataset" / "1.0.0"
SPEC = ROOT / "mixtures" / "pretrain.yaml"
NAMES = ("bridge_dataset", "fractal20220817_data", "kuka", "taco_play", "roboturk")  # spec names in pretrain.yaml
INTERVAL_S = 0.05
MIB = 1 << 20


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "lola_data.cli", *args]


def build_store(out: Path) -> Path:
    """Bridge converted once (with its sampling cache), then copied under the other names."""
    store = out / "store"
    if all((store / n / "lola" / "cache" / "manifest.json").exists() for n in NAMES):
        return store
    shutil.rmtree(store, ignore_errors=True)
    subprocess.run(cli("convert", "oxe", str(BRIDGE), "--out", str(store)), check=True, cwd=ROOT)
    for name in NAMES[1:]:
        shutil.copytree(store / NAMES[0], store / name)  # copy2: the same bytes and times, so the cache holds
    subprocess.run(cli("cache", "build", str(store)), check=True, cwd=ROOT)
    return store


def run(store: Path, out: Path, samples: int, batch_size: int, flags: bool, code: Path = ROOT) -> dict:
    """One `mix` process of the lola-data in `code`: its peak memory, wall time and summary line."""
    extra = ["--report", str(out / "report.json"), "--dump-index", str(out / "index.parquet")] if flags else []
    cmd = cli("mix", "--spec", str(SPEC), "--store", str(store), "--allow-missing", "--samples", str(samples),
              "--batch-size", str(batch_size), *extra)
    load = os.getloadavg()
    t0 = time.perf_counter()
    env = {**os.environ, "PYTHONPATH": str(code)}
    proc = subprocess.Popen(cmd, cwd=code, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    peak: dict[str, int] = {}
    at_peak = {}
    while proc.poll() is None:
        now = usage(proc.pid)
        if now["total"] > peak.get("total", -1):
            at_peak = now
        for key, value in now.items():
            peak[key] = max(peak.get(key, 0), value)
        time.sleep(INTERVAL_S)
    seconds = time.perf_counter() - t0
    summary = [line for line in proc.stdout.read().splitlines() if " samples (" in line]
    if proc.returncode:
        raise SystemExit(f"mix exited {proc.returncode}: {' '.join(cmd)}")
    return {"flags": flags, "command": " ".join(cmd[1:]), "seconds": round(seconds, 2),
            "peak_total_mib": round(peak["total"] / MIB, 1), "peak_private_mib": round(peak["private"] / MIB, 1),
            "peak_shared_mib": round(peak["shared"] / MIB, 1), "peak_file_mib": round(peak["file"] / MIB, 1),
            "peak_rss_sum_mib": round(peak["rss_sum"] / MIB, 1), "processes_at_peak": at_peak.get("processes"),
            "summary": summary[0] if summary else None,
            "load_average_before": [round(x, 2) for x in load],
            "load_average_after": [round(x, 2) for x in os.getloadavg()]}


def _commit(code: Path) -> str:
    head = subprocess.run(["git", "-C", str(code), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", str(code), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True).stdout.strip()
    return head + (" (with uncommitted changes)" if dirty else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "bench-mix-memory")
    ap.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results" / "mix_memory.json")
    ap.add_argument("--code", type=Path, default=ROOT, help="the lola-data checkout whose mix runs")
    args = ap.parse_args()
    args.code = args.code.resolve()
    args.out.mkdir(parents=True, exist_ok=True)
    store = build_store(args.out)
    runs = []
    for r in range(args.repeats):
        for flags in (False, True):
            row = run(store, args.out, args.samples, args.batch_size, flags, args.code)
            runs.append(row)
            print(f"{'with --report --dump-index' if flags else 'plain':<28} peak {row['peak_total_mib']:8.1f} MiB "
                  f"(private {row['peak_private_mib']:.1f}, shared {row['peak_shared_mib']:.1f}; "
                  f"RSS summed {row['peak_rss_sum_mib']:.1f}) in {row['seconds']} s, "
                  f"load {row['load_average_before'][0]}", flush=True)
    plain = max(r["peak_total_mib"] for r in runs if not r["flags"])
    flagged = max(r["peak_total_mib"] for r in runs if r["flags"])
    result = {"benchmark": "bench_mix_memory", "command": " ".join(["benchmarks/bench_mix_memory.py", *sys.argv[1:]]),
              "store": {"source": "BridgeData V2 sample (25 episodes) copied under 5 dataset names",
                        "datasets": list(NAMES), "spec": "mixtures/pretrain.yaml --allow-missing"},
              "code": {"path": str(args.code), "commit": _commit(args.code)},
              "samples": args.samples, "batch_size": args.batch_size, "workers": "mix default",
              "measured": "peak over 50 ms samples of the mix process tree: Pss_Anon + shared-memory objects "
                          "held open (allocated pages, each once)",
              "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
              "peak_plain_mib": plain, "peak_with_flags_mib": flagged, "ratio": round(flagged / plain, 3),
              "runs": runs}
    print(f"peak with the flags / without: {flagged:.1f} / {plain:.1f} MiB = {flagged / plain:.3f}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
