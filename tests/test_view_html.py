"""`mix --html`: the page renders in a real headless Chromium (driven by Playwright) without
console errors or network requests, every number on it equals the JSON report of the same run,
the samples it shows are the run's first samples per dataset, and a screenshot is not blank."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest

from browser_helpers import offsite, render
from stream_helpers import spec_text, two_dataset_store

from lola_data.cli import main

SAMPLES = 46  # not a whole number of batches of 12, so realized fractions differ from the targets


@pytest.fixture(scope="module")
def page_and_report(tmp_path_factory):
    root = tmp_path_factory.mktemp("view_html")
    store = two_dataset_store(root)
    (root / "drop.txt").write_text("# episode 2 of arm is dropped\n2\n")
    spec = root / "spec.yaml"
    spec.write_text(spec_text([{"name": "arm", "weight": 2, "filters": [{"type": "list", "file": "drop.txt",
                                                                         "action": "drop"}]},
                               {"name": "duo", "weight": 1}]))
    html, report, index = root / "mix.html", root / "mix.json", root / "index.parquet"
    assert main(["mix", "--spec", str(spec), "--store", str(store), "--samples", str(SAMPLES), "--workers", "0",
                 "--report", str(report), "--dump-index", str(index), "--html", str(html)]) == 0
    seen = render(html, """() => {
          const cells = sel => Array.from(document.querySelectorAll(sel)).map(td => ({
            dataset: td.closest('tr').dataset.dataset, field: td.dataset.field, filter: td.dataset.filter || null,
            value: Number(td.dataset.value), text: td.textContent.trim()}));
          return {datasets: cells('#datasets td[data-field]'), fill: cells('#fill td[data-field]'),
                  filters: cells('#filters td[data-field]'),
                  bars: Array.from(document.querySelectorAll('#fractions rect.bar')).map(r => ({
                    dataset: r.dataset.dataset, field: r.dataset.field, value: Number(r.dataset.value)})),
                  samples: Array.from(document.querySelectorAll('section.dataset')).map(s => ({
                    dataset: s.dataset.dataset,
                    shown: Array.from(s.querySelectorAll('.sample')).map(x => ({
                      global: Number(x.dataset.globalIndex), history: x.querySelectorAll('.history > div').length,
                      pads: x.querySelectorAll('.history > .pad').length,
                      nocam: x.querySelectorAll('.nocam').length, text: x.querySelector('.meta').textContent}))}))};
        }""")
    return seen["dom"], json.loads(report.read_text()), seen, seen["shot"], pq.read_table(index).to_pylist()


def test_the_page_renders_offline_without_console_errors(page_and_report):
    dom, _, seen, _, _ = page_and_report
    assert seen["console"] == []
    assert seen["images_ok"] == "true"  # the page's own check that every inline picture decoded
    assert offsite(seen["requests"]) == []


def _pct(text: str) -> float:
    assert text.endswith("%")
    return float(text[:-1]) / 100


def test_the_fractions_table_and_chart_equal_the_json_report(page_and_report):
    dom, report, _, _, _ = page_and_report
    want = {d["name"]: d for d in report["datasets"]}
    assert {c["dataset"] for c in dom["datasets"]} == set(want)
    for c in dom["datasets"]:
        value = want[c["dataset"]][c["field"]]
        assert c["value"] == value
        if c["field"] in ("target_fraction", "fraction"):
            assert _pct(c["text"]) == pytest.approx(value, abs=5e-6)  # shown to 3 decimals of a percent
        else:
            assert float(c["text"]) == value
    assert sorted((b["dataset"], b["field"], b["value"]) for b in dom["bars"]) == sorted(
        (n, f, d[f]) for n, d in want.items() for f in ("target_fraction", "fraction"))
    assert sum(want[n]["count"] for n in want) == SAMPLES
    assert any(d["fraction"] != d["target_fraction"] for d in want.values())  # the two columns can be told apart


def test_the_fill_audit_and_filter_tables_equal_the_json_report(page_and_report):
    dom, report, _, _, _ = page_and_report
    fill = {r["dataset"]: r for r in report["fill"]}
    assert {c["dataset"] for c in dom["fill"]} == set(fill) == {"arm", "duo"}
    for c in dom["fill"]:
        key, _, slot = c["field"].partition(".")
        assert c["value"] == (fill[c["dataset"]][key][slot] if slot else fill[c["dataset"]][key])
    assert len(dom["fill"]) == 2 * (1 + 3 + 7)  # samples, 3 slots, 7 more columns
    rows = {(c["dataset"], c["field"], c["filter"]): c["value"] for c in dom["filters"]}
    arm = report["filters"]["arm"]
    assert rows[("arm", "anchors", None)] == arm["anchors"] == 30 + 5 + 12 + 20
    assert rows[("arm", "kept", None)] == arm["kept"] == 30 + 5 + 20
    assert [(k[2], v) for k, v in rows.items() if k[1] == "removed"] == [
        (r["filter"], r["frames"]) for r in arm["removed"]] == [("list(drop drop.txt)", 12)]


def test_the_sample_strips_are_each_datasets_first_samples_of_the_run(page_and_report):
    dom, _, _, _, index = page_and_report
    first = {}
    for row in index:  # the run's own index dump, in stream order
        first.setdefault(row["dataset"], [])
        if len(first[row["dataset"]]) < 3:
            first[row["dataset"]].append(row)
    shown = {s["dataset"]: s["shown"] for s in dom["samples"]}
    assert set(shown) == set(first)
    for name, rows in first.items():
        assert [s["global"] for s in shown[name]] == [r["global_index"] for r in rows]
        for s, r in zip(shown[name], rows):
            assert s["history"] == 25 and f"episode {r['episode_index']} frame {r['frame_index']}" in s["text"]
            # 25 frames 0.1 s apart (spec_text): frames before the episode start are padding
            spacing = 1 if name == "arm" else 0.5  # frames per step at 10 and 5 fps
            assert s["pads"] == sum(1 for j in range(25) if r["frame_index"] - int((24 - j) * spacing + 0.5) < 0)
            assert s["nocam"] == (1 if name == "duo" else 0)  # duo has no secondary camera
            assert f"reach {r['episode_index']}" in s["text"] or f"grasp {r['episode_index']}" in s["text"]


def test_a_screenshot_of_the_page_is_not_blank(page_and_report):
    _, _, _, shot, _ = page_and_report
    img = cv2.imdecode(np.frombuffer(shot, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape[:2] == (1000, 1400)
    ink = (img < 200).any(axis=2).mean()
    colours = len(np.unique(img.reshape(-1, 3) // 32, axis=0))
    assert ink > 0.03 and colours >= 8  # text, tables and the two bar colours, not an empty page
