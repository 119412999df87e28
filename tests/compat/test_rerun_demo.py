"""Every dataset `lola-data demo` writes opens in Rerun's own LeRobot loader: one recording per
episode, one video entity per camera `inspect` lists, the state and the action, with as many
frames per episode as the store's episode table and in total as `inspect` prints; and the demo's
`reports/stream.rrd` reads back with Rerun's reader with one row per recorded sample and opens
in Rerun's web viewer, drawn by headless Chromium; its `reports/mix.html` renders in headless
Chromium (the README's screenshots of both are taken here)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest

from browser_helpers import offsite, render
from rerun_helpers import entity_rows, recordings, rr, static_values, values
from rerun_web import LOCAL, REFUSED, render_rrd

from lola_data.cli import main
from lola_data.demo import VIEW_SAMPLES, run

rrb = rr.blueprint


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    run(out)
    return out


def _inspect_rows(store, capsys) -> dict[str, dict]:
    """name -> {episodes, frames, cameras} as `lola-data inspect` prints them."""
    capsys.readouterr()
    assert main(["inspect", str(store)]) == 0
    rows = {}
    for line in capsys.readouterr().out.splitlines()[3:-1]:
        name, episodes, frames, _, rest = line.split(maxsplit=4)
        # "primary 128x96, wrist 128x96   40   36   4  15.0 MiB": each camera's name leads its part
        rows[name] = {"episodes": int(episodes), "frames": int(frames),
                      "cameras": [part.split()[0] for part in rest.split(", ")]}
    return rows


def test_rerun_lerobot_loader_opens_every_demo_dataset_frame_for_frame(demo, tmp_path, capsys):
    store = demo / "store"
    table = _inspect_rows(store, capsys)
    assert len(table) >= 10
    for name, row in table.items():
        out = tmp_path / f"{name}.rrd"
        rec = rr.RecordingStream("lerobot-loader-check", recording_id="caller")
        rec.save(out)
        rec.log_file_from_path(store / name)
        rec.flush()
        rec.disconnect()
        lengths = pq.read_table(store / name / "meta" / "episodes", columns=["episode_index", "length"]).to_pylist()
        assert sorted(recordings(out)) == sorted(["caller"] + [f"episode_{r['episode_index']}" for r in lengths]), name
        assert len(lengths) == row["episodes"] and sum(r["length"] for r in lengths) == row["frames"], name
        for r in lengths:
            episode = f"episode_{r['episode_index']}"
            videos = entity_rows(out, "VideoStream:sample", recording=episode)
            assert dict(videos) == {f"/observation.images.{c}": r["length"] for c in row["cameras"]}, (name, episode)
            scalars = entity_rows(out, "Scalars:scalars", recording=episode)
            assert scalars["/observation.state"] == scalars["/action"] == r["length"], (name, episode)


def test_the_demo_stream_recording_reads_back_with_one_row_per_sample(demo):
    path = demo / "reports" / "stream.rrd"
    assert recordings(path) == ["stream demo seed 0"]
    images = entity_rows(path, "Image:buffer")
    assert dict(images) == {p: VIEW_SAMPLES for p in ("/slots/primary", "/slots/secondary", "/slots/wrist",
                                                      "/history/strip")}
    assert entity_rows(path, "TextDocument:text")["/sample"] == VIEW_SAMPLES


# The README's picture of stream.rrd: the demo's three view slots side by side, the history strip,
# then the action chunk, the history offsets and the sample's text, the side panels folded away
LAYOUT = rrb.Blueprint(
    rrb.Vertical(
        rrb.Horizontal(*[rrb.Spatial2DView(origin=f"slots/{s}", name=f"slots/{s}") for s in ("primary", "secondary", "wrist")]),
        rrb.Spatial2DView(origin="history/strip", name="history/strip (oldest first)"),
        rrb.Horizontal(rrb.TensorView(origin="actions/normalized", name="actions/normalized"),
                       rrb.TimeSeriesView(origin="history/dt", name="history/dt (s)"),
                       rrb.TextDocumentView(origin="sample", name="sample")),
        row_shares=[3, 1, 2]),
    rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"), rrb.TimePanel(state="collapsed"))


def _match(shot: np.ndarray, picture: np.ndarray, scales=np.arange(1.0, 2.51, 0.05)) -> tuple[float, float]:
    """The best normalized correlation of `picture`, scaled as the viewer may have scaled it, anywhere in `shot`; and that scale."""
    best = (-1.0, 1.0)
    for s in scales:
        t = cv2.resize(picture, None, fx=s, fy=s, interpolation=cv2.INTER_LINEAR)
        if t.shape[0] > shot.shape[0] or t.shape[1] > shot.shape[1]:
            break
        best = max(best, (cv2.minMaxLoc(cv2.matchTemplate(shot, t, cv2.TM_CCOEFF_NORMED))[1], float(s)))
    return best


# WebGL on SwiftShader needs minutes of both cores to draw a frame, and on a loaded machine no frame
# came at all: the viewer test runs where the README's screenshots are taken, not in every CI run
@pytest.mark.skipif(not os.environ.get("LOLA_DATA_SCREENSHOTS"),
                    reason="Rerun's web viewer under SwiftShader: set LOLA_DATA_SCREENSHOTS=docs/img to run it")
def test_the_rerun_web_viewer_shows_the_demo_stream_at_its_last_sample(demo, tmp_path):
    """Rerun's own viewer (its web build, WebGL on the CPU) opens reports/stream.rrd and draws the
    primary slot of the sample under its time cursor (the last one) as the file holds it."""
    path = demo / "reports" / "stream.rrd"
    LAYOUT.save("lola-data", tmp_path / "layout.rbl")
    seen = render_rrd(path, tmp_path / "layout.rbl", keep_as="stream-rrd.png")
    assert [c for c in seen["console"] if c.startswith("pageerror")] == []
    assert {u.split("/")[2] for u in seen["requests"] if not u.startswith(LOCAL)} <= REFUSED
    shot = cv2.cvtColor(seen["pixels"], cv2.COLOR_BGR2RGB)
    fmt = static_values(path, "/slots/primary", "Image:format")[0]
    primary = {g: np.array(v[0], np.uint8).reshape(fmt["height"], fmt["width"], 3)
               for g, v in values(path, "/slots/primary", "Image:buffer", "sample").items()}
    last = max(primary)
    score, scale = _match(shot, primary[last])
    assert score > 0.99, score
    others = [g for g in primary if not np.array_equal(primary[g], primary[last])]
    assert others and all(_match(shot, primary[g], [scale])[0] < score for g in others)


def test_the_demo_browser_report_renders_offline_with_every_dataset(demo):
    seen = render(demo / "reports" / "mix.html", "() => Array.from(document.querySelectorAll("
                  "'section.dataset')).map(s => s.dataset.dataset)", viewport=(1400, 1500), keep_as="mix-html.png")
    assert seen["console"] == [] and seen["images_ok"] == "true" and offsite(seen["requests"]) == []
    report = json.loads((demo / "reports" / "mix.json").read_text())
    assert seen["dom"] == [d["name"] for d in report["datasets"] if d["count"]]
