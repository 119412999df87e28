"""Sampler start-up time and memory against the number of episodes (docs/scale.md).

    .venv/bin/python benchmarks/bench_scale.py [--episodes 10000 100000] [--out build/scale]

Writes state/action-only stores (video does not change what the sampler holds) of the given
episode counts through the real writer, builds their caches, then in a fresh process per
store measures: plan start-up (spec, bind, episode lengths, schedule, opening the cache),
anonymous RSS added by the plan, and the time of the first global batch of 1280 rows.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from lola_data.cache import build_store_cache
from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet, episode_key

SPEC = """name: scale
batch_size: 1280
datasets: [{name: many, weight: 1}]
"""


def write(store: Path, episodes: int) -> None:
    """Resumable: finished episodes are skipped, a fresh cache is left as it is."""
    f = FeatureSet.from_dict({"observation.state": {"dtype": "float32", "shape": [8], "names": None},
                              "action": {"dtype": "float32", "shape": [7], "names": None}})
    with DatasetWriter(store, "many", DatasetSchema(fps=10, features=f)) as w:
        for i in range(episodes):
            if w.done(episode_key(i)):
                continue
            n = 20 + (i * 7919) % 100  # 20..119 frames, mean ~70 (the paper's mixture: ~56 frames/episode)
            rng = np.random.default_rng(i)
            w.add_episode(episode_key(i), {"observation.state": rng.normal(size=(n, 8)).astype(np.float32),
                                           "action": rng.normal(size=(n, 7)).astype(np.float32)}, "task")
    build_store_cache(store, progress=False)


def measure(store: Path, spec: Path) -> dict:
    """Run in a fresh process: the figures of one store."""
    def anon() -> float:
        line = next(x for x in Path("/proc/self/status").read_text().splitlines() if x.startswith("RssAnon"))
        return int(line.split()[1]) / 1024

    import torch  # noqa: F401  (imported before the baseline, as in training)
    from lola_data.stream.loader import StreamPlan

    base = anon()
    t = time.perf_counter()
    plan = StreamPlan(store, spec)
    plan.assembler  # opens every cache
    startup = time.perf_counter() - t
    t = time.perf_counter()
    plan.schedule.rows(0)
    first = time.perf_counter() - t
    t = time.perf_counter()
    for s in range(1, 101):
        plan.schedule.rows(s)
    per_batch = (time.perf_counter() - t) / 100
    m = plan.mixture.present[0]
    return {"episodes": m.episodes, "frames": m.frames, "startup_s": round(startup, 3),
            "plan_rss_mib": round(anon() - base, 1), "first_batch_ms": round(first * 1e3, 2),
            "schedule_ms_per_global_batch": round(per_batch * 1e3, 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--out", default="build/scale")
    ap.add_argument("--measure", nargs=2, help=argparse.SUPPRESS)  # internal: STORE SPEC in a fresh process
    a = ap.parse_args()
    if a.measure:
        print(json.dumps(measure(Path(a.measure[0]), Path(a.measure[1]))))
        return
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = out / "scale.yaml"
    spec.write_text(SPEC)
    rows = []
    for n in a.episodes:
        store = out / f"store-{n}"
        t = time.perf_counter()
        write(store, n)
        print(f"{n} episodes written and cached in {time.perf_counter() - t:.0f}s", file=sys.stderr)
        proc = subprocess.run([sys.executable, __file__, "--measure", str(store), str(spec)], capture_output=True,
                              text=True, check=True)
        rows.append(json.loads(proc.stdout))
        print(json.dumps(rows[-1]))
    (out / "scale.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
