"""`lola-data doctor`: every check in force over each dataset of a store, timed, as data.

One dataset at a time: its inputs are loaded once (inputs.py), every enabled check runs on
them, and a check that cannot apply says why. Numeric and camera checks are timed apart, since
the camera ones read image bytes (the renditions) and the numeric ones only small arrays.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from lola_data.doctor import episodes, images, language, numeric
from lola_data.doctor.findings import Finding, NotApplicable
from lola_data.doctor.inputs import load
from lola_data.doctor.rules import RuleBook
from lola_data.store.reader import Store

NUMERIC = {**numeric.CHECKS, **episodes.CHECKS, **language.CHECKS}


@dataclass
class DatasetReport:
    name: str
    episodes: int
    frames: int
    lengths: list[int]
    findings: list[Finding] = field(default_factory=list)
    not_applicable: dict[str, str] = field(default_factory=dict)
    window: str = "the rule's"
    numeric_seconds: float = 0.0
    image_seconds: float = 0.0
    load_seconds: float = 0.0
    cpu_seconds: dict = field(default_factory=dict)  # the same three phases in this process's CPU time

    def to_json(self) -> dict:
        return {"name": self.name, "episodes": self.episodes, "frames": self.frames, "sample_window": self.window,
                "seconds": {"load": round(self.load_seconds, 6), "numeric": round(self.numeric_seconds, 6),
                            "images": round(self.image_seconds, 6)},
                "cpu_seconds": {k: round(v, 6) for k, v in self.cpu_seconds.items()},
                "not_applicable": self.not_applicable, "findings": [f.to_json() for f in self.findings]}


def _spec_entries(spec, names: list[str]) -> dict[str, tuple]:
    """Store dataset name -> (sample spec, entry) for the spec's enabled datasets present."""
    out = {}
    if spec is None:
        return out
    for entry in spec.enabled:
        found = next((n for n in (entry.name, *entry.aliases) if n in names), None)
        if found is not None:
            out[found] = (spec.sample, entry)
    return out


def doctor_dataset(root: Path, book: RuleBook, *, spec_entry=None, with_images: bool = True) -> DatasetReport:
    t0, c0 = time.perf_counter(), time.process_time()
    d = load(root)
    rules = book.for_dataset(root.name)
    rep = DatasetReport(root.name, len(d.episodes), d.frames, d.episodes[:, 1].tolist())
    rep.load_seconds = time.perf_counter() - t0
    rep.cpu_seconds["load"] = time.process_time() - c0

    def run(rule_id: str, call) -> None:
        rule = rules[rule_id]
        if not rule.enabled:
            rep.not_applicable[rule_id] = "disabled by the rules file"
            return
        try:
            rep.findings.extend(call(rule))
        except NotApplicable as e:
            rep.not_applicable[rule_id] = str(e)

    t0, c0 = time.perf_counter(), time.process_time()
    for rule_id, fn in NUMERIC.items():
        run(rule_id, lambda rule, fn=fn: fn(d, rule))
    window = episodes.SampleWindow.of(d, rules["history_clamped"], rules["horizon_past_end"], spec_entry)
    rep.window = window.origin
    for rule_id, fn in episodes.WINDOW_CHECKS.items():
        run(rule_id, lambda rule, fn=fn: fn(d, rule, window))
    rep.numeric_seconds = time.perf_counter() - t0
    rep.cpu_seconds["numeric"] = time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    if with_images:
        wanted = [i for i in images.CHECKS if rules[i].enabled]
        stats = {cam: images.camera_stats(d, cam) for cam in d.cache.cameras} if wanted else {}
        for rule_id, fn in images.CHECKS.items():
            run(rule_id, lambda rule, fn=fn: fn(d, rule, stats))
    else:
        rep.not_applicable.update({i: "--no-images" for i in images.CHECKS})
    rep.image_seconds = time.perf_counter() - t0
    rep.cpu_seconds["images"] = time.process_time() - c0
    d.cache.close()
    rep.findings.sort(key=lambda f: (f.episode, -f.rank, f.check))
    return rep


def run_doctor(store: Path, book: RuleBook, *, datasets: list[str] | None = None, spec=None,
               with_images: bool = True) -> dict:
    """Doctor every dataset (or those named) of a store; the report as a JSON-ready dict."""
    names = datasets or Store(store).dataset_names()
    entries = _spec_entries(spec, names)
    reports = []
    for name in tqdm(names, desc="doctor", unit="dataset", disable=len(names) < 2):
        reports.append(doctor_dataset(Path(store) / name, book, spec_entry=entries.get(name), with_images=with_images))
    return {"store": str(store), "spec": getattr(spec, "path", None), "cpu_count": os.cpu_count(),
            "load_average": list(os.getloadavg()), "rules": book.to_json(), "datasets": reports}
