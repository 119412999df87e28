"""The doctor's peers, run as their users run them (their own CLI, in their own environment
`.venv-doctor-peers`, built by `make doctor-peers`), and their findings mapped onto our defect
classes and episodes, for bench_doctor.py.

Each peer names its own checks; the maps below say which of our classes each check detects,
read from the peer's source (lerobot-lint 0.1.1, lerobot-doctor 0.2.0, robovet 0.2.2). Where one
peer check covers several of our classes (lint's DISCONTINUITY is its jump *and* its wrap
check; its MISSING_TASK both blank and placeholder text), it counts for each, which can only
raise the peer's recall. A finding counts only where the peer names episodes; a dataset-level
warning ("stuck in 5/6 episodes") names none and cannot feed a frame filter.
"""

from __future__ import annotations

import csv
import json
import re
import resource
import subprocess
import tempfile
import time
from pathlib import Path

PEERS_VENV = Path(__file__).parents[1] / ".venv-doctor-peers"

LINT = {"FROZEN_STATE": ["frozen_state"], "JITTER": ["jerky_action"], "DISCONTINUITY": ["jerky_action", "angle_wrap"],
        "SATURATED_JOINT": ["saturated"], "DEAD_JOINT": ["stuck_dim"], "GRIPPER_INERT": ["gripper_inert"],
        "ACTION_STATE_DIVERGENCE": ["action_state_mismatch"], "ACTION_RANGE_MISMATCH": ["action_state_mismatch"],
        "TIMESTAMP_NON_MONOTONIC": ["timestamp_drift"], "FRAME_DROPS": ["timestamp_drift"],
        "FPS_MISMATCH": ["timestamp_drift"], "SHORT_EPISODE": ["short_episode"],
        "DURATION_OUTLIER": ["duration_outlier"], "MISSING_TASK": ["instruction_missing", "placeholder_instruction"],
        "FROZEN_CAMERA": ["camera_frozen"]}
LINT_IMAGE = {"near-black": "camera_black", "near-white": "camera_overexposed", "near-zero variance": "camera_flat"}
ROBOVET = {"TIME-201": ["timestamp_drift"], "TIME-202": ["timestamp_drift"], "TIME-203": ["timestamp_drift"],
           "TIME-204": ["timestamp_drift"], "DATA-108": ["stuck_dim"]}
ROBOVET_SCORE = {"rough_motion": "jerky_action", "mostly_idle": "frozen_action", "duration_outlier": "duration_outlier",
                 "action_saturated": "saturated", "duplicate_of_ep": "duplicate_episode"}
# lerobot-doctor: (message pattern, class); the episode is the pattern's first group
DOCTOR = [(r"of episode (\d+) is consecutive identical actions", "frozen_action"),
          (r"Episode (\d+) has \d+ sudden large action jumps", "jerky_action"),
          (r"^Episode (\d+): .*too short", "short_episode"),
          (r"^Episode (\d+): .*frozen", "frozen_action"),
          (r"^Episode (\d+): .*action jump", "jerky_action"),
          (r"^Episode (\d+): .*(non-monotonic|dropped frame|interval|frame_index)", "timestamp_drift")]
DOCTOR_LISTS = [(r"shorter than \d+ frames .*?: \[([\d, ]*)\]", "short_episode"),
                (r"abnormally long episode\(s\) .*?: \[([\d, ]*)\]", "duration_outlier"),
                (r"abnormally short episode\(s\) .*?: \[([\d, ]*)\]", "duration_outlier")]


def _bin(name: str) -> str:
    return str(PEERS_VENV / "bin" / name)


def available() -> bool:
    return all(Path(_bin(n)).exists() for n in ("lelint", "lerobot-doctor", "robovet"))


def cpu_of_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(cmd: list[str], timeout: int, **kw) -> tuple[dict, subprocess.CompletedProcess]:
    """Wall seconds and CPU seconds (user + system, the process and what it waited for) of one
    command: the machine is shared, so wall time also measures the neighbours."""
    t0, c0 = time.perf_counter(), cpu_of_children()
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)
    return {"wall": time.perf_counter() - t0, "cpu": cpu_of_children() - c0}, p


