"""Spec binding is strict about cameras, and history times map to frames by one exact rule."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from lola_data.errors import SpecError
from lola_data.mixture.bind import bind
from lola_data.mixture.spec import load_spec
from lola_data.mixture.history import history_offsets
from stream_helpers import spec_text, write_indexed


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("views") / "store"
    write_indexed(root, "arm", [6], ("primary", "secondary", "wrist"))
    write_indexed(root, "duo", [6], ("primary", "wrist"))
    write_indexed(root, "solo", [6], ("top",))
    return root


def _bind(tmp_path, store, datasets, **sample):
    path = tmp_path / "spec.yaml"
    path.write_text(spec_text(datasets, **sample))
    return bind(load_spec(path), store)


def _error(tmp_path, store, datasets, **sample) -> str:
    with pytest.raises(SpecError) as err:
        _bind(tmp_path, store, datasets, **sample)
    assert "\n" not in str(err.value)
    return str(err.value)


def test_a_typo_in_a_view_mapping_names_the_line_the_cameras_and_a_guess(tmp_path, store):
    msg = _error(tmp_path, store, [{"name": "arm", "weight": 1, "views": {"primary": "primray"}}])
    assert "spec.yaml:" in msg and "datasets[0].views.primary" in msg
    assert "dataset 'arm' has no camera 'primray' (it has: primary, secondary, wrist; did you mean 'primary'?)" in msg


def test_a_typo_in_the_history_view_mapping_is_caught_too(tmp_path, store):
    msg = _error(tmp_path, store, [{"name": "duo", "weight": 1, "views": {"primary": "wirst"}}])
    assert "did you mean 'wrist'" in msg


def test_a_slot_no_dataset_fills_is_an_error_unless_every_dataset_says_null(tmp_path, store):
    msg = _error(tmp_path, store, [{"name": "arm", "weight": 1}, {"name": "duo", "weight": 1}],
                 views=["primary", "secondary", "wristt"])
    assert "sample.views: view slot 'wristt' is filled by no dataset of the spec" in msg and "'wrist'" in msg
    ok = [{"name": "duo", "weight": 1, "views": {"secondary": None}}]
    assert _bind(tmp_path, store, ok, views=["primary", "secondary"]).present[0].entry.views == {"secondary": None}


def test_a_dataset_that_fills_nothing_is_an_error_and_a_mapping_fixes_it(tmp_path, store):
    msg = _error(tmp_path, store, [{"name": "arm", "weight": 1}, {"name": "solo", "weight": 1}])
    assert "dataset 'solo' fills no view slot and no history (its cameras: top)" in msg
    _bind(tmp_path, store, [{"name": "arm", "weight": 1}, {"name": "solo", "weight": 1, "views": {"primary": "top"}}])


def test_a_dataset_name_typo_gets_a_guess(tmp_path, store):
    msg = _error(tmp_path, store, [{"name": "arm", "weight": 1}, {"name": "dou", "weight": 1}])
    assert "datasets[1].name: 'dou' is not in" in msg and "did you mean 'duo'?" in msg and "--allow-missing" in msg


@pytest.mark.parametrize("rate,seconds,frames,n,want", [
    (Fraction(5), 0.1, None, 6, [3, 2, 2, 1, 1, 0]),  # half a frame per step: ties go to the older frame
    (Fraction(15, 4), 0.4, None, 5, [6, 5, 3, 2, 0]),  # DobbE's 3.75 Hz: 1.5 frames per step
    (Fraction(10), 0.25, None, 4, [8, 5, 3, 0]),  # 2.5 frames per step (half-to-even would give 8, 5, 2, 0)
    (Fraction(30), 0.1, None, 4, [9, 6, 3, 0]),  # 0.1 is not binary: exact arithmetic keeps it 3 frames
    (Fraction(4), None, 1, 5, [4, 3, 2, 1, 0]),  # the paper's consecutive frames
    (Fraction(4), None, 3, 3, [6, 3, 0]),
])
def test_history_times_map_to_frames_by_the_stated_rule(rate, seconds, frames, n, want):
    back, dt = history_offsets(n, rate, spacing_s=seconds, spacing_frames=frames)
    assert back.tolist() == want
    np.testing.assert_allclose(dt, [-w / float(rate) for w in want], rtol=1e-6)


def test_spacing_in_frames_in_the_spec_and_both_at_once_refused(tmp_path, store):
    b = _bind(tmp_path, store, [{"name": "arm", "weight": 1, "history_spacing": {"frames": 2}}],
              history={"frames": 25, "spacing": {"frames": 1}})
    assert b.spec.sample.history_spacing_frames == 1 and b.spec.sample.history_spacing_s is None
    assert b.present[0].entry.history_spacing_frames == 2
    with pytest.raises(SpecError, match="history.spacing: give spacing_s or spacing, not both"):
        _bind(tmp_path, store, [{"name": "arm", "weight": 1}],
              history={"frames": 25, "spacing_s": 0.1, "spacing": {"frames": 1}})
