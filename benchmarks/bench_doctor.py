"""`lola-data doctor` beside lerobot-lint, lerobot-doctor and robovet: recall and false positives
per defect class on planted data, findings on clean conversions, and time (docs/benchmarks.md).

    make doctor-peers      # the peers' own environment, .venv-doctor-peers (Python 3.12)
    .venv/bin/python benchmarks/bench_doctor.py [--out build/bench-doctor] [--peers a,b] [--no-peers]
    .venv/bin/python benchmarks/bench_doctor.py --out build/bench-doctor --timing-only --repeats 20

Datasets (all written through the store writer, sampling caches built as `cache build` does):
- the planted corpus (lola_data/doctor/planted.py): one dataset per defect class, 6 episodes of
  40 frames at 10 fps, two 64 px AV1 cameras, the defect in episodes 1 and 4 (see CLASSES);
- clean conversions: the real Bridge sample (../shared/fixtures) through `convert oxe`, and the
  demo's generated datasets (synthetic, OXE, AgiBot, Franka teleop) through their converters;
- a timing dataset: 250 clean episodes of 80 frames (20,000 frames), for ms per 10,000 frames.

Recall of a tool on a class: planted episodes of that class's dataset it names under a check of
that class. False positives: episodes it names under a class that carry no planted defect at all
(the corpus's clean episodes and its clean dataset). On the clean conversions there is no ground
truth: the table lists findings by severity. Time: each tool's CLI per dataset, wall clock, one
process (as users run them; startup included on both sides); the doctor's in-process check time
is reported apart, on the timing dataset, split into loading, numeric checks and camera checks.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))
import doctor_peers  # noqa: E402
from shared_fixtures import FIXTURES  # noqa: E402

from lola_data.cache import build_store_cache  # noqa: E402
from lola_data.doctor import load_rules  # noqa: E402
from lola_data.doctor.planted import CLASSES, LOLA_CLASSES, corpus, plant  # noqa: E402
from lola_data.doctor.run import doctor_dataset  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "doctor.json"


def build_clean(store: Path, sources: Path) -> list[str]:
    """The real Bridge sample and the demo's conversions, as `make demo` makes them."""
    from converters.agibot.convert import AgibotOptions, run_agibot
    from converters.agibot.raw_writer import write_release
    from converters.franka.convert import FrankaOptions, run_franka
    from converters.oxe.convert import OxeOptions, run_oxe
    from converters.oxe.demo_sources import write_demo_sources
    from lola_data import demo
    from teleop.inputs import ScriptedInput
    from teleop.recorder import record
    from teleop.sim import SimFranka

    run_oxe(FIXTURES / "rlds", store / "fixture", OxeOptions(cache=False))
    for name, cameras, fps, episodes in demo.DATASETS:
        demo._write(store / "demo", name, cameras, fps, episodes, 40, 0)
    run_oxe(write_demo_sources(sources / "oxe"), store / "demo", OxeOptions(cache=False))
    run_agibot(write_release(sources / "agibot", demo.AGIBOT_TASKS), store / "demo",
               AgibotOptions(cache=False, skip_bad=True))
    (sources / "franka").mkdir(parents=True, exist_ok=True)
    for i, (instruction, subtasks, steps) in enumerate(demo.TELEOP):
        record(SimFranka(height=120, width=160), ScriptedInput(steps=steps), sources / "franka" / f"episode_{i}.mcap",
               instruction, seconds=20, subtasks=subtasks)
    run_franka(sources / "franka", store / "demo", FrankaOptions(cache=False))
    build_store_cache(store / "fixture")
    build_store_cache(store / "demo")
    return [f"fixture/{p.name}" for p in sorted((store / "fixture").iterdir()) if p.is_dir() and not p.name.startswith(".")] + \
           [f"demo/{p.name}" for p in sorted((store / "demo").iterdir()) if p.is_dir() and not p.name.startswith(".")]


