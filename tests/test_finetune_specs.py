"""Every fine-tuning spec in mixtures/ binds against a store holding its datasets (written with the
project's writer under the names and cameras its converter gives them) and plans a stream."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lola_data.cache import build_store_cache
from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet, episode_key
from lola_data.stream.loader import StreamPlan

MIXTURES = Path(__file__).parents[1] / "mixtures"
# store dataset -> (cameras, state dims, action dims), as each route writes it
DATASETS = {
    **{s: (("primary", "wrist"), 15, 7) for s in ("libero_spatial", "libero_object", "libero_goal", "libero_10")},
    "bridge_dataset": (("primary", "secondary"), 7, 7),
    "fractal20220817_data": (("primary",), 8, 7),
    "busybox": (("cam_high", "cam_low", "cam_left_wrist", "cam_right_wrist"), 14, 14),
    "franka_teleop": (("primary", "secondary", "top", "wrist"), 15, 7),
}
SPECS = {"libero.yaml": ["libero_spatial", "libero_object", "libero_goal", "libero_10"],
         "simpler_bridge.yaml": ["bridge_dataset"], "simpler_fractal.yaml": ["fractal20220817_data"],
         "busybox.yaml": ["busybox"], "franka_finetune.yaml": ["franka_teleop"]}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("finetune") / "store"
    for name, (cams, ds, da) in DATASETS.items():
        spec = {"observation.state": {"dtype": "float32", "shape": [ds], "names": [f"s{i}" for i in range(ds)]},
                "action": {"dtype": "float32", "shape": [da], "names": [f"a{i}" for i in range(da)]}}
        spec.update({f"observation.images.{c}": {"dtype": "video", "shape": [32, 32, 3]} for c in cams})
        schema = DatasetSchema(fps=10, features=FeatureSet.from_dict(spec), robot_type="test")
        rng = np.random.default_rng(len(name))
        with DatasetWriter(root, name, schema) as w:
            for e in range(2):
                cols = {"observation.state": np.cumsum(rng.uniform(0.1, 1, (12, ds)), 0).astype(np.float32),
                        "action": rng.normal(size=(12, da)).astype(np.float32)}
                cols.update({f"observation.images.{c}": np.full((12, 32, 32, 3), 40 * k + 20, np.uint8)
                             for k, c in enumerate(cams)})
                w.add_episode(episode_key(e), cols, f"task {e}")
    build_store_cache(root, progress=False)
    return root


@pytest.mark.parametrize("spec", sorted(SPECS))
def test_spec_binds_and_fills_every_slot(store, spec):
    plan = StreamPlan(store, MIXTURES / spec)
    assert [m.store_name for m in plan.mixture.present] == SPECS[spec] and not plan.mixture.missing
    header = (MIXTURES / spec).read_text().splitlines()[0]
    assert header.startswith("# LoLA fine-tuning")
    batch = plan.assembler.batch(plan.schedule.rows(0, 0, 16))  # a 16th of the global batch
    # every view slot is a camera of its dataset, except the ones the spec declares empty (null)
    by_name = {m.entry.name: m.entry for m in plan.mixture.present}
    for i, name in enumerate(batch["dataset"]):
        want = [by_name[name].views.get(slot, slot) is not None for slot in plan.spec.sample.views]
        assert batch["image_mask"][i].tolist() == want, (name, batch["image_mask"][i])
    assert set(batch["dataset"]) <= set(SPECS[spec])
    for m, f in zip(plan.mixture.present, plan.filtering):
        assert (f is None) == (not plan.spec.filters_for(m.entry))
        if f is not None:
            assert len(f.kept) == f.frames  # nothing idle or no-op was planted


def test_franka_spec_keeps_the_pretrained_view_slots_so_init_from_loads_and_a_top_slot_would_not(tmp_path):
    import torch

    from lola_data.errors import LolaDataError
    from lola_data.mixture.spec import load_spec
    from lola_data.train.config import load_config
    from lola_data.train.model import LoLA
    from lola_data.train.trainer import init_from

    cfg = load_config("tiny").model
    pre = load_spec(MIXTURES / "pretrain.yaml").sample.views
    franka = load_spec(MIXTURES / "franka_finetune.yaml").sample.views
    torch.save({"model": LoLA(cfg, views=len(pre)).state_dict()}, tmp_path / "checkpoint.pt")
    init_from(LoLA(cfg, views=len(franka)), tmp_path)  # the fine-tune starts from the pretrained views
    assert franka == pre
    with pytest.raises(LolaDataError, match="vlm.view_embed"):  # with the top-down camera as a 4th slot
        init_from(LoLA(cfg, views=len(franka) + 1), tmp_path)
