"""The mix preview explains itself: labelled view slots, grey "no camera" tiles where a dataset
lacks a slot's camera, hatched "pad" frames in the history strip before the episode start."""

from __future__ import annotations

import numpy as np
import pytest

from lola_data.mixture.schedule import Rows
from lola_data.stream.loader import StreamPlan
from lola_data.stream.preview import _GAP, _LABEL, _PAD_INK, _THUMB, _row_image
from stream_helpers import spec_text, two_dataset_store


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    root = tmp_path_factory.mktemp("preview")
    store = two_dataset_store(root)
    spec = root / "spec.yaml"
    spec.write_text(spec_text([{"name": "arm", "weight": 1}, {"name": "duo", "weight": 1}]))
    return StreamPlan(store, spec)


def _first_of(plan: StreamPlan, name: str, frame: int) -> dict:
    k = [m.store_name for m in plan.mixture.present].index(name)
    e = 1  # duo's episode 1 has 25 frames, arm's 5
    return plan.assembler.batch(Rows(np.array([0]), np.array([k]), np.array([e]), np.array([frame])))


def _tile(img: np.ndarray, slot: int) -> np.ndarray:
    x = slot * (_THUMB + _GAP)
    return img[_LABEL:_LABEL + _THUMB, x:x + _THUMB].astype(int)


def test_a_slot_without_camera_is_a_grey_no_camera_tile(plan):
    batch = _first_of(plan, "duo", 20)
    assert batch["image_mask"][0].tolist() == [True, False, True]
    img = _row_image(batch, ["primary", "secondary", "wrist"])
    grey = _tile(img, 1)
    assert (grey == 150).all(axis=2).mean() > 0.9 and (grey > 200).any()  # grey with white text
    assert not (_tile(img, 0) == 150).all(axis=2).mean() > 0.5
    band = img[:_LABEL, :_THUMB]
    assert (band < 100).any()  # the slot name is written above the tile


def test_history_frames_before_the_episode_start_are_hatched(plan):
    early, late = _first_of(plan, "arm", 1), _first_of(plan, "duo", 24)
    assert not early["history_mask"][0].all() and late["history_mask"][0].all()
    strip = slice(3 * (_THUMB + _GAP) + _GAP, None)
    half = _THUMB // 2

    def red_labels(batch) -> int:
        """Pixels of red ink in the label bands above the history frames ("pad")."""
        img = _row_image(batch, ["primary", "secondary", "wrist"])[:, strip].astype(int)
        bands = np.concatenate([img[:_LABEL], img[_LABEL + half:2 * _LABEL + half]])
        r, g, b = bands[..., 0], bands[..., 1], bands[..., 2]
        return int(((r > 150) & (g < 120) & (b < 120)).sum())

    assert red_labels(early) > 50 and red_labels(late) == 0
    assert _PAD_INK[0] > 150 and max(_PAD_INK[1:]) < 120
