"""RLDS sources for the OXE tests: the real Bridge sample, and fixtures generated from each
dataset's published feature spec (../shared/fixtures/oxe-specs), written by tensorflow-datasets'
own serializer with real TFRecord framing."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from converters.oxe.registry import Registry
from converters.oxe.rlds_writer import fake_episode, load_features, write_rlds
from shared_fixtures import FIXTURES

SHARED = FIXTURES
BRIDGE = SHARED / "rlds" / "bridge_dataset" / "1.0.0"
SPECS = SHARED / "oxe-specs"
SPEC_STEM = {"bridge_dataset": "bridge"}  # registry name -> spec file, where they differ
FINETUNE = {f"{suite}_no_noops" for suite in ("libero_spatial", "libero_object", "libero_goal", "libero_10")}
NAMES = sorted(set(Registry().recipes) - FINETUNE)  # the pretraining mixture's 26 (tests/test_libero_rlds.py: the rest)


def spec_path(name: str) -> Path:
    return SPECS / f"{SPEC_STEM.get(name, name)}.features.json"


def smooth_image(path: str, t: int, shape: tuple[int, ...]) -> np.ndarray:
    """A gradient with distinct channel levels (so a BGR swap is visible) that moves with t."""
    h, w = shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.empty((h, w, 3), np.uint8)
    img[..., 0] = 190 + 30 * np.sin(xx / 17.0 + t)
    img[..., 1] = 110 + 30 * np.cos(yy / 13.0)
    img[..., 2] = 40 + (hash(path) % 20)
    return img


def instruction(e: int) -> str:
    return f"put the block {e} in the bowl"


def fixture_dataset(root: Path, name: str, episodes: int = 2, steps: int = 3, shards: int = 1,
                    seed: int = 0, template: str | None = None) -> Path:
    """root/<dir>/<version>/ for registry entry `name`, from its published feature spec."""
    recipe = Registry().get(name)
    features = load_features(spec_path(name))
    rng = np.random.default_rng(seed)
    made = []
    for e in range(episodes):
        lang = f"steps/{recipe.language_key.replace('.', '/')}"
        over = {lang: (lambda t, e=e: np.frombuffer(instruction(e).encode().ljust(512, b"\0"), np.uint8)
                       .astype(np.int32)) if recipe.language_codepoints else (lambda t, e=e: instruction(e).encode())}
        if recipe.keep_if:
            over[recipe.keep_if] = lambda t, e=e: e % 2 == 0  # every other episode fails the filter
        made.append(fake_episode(features, steps, rng, image=smooth_image, overrides=over))
    per = -(-episodes // shards)
    return write_rlds(root, SPEC_STEM.get(name, name), "0.1.0", features,
                      {"train": [made[i:i + per] for i in range(0, episodes, per)]},
                      **({"template": template} if template else {}))


def numeric_step_keys(features) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Every tensor of a step that is neither an image nor text: key path below `steps/` ->
    (shape, dtype), paths joined with "/" as tfds flattens them."""
    import tensorflow_datasets as tfds

    out: dict[str, tuple[tuple[int, ...], np.dtype]] = {}

    def walk(feat, path: str) -> None:
        if isinstance(feat, tfds.features.FeaturesDict):
            for k, v in feat.items():
                walk(v, f"{path}/{k}" if path else k)
        elif not isinstance(feat, (tfds.features.Image, tfds.features.Text)) and feat.np_dtype != object:
            out[path] = (tuple(feat.shape), np.dtype(feat.np_dtype))

    walk(features["steps"].feature, "")
    return out

