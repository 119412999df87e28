"""Every dataset `lola-data demo` writes opens in Rerun's own LeRobot loader: one recording per
episode, one video entity per camera `inspect` lists, the state and the action, with as many
frames per episode as the store's episode table and in total as `inspect` prints; and the demo's
`reports/stream.rrd` reads back with Rerun's reader with one row per recorded sample; its
`reports/mix.html` renders in headless Chromium (the README's screenshot is taken here)."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

from browser_helpers import offsite, render
from rerun_helpers import entity_rows, recordings, rr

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


def test_the_demo_browser_report_renders_offline_with_every_dataset(demo):
    seen = render(demo / "reports" / "mix.html", "() => Array.from(document.querySelectorAll("
                  "'section.dataset')).map(s => s.dataset.dataset)", keep_as="mix-html.png")
    assert seen["console"] == [] and seen["images_ok"] == "true" and offsite(seen["requests"]) == []
    report = json.loads((demo / "reports" / "mix.json").read_text())
    assert seen["dom"] == [d["name"] for d in report["datasets"] if d["count"]]
