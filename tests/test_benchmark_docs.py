"""docs/benchmarks.md quotes only what the committed stream report measured, and that report
pairs the same processes and the same work on both sides, with LeRobot on its own default
video backend (the rules are the ones docs/benchmarks.md states; the report is the one
benchmarks/bench_stream.py wrote)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lola_data.stream.bench_render import BEGIN, END, render, update_doc

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks.md"
REPORT = json.loads((ROOT / "benchmarks" / "results" / "stream.json").read_text())
PAIRS = [(name, key, pair) for name in ("realistic", "synthetic", "bridge") if "lerobot" in REPORT.get(name, {})
         for key, pair in REPORT[name]["lerobot"].items()]


def test_docs_generated_section_is_exactly_what_the_committed_report_renders():
    doc = DOC.read_text()
    assert update_doc(doc, REPORT) == doc
    assert render(REPORT) in doc


def test_docs_refuse_a_second_or_missing_generated_section():
    with pytest.raises(ValueError, match="exactly one generated section"):
        update_doc("no markers", REPORT)
    with pytest.raises(ValueError, match="exactly one generated section"):
        update_doc(f"{BEGIN}\n{END}\n{BEGIN}\n{END}\n", REPORT)


def test_report_records_its_command_machine_and_load():
    assert "benchmarks/bench_stream.py" in REPORT["command"]
    machine = REPORT["machine"]
    assert machine["cpus"] >= 1 and len(machine["load_average_at_start"]) == 3
    assert len(machine["load_average_at_end"]) == 3
    assert REPORT["finished_utc"] >= REPORT["started_utc"]


def test_report_compares_in_process_and_with_workers_on_the_realistic_store_and_bridge():
    assert {(name, key) for name, key, _ in PAIRS} >= {(n, f"workers_{w}") for n in ("realistic", "bridge")
                                                       for w in (0, 2)}


@pytest.mark.parametrize("name,key,pair", PAIRS, ids=[f"{n}-{k}" for n, k, _ in PAIRS])
def test_every_paired_run_has_the_same_processes_and_samples_on_both_sides(name, key, pair):
    assert len(pair["ours"]["runs"]) == len(pair["lerobot"]["runs"]) == len(pair["load_average_before_each"]) >= 3
    for ours, theirs in zip(pair["ours"]["runs"], pair["lerobot"]["runs"]):
        assert ours["workers"] == theirs["workers"] == pair["workers"]
        # LeRobot's samples came from that many processes: its DataLoader workers, or its one loop
        assert theirs["sample_processes"] == max(1, pair["workers"])
        assert ours["samples"] == theirs["samples"] == pair["samples"]
        assert ours["timed_samples"] == theirs["timed_samples"] == pair["timed_samples"]


@pytest.mark.parametrize("name,key,pair", PAIRS, ids=[f"{n}-{k}" for n, k, _ in PAIRS])
def test_every_lerobot_run_used_lerobots_own_default_backend_torchcodec(name, key, pair):
    for run in pair["lerobot"]["runs"]:
        assert run["video_backend_asked"] is None
        assert run["video_backend"] == "torchcodec"
        assert run["versions"]["lerobot"] == "0.6.1"


@pytest.mark.parametrize("name,key,pair", PAIRS, ids=[f"{n}-{k}" for n, k, _ in PAIRS])
def test_every_median_and_ratio_follows_from_the_runs_listed_beside_it(name, key, pair):
    o, t = pair["ours"], pair["lerobot"]
    for side in (o, t):
        for k in ("sps", "process_seconds"):
            values = sorted(r[k] for r in side["runs"])
            assert side[k] == values[len(values) // 2]
    assert pair["loop_ours_over_lerobot"] == round(o["sps"] / t["sps"], 2)
    assert pair["process_lerobot_over_ours"] == round(t["process_seconds"] / o["process_seconds"], 2)
    assert pair["end_to_end_lerobot_over_ours"] == round(t["process_seconds"] / o["end_to_end_seconds"], 2)
