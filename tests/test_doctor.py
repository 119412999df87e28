"""`lola-data doctor`: every check finds the defect planted for it (lola_data/doctor/planted.py)
and nothing on clean episodes; thresholds and severities come from a rules file; the frame-filter
file it writes is used by a spec as it is, and `mix` removes exactly those anchors."""

from __future__ import annotations

import json

import pytest
import yaml

from lola_data.cache import build_store_cache
from lola_data.cli import main
from lola_data.doctor import RULES, load_rules, run_doctor
from lola_data.doctor.planted import CLASSES, mixed, plant
from lola_data.doctor.report import write_filters
from lola_data.errors import SpecError
from lola_data.mixture.spec import load_spec

CLEAN = 8  # episodes 0..7 of the mixed dataset carry no defect
LENGTH = 40
FPS = 10


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("doctor") / "store"
    where = mixed(root, "mixed", list(CLASSES), clean=CLEAN, length=LENGTH, fps=FPS)
    plant(root, "clean", None, episodes=3, length=LENGTH, fps=FPS, vcodec="libx264")
    build_store_cache(root, progress=False)
    return root, where


@pytest.fixture(scope="module")
def report(store):
    root, _ = store
    return run_doctor(root, load_rules(None))


def _flagged(report, dataset: str, check: str) -> set[int]:
    rep = next(d for d in report["datasets"] if d.name == dataset)
    return {f.episode for f in rep.findings if f.check == check}


@pytest.mark.parametrize("rule", RULES, ids=[r.id for r in RULES])
def test_each_check_flags_the_episode_planted_for_it(store, report, rule):
    _, where = store
    planted = set(where[rule.klass])
    assert planted <= _flagged(report, "mixed", rule.id), rule.text()


def test_no_check_flags_a_clean_episode(report):
    rep = next(d for d in report["datasets"] if d.name == "mixed")
    assert [f for f in rep.findings if f.episode < CLEAN] == []
    assert next(d for d in report["datasets"] if d.name == "clean").findings == []


