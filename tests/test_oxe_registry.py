"""Every one of the 26 registry entries converts a fixture written from its real feature spec."""

from __future__ import annotations

import numpy as np
import pytest

from converters.oxe.convert import OxeOptions, run_oxe
from converters.oxe.registry import Registry, RegistryError
from converters.oxe.action_encodings import ACTION_ENCODINGS
from helpers import psnr
from lola_data.store import DatasetReader, validate_dataset
from oxe_helpers import NAMES, fixture_dataset, instruction, smooth_image, spec_path


def test_the_registry_holds_the_26_datasets_of_the_mixture_each_with_a_spec():
    assert len(NAMES) == 26
    for name in NAMES:
        assert spec_path(name).exists(), name


@pytest.mark.parametrize("name", NAMES)
def test_registry_entry_converts_its_fixture(tmp_path, name):
    recipe = Registry().get(name)
    steps = 4
    src = fixture_dataset(tmp_path / "src", name, episodes=2, steps=steps)
    run_oxe(src, tmp_path / "store", OxeOptions(progress=False, cache=False))
    root = tmp_path / "store" / name
    validate_dataset(root)
    r = DatasetReader(root)
    assert r.fps == recipe.store_fps
    assert set(r.features.video_keys) == {f"observation.images.{slot}" for slot in recipe.cameras}
    assert r.features["action"].shape == (7,)
    assert r.features["action"].names == list(ACTION_ENCODINGS[recipe.action_encoding].names)
    if recipe.state_names:
        assert r.features["observation.state"].names == list(recipe.state_names)
        assert r.features["observation.state"].shape == (len(recipe.state_names),)
    kept = [0] if recipe.keep_if else [0, 1]
    assert r.num_episodes == len(kept)
    length = steps - 1 if recipe.relabel else steps
    for i, e in enumerate(kept):
        ep = r.episode(i)
        assert ep.length == length and ep.tasks == [instruction(e)]
        action = r.frames(i, columns=["action"])["action"]
        assert action.shape == (length, 7) and np.isfinite(action).all()
        assert ((action[:, 6] >= 0) & (action[:, 6] <= 1)).all()
        for slot, key in recipe.cameras.items():
            got = r.video_frames(i, f"observation.images.{slot}", [0])[0]
            want = smooth_image(f"steps/observation/{key}", 0, got.shape)
            if key in recipe.bgr:
                want = want[..., ::-1]  # stored BGR: the converter swaps it back
            assert psnr(got, want) > 28, (slot, key)
    r.close()


def test_unknown_names_list_close_matches(tmp_path):
    with pytest.raises(RegistryError, match="did you mean fmb_dataset"):
        Registry().get("fmb_datset")


def test_a_registry_override_changes_an_entry(tmp_path):
    over = tmp_path / "over.yaml"
    over.write_text("dobbe:\n  cameras: {wrist: wrist_image}\n")
    assert Registry(over).get("dobbe").cameras == {"wrist": "wrist_image"}
    assert Registry().get("dobbe").cameras == {"primary": "wrist_image"}


def test_an_entry_names_a_known_action_encoding(tmp_path):
    over = tmp_path / "over.yaml"
    over.write_text("dobbe:\n  action_encoding: delta_joints\n")
    with pytest.raises(RegistryError, match="dobbe: action_encoding must be one of .*got 'delta_joints'"):
        Registry(over)
