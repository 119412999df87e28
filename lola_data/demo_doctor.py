"""The demo's doctor step: `lola-data doctor` on the demo store (its table, its JSON report, one
frame-filter file per dataset), then `mixtures/demo.yaml` mixed again with each dataset's filter
file added to its entry, as a user would add it; the mix report shows what each file removed."""

from __future__ import annotations

from pathlib import Path

import yaml

from lola_data.doctor import load_rules, run_doctor
from lola_data.doctor.report import render, write_filters, write_report
from lola_data.store.atomic import atomic_write
from lola_data.stream.run import MixOptions, run_mix


def run_doctor_demo(store: Path, reports: Path, spec: Path, samples: int = 512) -> dict:
    report = run_doctor(store, load_rules(None))
    print(render(report))
    out = reports / "doctor"
    write_report(report, out)
    files = write_filters(report, out, "warning")
    doc = yaml.safe_load(spec.read_text())
    for entry in doc["datasets"]:
        if entry["name"] in files:  # the list file's path is relative to the spec, as always
            entry["filters"] = [*entry.get("filters", []), {"type": "list", "file": f"{out.name}/{entry['name']}.txt"}]
    filtered = reports / f"{spec.stem}_doctor.yaml"
    atomic_write(filtered, ("# written by the demo: " + spec.name + " with the doctor's frame-filter files\n"
                            + yaml.safe_dump(doc, sort_keys=False)).encode())
    opt = MixOptions(samples=samples, index_only=True, report=reports / "mix-doctor.json")
    mix = run_mix(filtered, store, opt)
    print(f"doctor report: {out / 'doctor.json'}\nfiltered spec: {filtered}\nfiltered mix report: {opt.report}")
    return {"findings": {d.name: len(d.findings) for d in report["datasets"]},
            "removed": {name: f["removed"][-1]["frames"] for name, f in mix["filters"].items()}}