def _run(cmd: list[str], timeout: int) -> tuple[dict, subprocess.CompletedProcess]:
    return timed(cmd, timeout)


def _add(found: dict[str, set], klass: str, episode) -> None:
    if episode is not None:
        found.setdefault(klass, set()).add(int(episode))


def run_lint(dataset: Path, timeout: int = 900) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "lint.json"
        seconds, p = _run([_bin("lelint"), "check", str(dataset), "--json", str(out)], timeout)
        ok = out.exists()
        data = json.loads(out.read_text()) if ok else {"findings": []}
    found: dict[str, set] = {}
    severities: dict[str, int] = {}
    for f in data["findings"]:
        severities[f["severity"]] = severities.get(f["severity"], 0) + 1
        classes = LINT.get(f["check"], [])
        if f["check"] == "DEGENERATE_IMAGE":
            classes = [c for key, c in LINT_IMAGE.items() if key in f["message"]]
        for c in classes:
            _add(found, c, f.get("episode"))
    return {"seconds": seconds, "exit": p.returncode, "found": found, "severities": severities,
            "error": None if ok else p.stderr[-300:]}


def run_robovet(dataset: Path, timeout: int = 900) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out, scores = Path(tmp) / "rv.json", Path(tmp) / "scores.csv"
        s1, p = _run([_bin("robovet"), "doctor", str(dataset), "--json", str(out)], timeout)
        s2, _ = _run([_bin("robovet"), "score", str(dataset), "--csv", str(scores)], timeout)
        seconds = {k: s1[k] + s2[k] for k in s1}
        data = json.loads(out.read_text()) if out.exists() else {"results": []}
        rows = list(csv.DictReader(scores.open())) if scores.exists() else []
    found: dict[str, set] = {}
    severities: dict[str, int] = {}
    for r in data["results"]:
        if r["severity"] == "PASS":
            continue
        severities[r["severity"]] = severities.get(r["severity"], 0) + 1
        for c in ROBOVET.get(r["check_id"], []):
            for e in r.get("episodes", []):
                _add(found, c, e)
    for row in rows:
        for flag in filter(None, row.get("flags", "").split("|")):
            klass = next((c for key, c in ROBOVET_SCORE.items() if flag.startswith(key)), None)
            if klass:
                _add(found, klass, row["episode_index"])
    return {"seconds": seconds, "exit": p.returncode, "found": found, "severities": severities}


def run_doctor_peer(dataset: Path, timeout: int = 900) -> dict:
    seconds, p = _run([_bin("lerobot-doctor"), "check", str(dataset), "--json"], timeout)
    try:
        data = json.loads(p.stdout)
    except json.JSONDecodeError:
        return {"seconds": seconds, "exit": p.returncode, "found": {}, "severities": {}, "error": p.stderr[-300:]}
    found: dict[str, set] = {}
    severities: dict[str, int] = {}
    for check in data["checks"]:
        for m in check["messages"]:
            if m["severity"] == "PASS":
                continue
            severities[m["severity"]] = severities.get(m["severity"], 0) + 1
            text = m["message"]
            for pattern, klass in DOCTOR:
                hit = re.search(pattern, text)
                if hit:
                    _add(found, klass, hit.group(1))
            for pattern, klass in DOCTOR_LISTS:
                hit = re.search(pattern, text)
                if hit:
                    for e in filter(None, (x.strip() for x in hit.group(1).split(","))):
                        _add(found, klass, e)
            for _, j in re.findall(r"\((\d+), (\d+)\)", text) if "near-duplicate" in text else []:
                _add(found, "duplicate_episode", j)  # the later episode of each pair is the copy
    return {"seconds": seconds, "exit": p.returncode, "found": found, "severities": severities}


PEERS = {"lerobot-lint": run_lint, "lerobot-doctor": run_doctor_peer, "robovet": run_robovet}