def ours(dataset: Path) -> dict:
    """The doctor's CLI on one dataset, in a fresh process (as the peers run), and its findings."""
    out = dataset.parent / ".doctor" / dataset.name
    seconds, p = doctor_peers.timed([sys.executable, "-m", "lola_data.cli", "doctor", str(dataset.parent), "--datasets",
                                     dataset.name, "--out", str(out)], 900, env={**os.environ, "PYTHONPATH": str(ROOT)})
    if p.returncode:
        raise SystemExit(f"doctor failed on {dataset}: {p.stderr.strip()[-400:]}")
    report = json.loads((out / "doctor.json").read_text())["datasets"][0]
    found: dict[str, set] = {}
    severities: dict[str, int] = {}
    for f in report["findings"]:
        found.setdefault(f["class"], set()).add(f["episode"])
        severities[f["severity"]] = severities.get(f["severity"], 0) + 1
    return {"seconds": seconds, "exit": p.returncode, "found": found, "severities": severities}


def timing(store: Path, repeats: int = 5) -> dict:
    """In-process check time on the 20,000-frame dataset, one process on one core: CPU time (the
    machine is shared, so wall time measures the neighbours too; it is recorded beside), best of
    `repeats`."""
    root = store / "timing"
    if not (root / "meta").exists():
        plant(store, "timing", None, episodes=250, length=80, seed=7)
        build_store_cache(store, ["timing"])
    book = load_rules(None)
    best = None
    for _ in range(repeats):
        rep = doctor_dataset(root, book)
        wall = {"load": rep.load_seconds, "numeric": rep.numeric_seconds, "images": rep.image_seconds}
        if best is None or sum(rep.cpu_seconds.values()) < sum(best[0].values()):
            best = (dict(rep.cpu_seconds), wall)
    cpu, wall = best
    per10k = {k: round(v * 1e3 * 10_000 / rep.frames, 2) for k, v in cpu.items()}
    return {"dataset": "timing", "frames": rep.frames, "episodes": rep.episodes, "cameras": 2,
            "cpu_ms_per_10k_frames": per10k,
            "cpu_ms_per_10k_frames_without_cameras": round(per10k["load"] + per10k["numeric"], 2),
            "cpu_ms_per_10k_frames_per_camera": round(per10k["images"] / 2, 2),
            "wall_ms_per_10k_frames": {k: round(v * 1e3 * 10_000 / rep.frames, 2) for k, v in wall.items()},
            "findings": len(rep.findings), "repeats": repeats, "load_average": list(os.getloadavg())}


