"""The doctor's findings as data: a table for people, a JSON report, and one frame-filter file per
dataset in the `list` filter's format (mixture/filters.py), which a spec uses as it is:

    datasets:
      - name: bridge_dataset
        filters: [{type: list, file: doctor/bridge_dataset.txt}]

A list file names frames of one dataset (its lines carry no dataset name), hence one file per
dataset. A finding about the whole episode (its instruction, its length, a copy of another) is
an `episode` line; one about some frames is an `episode,frame` line per frame. Findings below
the filter severity (default `warning`) stay in the report and out of the file. Every file is
written atomically, and a dataset with nothing to remove still gets its (comment-only) file, so
a spec naming it keeps working after its data is fixed.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from lola_data.doctor.rules import SEVERITIES
from lola_data.store.atomic import atomic_write

REPORT = "doctor.json"


def to_json(report: dict) -> dict:
    return {**report, "datasets": [d.to_json() for d in report["datasets"]]}


def filter_lines(rep, severity: str) -> list[str]:
    """The list-file lines of one dataset's findings at `severity` or worse."""
    least = SEVERITIES.index(severity)
    whole: dict[int, list[str]] = {}
    frames: dict[int, dict[int, list[str]]] = {}
    for f in rep.findings:
        if f.rank < least:
            continue
        if f.frames is None:
            whole.setdefault(f.episode, []).append(f.check)
        else:
            per = frames.setdefault(f.episode, {})
            for a, b in f.frames:
                for k in range(a, b):
                    per.setdefault(k, []).append(f.check)
    lines = []
    for e in sorted(set(whole) | set(frames)):
        if e in whole:
            lines.append(f"{e}  # {', '.join(sorted(set(whole[e])))}")
            continue
        lines += [f"{e},{k}  # {', '.join(sorted(set(c)))}" for k, c in sorted(frames[e].items())]
    return lines


def write_filters(report: dict, out: Path, severity: str) -> dict[str, Path]:
    """`out/<dataset>.txt` for each dataset; returns them by dataset."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for rep in report["datasets"]:
        lines = filter_lines(rep, severity)
        head = [f"# lola-data doctor: frames of {rep.name} with a finding at {severity} or worse "
                f"({len(lines)} lines); format: `episode` or `episode,frame`",
                f"# use in a spec: filters: [{{type: list, file: {out.name}/{rep.name}.txt}}]"]
        path = out / f"{rep.name}.txt"
        atomic_write(path, ("\n".join(head + lines) + "\n").encode())
        paths[rep.name] = path
    return paths


def write_report(report: dict, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / REPORT
    atomic_write(path, (json.dumps(to_json(report), indent=1) + "\n").encode())
    return path


def _union_frames(fs: list, lengths: list[int]) -> int:
    """Frames concerned by a check's findings, each frame once (several dims may flag one)."""
    per: dict[int, set] = {}
    for f in fs:
        got = per.setdefault(f.episode, set())
        got.update(range(lengths[f.episode]) if f.frames is None else (k for a, b in f.frames for k in range(a, b)))
    return sum(len(v) for v in per.values())


def render(report: dict) -> str:
    """Per dataset: one row per check with findings (episodes, frames, worst severity), then the
    checks that could not apply and why."""
    lines = [f"{'dataset':<28} {'check':<24} {'severity':<8} {'episodes':>8} {'frames':>8}  example"]
    na: dict[tuple[str, str], list[str]] = {}
    for rep in report["datasets"]:
        by_check: dict[str, list] = {}
        for f in rep.findings:
            by_check.setdefault(f.check, []).append(f)
        if not by_check:
            lines.append(f"{rep.name:<28} {'(no findings)':<24}")
        for check, fs in sorted(by_check.items(), key=lambda kv: (-max(f.rank for f in kv[1]), kv[0])):
            worst = max(fs, key=lambda f: f.rank)
            frames = _union_frames(fs, rep.lengths)
            example = f"ep {worst.episode}: {worst.message}"
            lines.append(f"{rep.name:<28} {check:<24} {worst.severity:<8} {len({f.episode for f in fs}):>8d} "
                         f"{frames:>8d}  {example[:90]}")
        for check, why in rep.not_applicable.items():
            na.setdefault((check, why), []).append(rep.name)
    counts = Counter(f.severity for rep in report["datasets"] for f in rep.findings)
    lines.append("findings: " + ", ".join(f"{counts.get(s, 0)} {s}" for s in reversed(SEVERITIES)))
    if na:
        lines.append("checks that did not run:")
        lines += [f"  {check} on {', '.join(names)}: {why}" for (check, why), names in sorted(na.items())]
    return "\n".join(lines)
