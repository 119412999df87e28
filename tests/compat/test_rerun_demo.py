"""Every dataset `lola-data demo` writes opens in Rerun's own LeRobot loader: one recording per
episode, one video entity per camera `inspect` lists, the state and the action, with as many
frames per episode as the store's episode table and in total as `inspect` prints; and the demo's
`reports/stream.rrd` reads back with Rerun's reader with one row per recorded sample; its
`reports/mix.html` renders in headless Chromium (the README's screenshot is taken here)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest

from browser_helpers import SCREENSHOTS, offsite, render
from rerun_helpers import entity_rows, recordings, rr, static_values, values

from lola_data.cli import main
from lola_data.demo import VIEW_SAMPLES, run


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
    sheet = _sheet(path, samples=(0, 1, 2))
    assert sheet.std() > 10  # pictures, not blank tiles
    if SCREENSHOTS:  # the README's picture of stream.rrd: its pixels as Rerun's reader returns them
        cv2.imwrite(str(Path(SCREENSHOTS, "stream-rrd.png")), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))


def _image(path, entity: str, sample: int) -> np.ndarray:
    fmt = static_values(path, entity, "Image:format")[0]
    buffer = values(path, entity, "Image:buffer", "sample")[sample][0]
    return np.array(buffer, np.uint8).reshape(fmt["height"], fmt["width"], 3)


def _sheet(path, samples) -> np.ndarray:
    """Per sample: its text line, the three view slots, then the history strip in two rows, all
    decoded from the .rrd by Rerun's reader (not a screenshot of the Rerun viewer, which needs a
    GPU or a display this machine lacks)."""
    texts = values(path, "/sample", "TextDocument:text", "sample")
    rows = []
    for g in samples:
        views = np.concatenate([_image(path, f"/slots/{s}", g) for s in ("primary", "secondary", "wrist")], axis=1)
        strip = _image(path, "/history/strip", g)
        half = 13 * strip.shape[0]
        hist = [strip[:, :half], np.pad(strip[:, half:], ((0, 0), (0, 2 * half - strip.shape[1]), (0, 0)),
                                        constant_values=255)]
        width = max(views.shape[1], half)
        band = np.full((22, width, 3), 255, np.uint8)
        line = texts[g][0].replace("**", "").replace("\n\n", "  |  ")
        cv2.putText(band, f"slots primary / secondary / wrist, then history/strip (25 frames, oldest first): {line}",
                    (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1, cv2.LINE_AA)
        parts = [band, views, *hist]
        rows += [np.pad(p, ((0, 0), (0, width - p.shape[1]), (0, 0)), constant_values=255) for p in parts]
        rows.append(np.full((10, width, 3), 255, np.uint8))
    title = np.full((26, rows[0].shape[1], 3), 255, np.uint8)
    cv2.putText(title, "reports/stream.rrd read back with rerun.chunk.RrdReader (not the Rerun viewer)", (4, 18),
                cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 160), 1, cv2.LINE_AA)
    return np.concatenate([title, *rows], axis=0)


def test_the_demo_browser_report_renders_offline_with_every_dataset(demo):
    seen = render(demo / "reports" / "mix.html", "() => Array.from(document.querySelectorAll("
                  "'section.dataset')).map(s => s.dataset.dataset)", viewport=(1400, 1500), keep_as="mix-html.png")
    assert seen["console"] == [] and seen["images_ok"] == "true" and offsite(seen["requests"]) == []
    report = json.loads((demo / "reports" / "mix.json").read_text())
    assert seen["dom"] == [d["name"] for d in report["datasets"] if d["count"]]