def score(planted: list[dict], runs: dict[str, dict[str, dict]]) -> dict:
    """Recall and false positives per class, per tool."""
    out = {}
    for tool, per in runs.items():
        rows = {}
        for klass in CLASSES:
            p = next(x for x in planted if x["klass"] == klass)
            got = per[p["name"]]["found"].get(klass, set())
            fp = sum(len(set(r["found"].get(klass, set())) - set(q["planted"]))
                     for q in planted for r in [per[q["name"]]])
            rows[klass] = {"recall": len(set(got) & set(p["planted"])) / len(p["planted"]), "false_positives": fp,
                           "detects": bool(set(got) & set(p["planted"]))}
        out[tool] = rows
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "bench-doctor")
    ap.add_argument("--peers", default=",".join(doctor_peers.PEERS))
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--timing-only", action="store_true", help="re-measure the in-process timing into the results")
    ap.add_argument("--repeats", type=int, default=5, help="timing runs, the least CPU kept (neighbours only add)")
    a = ap.parse_args()
    store = a.out / "store"
    if a.timing_only:
        result = json.loads(RESULTS.read_text())
        result["timing"] = timing(store, a.repeats)
        result["timing"]["command"] = "python benchmarks/bench_doctor.py " + " ".join(sys.argv[1:])
        RESULTS.write_text(json.dumps(result, indent=1) + "\n")
        print(render(result))
        return
    if not (store / "planted" / "planted.json").exists():
        corpus(store / "planted")
        build_store_cache(store / "planted")
    planted = json.loads((store / "planted" / "planted.json").read_text())
    clean = build_clean(store / "clean", a.out / "sources") if not (store / "clean").exists() else \
        [f"{g}/{p.name}" for g in ("fixture", "demo") for p in sorted((store / "clean" / g).iterdir())
         if p.is_dir() and not p.name.startswith(".")]
    tools = {"lola-data doctor": ours}
    if not a.no_peers:
        if not doctor_peers.available():
            raise SystemExit("the peers are not installed: run `make doctor-peers` (or pass --no-peers)")
        tools.update({n: doctor_peers.PEERS[n] for n in a.peers.split(",")})
    runs: dict[str, dict] = {t: {} for t in tools}
    clean_runs: dict[str, dict] = {t: {} for t in tools}
    for tool, fn in tools.items():
        for p in planted:
            runs[tool][p["name"]] = fn(store / "planted" / p["name"])
            s = runs[tool][p["name"]]["seconds"]
            print(f"{tool:<18} {p['name']:<34} {s['wall']:7.2f}s wall {s['cpu']:7.2f}s cpu", flush=True)
        for name in clean:
            clean_runs[tool][name] = fn(store / "clean" / name)
            s = clean_runs[tool][name]["seconds"]
            print(f"{tool:<18} {name:<34} {s['wall']:7.2f}s wall {s['cpu']:7.2f}s cpu", flush=True)
    frames = {p["name"]: json.loads((store / "planted" / p["name"] / "meta" / "info.json").read_text())["total_frames"]
              for p in planted}
    result = {
        "command": "python benchmarks/bench_doctor.py " + " ".join(sys.argv[1:]),
        "load_average_start": list(os.getloadavg()), "cpu_count": os.cpu_count(),
        "corpus": {"datasets": len(planted), "episodes_per_dataset": planted[0]["episodes"],
                   "frames": sum(frames.values()), "classes": CLASSES, "lola_classes": list(LOLA_CLASSES)},
        "score": score(planted, runs),
        "clean_conversions": {t: {n: r["severities"] for n, r in per.items()} for t, per in clean_runs.items()},
        "seconds_per_dataset": {t: {f"{k}_mean": round(sum(r["seconds"][k] for r in per.values()) / len(per), 3)
                                    for k in ("wall", "cpu")} | {
                                    f"{k}_ms_per_10k_frames": round(1e7 * sum(r["seconds"][k] for r in per.values())
                                                                    / sum(frames.values()), 1) for k in ("wall", "cpu")}
                                for t, per in runs.items()},
        "timing": timing(store, a.repeats),
        "load_average_end": list(os.getloadavg()),
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1, default=sorted) + "\n")
    print(render(result))
    print(f"results: {RESULTS}")


def render(result: dict) -> str:
    tools = list(result["score"])
    head = f"{'class':<26}" + "".join(f"{t:>22}" for t in tools)
    lines = [head, f"{'':<26}" + "".join(f"{'recall  FP':>22}" for _ in tools)]
    for klass in result["corpus"]["classes"]:
        cells = []
        for t in tools:
            r = result["score"][t][klass]
            cells.append(f"{r['recall']:>14.0%} {r['false_positives']:>7d}")
        lines.append(f"{klass:<26}" + "".join(cells))
    lines.append("errors on clean conversions: " + ", ".join(
        f"{t}: {sum(s.get('error', 0) + s.get('FAIL', 0) for s in per.values())}"
        for t, per in result["clean_conversions"].items()))
    lines.append("CLI per dataset (planted corpus), mean wall / CPU seconds: " + ", ".join(
        f"{t}: {v['wall_mean']} / {v['cpu_mean']}" for t, v in result["seconds_per_dataset"].items()))
    t = result["timing"]
    lines.append(f"doctor in-process CPU ms per 10k frames: {t['cpu_ms_per_10k_frames']} (without cameras "
                 f"{t['cpu_ms_per_10k_frames_without_cameras']}, cameras {t['cpu_ms_per_10k_frames_per_camera']} each)")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
