"""Frame filters in the mixture spec: planted idle and no-op frames are exactly the ones removed,
quotas stay exact over the kept anchors, and the mix report says what each filter removed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from lola_data.cache import build_store_cache
from lola_data.cli import main
from lola_data.errors import SpecError
from lola_data.mixture.spec import load_spec
from lola_data.store import DatasetSchema, DatasetWriter, episode_key
from lola_data.stream.loader import StreamPlan
from stream_helpers import indexed_episode, indexed_features

LENGTHS = [30, 24, 28]
IDLE = {0: (8, 20)}  # episode -> [start, stop) where state and action hold still
NOOPS = {1: (3, 4, 11)}  # episode -> steps whose action is a no-op
WINDOW = 5


def _planted(e: int, n: int) -> tuple[dict, list[str]]:
    cols, tasks = indexed_episode(("primary",), e, n)
    rng = np.random.default_rng(e)
    cols["observation.state"] = np.cumsum(rng.uniform(0.5, 1.0, (n, 3)), 0).astype(np.float32)
    cols["action"] = np.stack([rng.uniform(0.5, 1.0, n), np.ones(n)], 1).astype(np.float32)  # dim 1: gripper
    if e in IDLE:
        a, b = IDLE[e]
        cols["observation.state"][a:b] = cols["observation.state"][a]
        cols["action"][a:b] = cols["action"][a]
    for t in NOOPS.get(e, ()):
        cols["action"][t, 0] = 0
    return cols, tasks


def expected_removed() -> tuple[set, set]:
    """(idle, no-op) global rows by the documented rules: idle anchors t with [t, t + WINDOW) inside the
    still segment; no-ops where the movement dim is 0 and the gripper (constant) is unchanged."""
    starts = np.concatenate([[0], np.cumsum(LENGTHS)[:-1]])
    idle = {int(starts[e]) + t for e, (a, b) in IDLE.items() for t in range(a, b - WINDOW + 1)}
    noop = {int(starts[e]) + t for e, ts in NOOPS.items() for t in ts}
    return idle, noop


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("filters") / "store"
    for name in ("franka_set", "other_set"):
        schema = DatasetSchema(fps=10, features=indexed_features(("primary",)), robot_type="indexed")
        with DatasetWriter(root, name, schema) as w:
            for e, n in enumerate(LENGTHS):
                w.add_episode(episode_key(e), *_planted(e, n))
    build_store_cache(root, progress=False)
    return root


def _spec(tmp_path, franka_filters: list, top: list | None = None, batch: int = 10):
    doc = {"name": "filtered", "seed": 5, "batch_size": batch,
           "sample": {"views": ["primary"], "history": {"frames": 2, "spacing": {"frames": 1}}, "action_horizon": 4,
                      "state_width": 4, "action_width": 4},
           "datasets": [{"name": "franka_set", "weight": 3, "filters": franka_filters},
                        {"name": "other_set", "weight": 1}]}
    if top is not None:
        doc["filters"] = top
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


IDLE_F = {"type": "idle", "key": "state", "threshold": 1e-3, "window": WINDOW}
NOOP_F = {"type": "noop", "threshold": 1e-4}


def test_filters_remove_exactly_the_planted_frames(store, tmp_path):
    plan = StreamPlan(store, _spec(tmp_path, [IDLE_F, NOOP_F]))
    franka, other = plan.filtering
    idle, noop = expected_removed()
    total = sum(LENGTHS)
    assert other is None
    assert set(range(total)) - set(franka.kept.tolist()) == idle | noop
    assert [n for _, n in franka.removed] == [len(idle), len(noop)]


def test_quotas_exact_over_the_kept_anchors(store, tmp_path):
    plan = StreamPlan(store, _spec(tmp_path, [IDLE_F, NOOP_F]))
    kept = set(plan.filtering[0].kept.tolist())
    starts = np.concatenate([[0], np.cumsum(LENGTHS)[:-1]])
    counts, seen = np.zeros(2, int), set()
    for step in range(20):
        rows = plan.schedule.rows(step)
        counts += np.bincount(rows.dataset, minlength=2)
        assert np.abs(counts - (step + 1) * 10 * np.array([0.75, 0.25])).max() <= 1
        mine = rows.dataset == 0
        got = {int(starts[e]) + int(f) for e, f in zip(rows.episode[mine], rows.frame[mine])}
        assert got <= kept  # never an anchor a filter removed
        seen |= got
    assert counts[0] == 150 and seen == kept  # one pass over the kept anchors visits every one of them


def test_global_filters_and_list_files(store, tmp_path):
    lst = tmp_path / "bad.txt"
    lst.write_text("# drop episode 2 and one frame of episode 0\n2\n0,1\n")
    plan = StreamPlan(store, _spec(tmp_path, [{"type": "list", "file": "bad.txt"}], top=[NOOP_F]))
    franka, other = plan.filtering
    assert [n for _, n in other.removed] == [len(NOOPS[1])]  # the global filter applies to every dataset
    assert [n for _, n in franka.removed] == [len(NOOPS[1]), LENGTHS[2] + 1]
    keep = tmp_path / "keep.txt"
    keep.write_text("1\n")
    plan = StreamPlan(store, _spec(tmp_path, [{"type": "list", "file": str(keep), "action": "keep"}]))
    assert plan.filtering[0].kept.tolist() == list(range(LENGTHS[0], LENGTHS[0] + LENGTHS[1]))


def test_mix_report_shows_what_each_filter_removed(store, tmp_path, capsys):
    report = tmp_path / "r.json"
    assert main(["mix", "--spec", str(_spec(tmp_path, [IDLE_F, NOOP_F])), "--store", str(store), "--samples", "40",
                 "--report", str(report)]) == 0
    out = capsys.readouterr().out
    idle, noop = expected_removed()
    r = json.loads(report.read_text())
    f = r["filters"]["franka_set"]
    assert f["anchors"] == sum(LENGTHS) and f["kept"] == sum(LENGTHS) - len(idle) - len(noop)
    assert [x["frames"] for x in f["removed"]] == [len(idle), len(noop)]
    assert next(x for x in r["fill"] if x["dataset"] == "franka_set")["filtered"] == f
    assert "frame filters" in out and f"idle(state range < 0.001 over {WINDOW} frames): {len(idle)}" in out


def test_bad_filters_are_spec_errors(store, tmp_path):
    with pytest.raises(SpecError, match=r"spec.yaml:\d+: datasets\[0\].filters\[0\].type: must be one of"):
        load_spec(_spec(tmp_path, [{"type": "still"}]))
    with pytest.raises(SpecError, match="window: required field is missing"):
        load_spec(_spec(tmp_path, [{"type": "idle", "threshold": 0.1}]))
    (tmp_path / "l.txt").write_text("0,99\n")
    with pytest.raises(SpecError, match=r"l.txt:1: episode 0 has 30 frames, no frame 99"):
        StreamPlan(store, _spec(tmp_path, [{"type": "list", "file": "l.txt"}]))
    with pytest.raises(SpecError, match=r"datasets\[0\].filters\[0\].file: .*nothing.txt does not exist"):
        load_spec(_spec(tmp_path, [{"type": "list", "file": "nothing.txt"}]))
    with pytest.raises(SpecError, match=r"gripper_dim 5 is outside the 2-d action of dataset 'franka_set'"):
        StreamPlan(store, _spec(tmp_path, [{"type": "noop", "gripper_dim": 5}]))
    with pytest.raises(SpecError, match="remove every one of dataset 'franka_set'"):
        StreamPlan(store, _spec(tmp_path, [{"type": "idle", "threshold": 1e9, "window": 2}]))


def test_a_spec_without_filters_keeps_its_fingerprint(tmp_path):
    # pinned from before filters existed: checkpoints of unfiltered specs still resume
    assert load_spec(Path(__file__).parents[1] / "mixtures" / "pretrain.yaml").fingerprint == "1a6aea60d4459cd7"
    plain = load_spec(_spec(tmp_path, []))
    assert plain.datasets[0].filters == ()
    assert load_spec(_spec(tmp_path, [NOOP_F])).fingerprint != plain.fingerprint
    lst = tmp_path / "l.txt"
    lst.write_text("1\n")
    before = load_spec(_spec(tmp_path, [{"type": "list", "file": "l.txt"}]))
    lst.write_text("2\n")
    after = load_spec(_spec(tmp_path, [{"type": "list", "file": "l.txt"}]))
    assert before.fingerprint != after.fingerprint  # a resumed run sees that the list changed
