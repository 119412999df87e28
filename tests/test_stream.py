"""LoLA samples from real stores (written by our writer, cached, read back): every image's
identity is checked from its pixels, every number against the source episode."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lola_data.errors import LolaDataError
from lola_data.mixture.schedule import Rows
from lola_data.stream import StreamPlan, make_dataloader
from stream_helpers import CAMERA_IDS, decode, indexed_episode, spec_text, two_dataset_store

ARM = [30, 5, 12, 20]
DUO = [8, 25]
CAMS = {"arm": ("primary", "secondary", "wrist"), "duo": ("primary", "wrist")}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return two_dataset_store(tmp_path_factory.mktemp("stream"))


@pytest.fixture(scope="module")
def spec(store):
    p = store.parent / "spec.yaml"
    p.write_text(spec_text([{"name": "arm", "weight": 2}, {"name": "duo", "weight": 1, "history_spacing_s": 0.4}]))
    return p


def _every_anchor(plan: StreamPlan, k: int) -> dict:
    eps = plan.assembler.sources[k].episodes
    e = np.concatenate([np.full(n, i) for i, n in enumerate(eps[:, 1])])
    f = np.concatenate([np.arange(n) for n in eps[:, 1]])
    return plan.assembler.batch(Rows(np.arange(len(e)), np.full(len(e), k), e, f))


@pytest.mark.parametrize("k,name", [(0, "arm"), (1, "duo")])
def test_history_and_current_views_are_the_right_frames_with_masks_at_episode_starts(store, spec, k, name):
    plan = StreamPlan(store, spec)
    b = _every_anchor(plan, k)
    fps = {"arm": 10, "duo": 5}[name]
    # 0.1 s at 10 fps is every frame; 0.4 s at 5 fps is every second frame (written out, not computed)
    back = np.array({"arm": list(range(24, -1, -1)), "duo": list(range(48, -1, -2))}[name])
    for i in range(len(b["instruction"])):
        e, t = int(b["episode_index"][i]), int(b["frame_index"][i])
        want = t - back
        assert b["history_mask"][i].tolist() == (want >= 0).tolist()
        got = [decode(img) for img in b["history"][i].numpy()]
        assert got == [(max(w, 0), e, CAMERA_IDS["primary"]) for w in want], (e, t)
        assert np.allclose(b["history_dt"][i].numpy(), -back / fps)
        for v, slot in enumerate(("primary", "secondary", "wrist")):
            present = slot in CAMS[name]
            assert bool(b["image_mask"][i, v]) == present
            if present:
                assert decode(b["images"][i, v].numpy()) == (t, e, CAMERA_IDS[slot])
            else:
                assert not b["images"][i, v].any()


def test_short_episode_history_is_clamped_to_its_first_frame(store, spec):
    b = _every_anchor(StreamPlan(store, spec), 0)
    sel = np.nonzero(b["episode_index"].numpy() == 1)[0]  # the 5-frame episode, shorter than the window
    for i in sel:
        t = int(b["frame_index"][i])
        assert int(b["history_mask"][i].sum()) == t + 1
        assert {decode(img)[0] for img in b["history"][i, :25 - t - 1].numpy()} <= {0}


def test_state_actions_masks_and_instruction_match_the_source(store, spec):
    plan = StreamPlan(store, spec)
    stats = json.loads((store / "arm" / "meta" / "stats.json").read_text())
    mean = {"s": np.array(stats["observation.state"]["mean"]), "a": np.array(stats["action"]["mean"])}
    std = {"s": np.array(stats["observation.state"]["std"]), "a": np.array(stats["action"]["std"])}
    b = _every_anchor(plan, 0)
    for i in range(len(b["instruction"])):
        e, t = int(b["episode_index"][i]), int(b["frame_index"][i])
        cols, tasks = indexed_episode(CAMS["arm"], e, ARM[e])
        assert b["instruction"][i] == tasks[t]
        assert b["state_mask"][i].tolist() == [True] * 3 + [False] * 3
        # mean_std from the store's own stats.json, written out here rather than through the normalizer
        assert np.allclose(b["state"][i, :3].numpy(), (cols["observation.state"][t] - mean["s"]) / std["s"], atol=1e-4)
        assert not b["state"][i, 3:].any()
        n = min(8, ARM[e] - t)
        mask = b["action_mask"][i].numpy()
        assert mask[:n, :2].all() and not mask[n:].any() and not mask[:, 2:].any()
        want = (cols["action"][t:t + n] - mean["a"]) / std["a"]
        assert np.allclose(b["actions"][i, :n, :2].numpy(), want, atol=1e-4)
        assert not b["actions"][i, n:].any()


def _collect(loader) -> dict:
    out = {k: [] for k in ("global_index", "dataset_index", "episode_index", "frame_index")}
    pix = []
    for batch in loader:
        for k in out:
            out[k].append(batch[k].numpy())
        pix.append(batch["history"][:, -1, 0, 0, 0].numpy())
    return {k: np.concatenate(v) for k, v in out.items()} | {"pixels": np.concatenate(pix)}


@pytest.mark.filterwarnings("ignore:This DataLoader will create")
def test_ranks_by_workers_layouts_give_the_single_process_sequence(store, spec):
    steps = 5
    single = _collect(make_dataloader(store, spec, 12, rank=0, world_size=1, steps=steps))
    for world, workers in [(2, 1), (2, 2), (4, 3)]:
        per_rank = [_collect(make_dataloader(store, spec, 12, rank=r, world_size=world, num_workers=workers,
                                             steps=steps)) for r in range(world)]
        per = 12 // world
        for key, want in single.items():
            got = np.stack([p[key].reshape(steps, per) for p in per_rank], 1).reshape(-1)
            assert (got == want).all(), (world, workers, key)


def test_resume_from_state_dict_equals_the_uninterrupted_suffix(store, spec):
    full = _collect(make_dataloader(store, spec, 12, rank=0, world_size=1, steps=9))
    first = make_dataloader(store, spec, 12, rank=0, world_size=1, num_workers=2, steps=9)
    it = iter(first)
    for _ in range(4):
        next(it)
    state = first.state_dict()
    assert state["step"] == 4
    resumed = make_dataloader(store, spec, 12, rank=0, world_size=1, num_workers=1, steps=9)
    resumed.load_state_dict(state)
    tail = _collect(resumed)
    for key in full:
        assert (tail[key] == full[key][4 * 12:]).all(), key


def test_state_from_another_stream_is_refused(store, spec):
    state = make_dataloader(store, spec, 12, rank=0, world_size=1).state_dict()
    other = make_dataloader(store, spec, 12, rank=0, world_size=1, seed=99)
    with pytest.raises(LolaDataError, match="seed"):
        other.load_state_dict(state)


def test_realized_counts_follow_the_weights_per_batch(store, spec):
    rows = [StreamPlan(store, spec, 12).schedule.rows(s) for s in range(50)]
    counts = np.array([np.bincount(r.dataset, minlength=2) for r in rows])
    assert (counts == [8, 4]).all()  # 2:1 of 12, exactly, every batch


def test_size_scaled_weighting_multiplies_weights_by_dataset_frames(store, tmp_path):
    from fractions import Fraction

    p = tmp_path / "scaled.yaml"
    p.write_text(spec_text([{"name": "arm", "weight": 1}, {"name": "duo", "weight": 3}]).replace(
        "name: test", "name: test\nweighting: size_scaled"))
    plan = StreamPlan(store, p, 12)
    frames = {"arm": sum(ARM), "duo": sum(DUO)}
    total = 1 * frames["arm"] + 3 * frames["duo"]
    assert [m.target for m in plan.mixture.present] == [Fraction(frames["arm"], total), Fraction(3 * frames["duo"], total)]
    counts = np.bincount(np.concatenate([plan.schedule.rows(s).dataset for s in range(100)]), minlength=2)
    assert abs(counts[0] - 1200 * frames["arm"] / total) <= 1.5