def test_findings_name_the_frames_they_concern(store, report):
    _, where = store
    rep = next(d for d in report["datasets"] if d.name == "mixed")
    (e,) = where["gripper_range"]
    f = next(f for f in rep.findings if f.check == "gripper_range" and f.episode == e)
    assert f.frames == ((LENGTH // 2, LENGTH // 2 + 3),) and f.severity == "error"  # planted: 3 frames from mid
    (e,) = where["short_episode"]
    assert next(f for f in rep.findings if f.check == "short_episode" and f.episode == e).frames is None


def test_checks_that_cannot_apply_say_why(report):
    rep = next(d for d in report["datasets"] if d.name == "mixed")
    assert rep.not_applicable == {}  # the planted arm has every kind of dim, camera and source task id
    assert "no source task id" not in json.dumps(rep.to_json())


def test_a_rules_file_sets_thresholds_and_severities(store, tmp_path):
    root, where = store
    rules = tmp_path / "rules.yaml"
    rules.write_text(yaml.safe_dump({"checks": {"frozen_action": {"min_fraction": 0.9}, "short_episode":
                                                {"severity": "info"}},
                                     "datasets": {"mixed": {"camera_frozen": {"enabled": False}}}}))
    book = load_rules(rules)
    r = run_doctor(root, book, datasets=["mixed"])
    rep = r["datasets"][0]
    assert not {f for f in rep.findings if f.check == "frozen_action"}  # a third of the episode < 0.9
    (e,) = where["short_episode"]
    assert {f.severity for f in rep.findings if f.check == "short_episode" and f.episode == e} == {"info"}
    assert rep.not_applicable["camera_frozen"] == "disabled by the rules file"
    for bad, field in (({"checks": {"frozen_acton": {}}}, "checks.frozen_acton"),
                       ({"checks": {"frozen_action": {"min_frames": "many"}}}, "checks.frozen_action.min_frames"),
                       ({"checks": {"frozen_action": {"severity": "fatal"}}}, "frozen_action.severity")):
        rules.write_text(yaml.safe_dump(bad))
        with pytest.raises(SpecError, match=field.replace(".", r"\.")):
            load_rules(rules)


def test_the_spec_sets_the_history_and_horizon_the_lola_checks_use(store, tmp_path):
    root, where = store
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump({"name": "s", "sample": {"views": ["primary"], "history": {
        "frames": 4, "spacing": {"frames": 1}}, "action_horizon": 4}, "datasets": [{"name": "mixed", "weight": 1}]}))
    r = run_doctor(root, load_rules(None), datasets=["mixed"], spec=load_spec(spec))
    rep = r["datasets"][0]
    # a 4-frame history and 4-step chunk fit the 20- and 12-frame episodes; only the 8-frame one is tight
    assert not {f.episode for f in rep.findings if f.check == "history_clamped"} & set(where["history_clamped"])
    assert not {f.episode for f in rep.findings if f.check == "horizon_past_end"} & set(where["horizon_past_end"])
    assert rep.window == "the spec's"


def test_a_spec_uses_the_filter_file_as_it_is_and_mix_removes_exactly_its_frames(store, tmp_path, capsys):
    root, where = store
    rules = tmp_path / "only.yaml"  # two checks whose frames are known from the planting alone
    rules.write_text(yaml.safe_dump({"checks": {r.id: {"enabled": r.id in ("short_episode", "gripper_range")}
                                                for r in RULES}}))
    assert main(["doctor", str(root), "--rules", str(rules), "--out", str(tmp_path / "doctor")]) == 0
    out = capsys.readouterr().out
    assert "gripper_range" in out and "report:" in out
    # under 15 frames by the planting: the 8-frame short episode and the 12-frame horizon one
    (short,), (horizon,), (grip,) = where["short_episode"], where["horizon_past_end"], where["gripper_range"]
    lines = [ln.split("#")[0].strip() for ln in (tmp_path / "doctor" / "mixed.txt").read_text().splitlines()]
    assert [ln for ln in lines if ln] == ([f"{grip},{k}" for k in range(LENGTH // 2, LENGTH // 2 + 3)]
                                          + [str(short), str(horizon)])
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump({"name": "s", "batch_size": 8, "sample": {
        "views": ["primary", "wrist"], "history": {"frames": 2, "spacing": {"frames": 1}}, "action_horizon": 4,
        "state_width": 8, "action_width": 8},
        "datasets": [{"name": "mixed", "weight": 3, "filters": [{"type": "list", "file": "doctor/mixed.txt"}]},
                     {"name": "clean", "weight": 1}]}))
    report = tmp_path / "mix.json"
    assert main(["mix", "--spec", str(spec), "--store", str(root), "--samples", "64", "--index-only",
                 "--report", str(report), "--dump-index", str(tmp_path / "index.parquet")]) == 0
    r = json.loads(report.read_text())
    removed = r["filters"]["mixed"]["removed"]
    assert [x["frames"] for x in removed] == [8 + 12 + 3]  # two short episodes, 3 out-of-range frames
    assert "frame filters" in capsys.readouterr().out
    import pyarrow.parquet as pq

    index = pq.read_table(tmp_path / "index.parquet").to_pylist()
    mine = {(x["episode_index"], x["frame_index"]) for x in index if x["dataset"] == "mixed"}
    assert not {(short, k) for k in range(8)} & mine and not {(horizon, k) for k in range(12)} & mine
    assert not {(grip, k) for k in range(LENGTH // 2, LENGTH // 2 + 3)} & mine
    counts = {d["name"]: d["count"] for d in r["datasets"]}
    assert counts == {"mixed": 48, "clean": 16}  # quotas exact over what remains: 3:1 of 64


def test_filter_file_severity_threshold(store, report, tmp_path):
    paths = write_filters(report, tmp_path / "errors", "error")
    text = paths["mixed"].read_text()
    rep = next(d for d in report["datasets"] if d.name == "mixed")
    worst = {f.episode for f in rep.findings if f.severity == "error"}
    named = {int(ln.split("#")[0].split(",")[0]) for ln in text.splitlines() if ln.split("#")[0].strip()}
    assert named == worst and worst  # warnings stay in the report, out of the file


def test_cli_fail_on_is_one_line_and_exit_1(store, tmp_path, capsys):
    root, _ = store
    assert main(["doctor", str(root), "--datasets", "mixed", "--out", str(tmp_path / "d"), "--fail-on", "error"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "finding(s) at error or worse" in err[0]
    assert main(["doctor", str(root), "--datasets", "nope", "--out", str(tmp_path / "d")]) != 0
    assert "no dataset 'nope'" in capsys.readouterr().err


def test_docs_list_every_check_with_its_severity():
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "doctor.md").read_text()
    for r in RULES:
        assert f"| `{r.id}` | {r.klass} | {r.severity} |" in text, r.id


def test_a_camera_with_only_jpeg_renditions_is_checked_on_them(tmp_path):
    from lola_data.cache import CacheOptions

    p = plant(tmp_path, "frozen", "camera_frozen", episodes=4, length=LENGTH, fps=FPS, vcodec="libx264")
    build_store_cache(tmp_path, options=CacheOptions(history_cameras=("primary",)), progress=False)
    rep = run_doctor(tmp_path, load_rules(None))["datasets"][0]
    found = [f for f in rep.findings if f.check == "camera_frozen"]
    assert {f.episode for f in found} == set(p.planted)  # the wrist camera, measured on its 224 JPEG rendition
    assert all("wrist" in f.message and "224 px before JPEG" in f.message for f in found)


def test_camera_statistics_are_those_of_the_stored_rendition_and_refused_when_damaged(tmp_path):
    import numpy as np
    from cache_damage import invert

    from lola_data.cache import layout
    from lola_data.errors import StoreError

    plant(tmp_path, "clean", None, episodes=2, length=LENGTH, fps=FPS, vcodec="libx264")
    build_store_cache(tmp_path, progress=False)
    cache = layout.cache_dir(tmp_path / "clean")
    stats = np.load(cache / "primary.stats.npy")
    # the definitions in docs/doctor.md, on the stored 112 px history rendition: green plane, 28 x 28 grid
    green = np.load(layout.raw_path(cache, "primary", 112))[:, 1, ::4, ::4].astype(np.float64) / 255
    diff = np.abs(green[1:] - green[:-1]).mean(axis=(1, 2))
    diff[LENGTH - 1] = 0  # episode 1's first frame has no frame before in its episode
    assert np.allclose(stats[:, 0], green.mean(axis=(1, 2)), rtol=0, atol=1e-12)
    assert np.allclose(stats[:, 1], green.std(axis=(1, 2)), rtol=0, atol=1e-12)
    assert np.allclose(stats[:, 2], np.r_[0, diff], rtol=0, atol=1e-12)

    head = np.load(cache / "primary.stats.npy", mmap_mode="r").offset
    invert(cache / "primary.stats.npy", head + LENGTH * 24 + 8)  # inside episode 1's rows
    with pytest.raises(StoreError, match=r"primary\.stats\.npy: the row range of episode 1 is damaged"):
        run_doctor(tmp_path, load_rules(None))
    assert build_store_cache(tmp_path, progress=False, verify=True)["clean"]["repaired"] == [1]
    assert np.array_equal(np.load(cache / "primary.stats.npy"), stats)
