"""AgiBot World: each named state and action column of the converted store holds the h5 value the
dataset's documentation says it should, checked against pairs written out here by hand.

The pairs come from the dataset card as summarized in the shared reference
(`reference/agibot-world-format.md`, sections 3.1-3.3): two-arm arrays are [left, right];
`*/end/position` is [arm, xyz]; `*/end/orientation` is [arm, quaternion **x, y, z, w**];
head is (yaw, pitch), waist (pitch, lift), base position (x, y, z) and orientation xyzw, base
velocity (forward, yaw rate); the gripper action is closedness (0 open .. 1 closed), stored as
openness 1 - x. The column names are those docs/agibot.md publishes. Nothing here reads the
converter's own table (`converters/agibot/vectors.py`) or its release writer's values: the h5
file is written below with a distinct value in every (key, component, frame).
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from converters.agibot.convert import NAME, AgibotOptions, run_agibot
from converters.agibot.raw_writer import EpisodeSpec, write_release
from lola_data.store import DatasetReader

FRAMES = 20


def _arm_pairs(prefix: str, gripper_name: str, grippers: dict[str, tuple[str, tuple[int, ...]]]) -> dict:
    """name -> (h5 key, index into the per-frame array) for both arms, as the card documents."""
    pairs = {}
    for a, arm in enumerate(("left", "right")):
        pairs.update({f"{arm}_joint_{j + 1}": (f"{prefix}/joint/position", (7 * a + j,)) for j in range(7)})
        pairs[f"{arm}_{gripper_name}"] = grippers[arm]
    pairs.update({
        "left_ee_x": (f"{prefix}/end/position", (0, 0)), "left_ee_y": (f"{prefix}/end/position", (0, 1)),
        "left_ee_z": (f"{prefix}/end/position", (0, 2)),
        "right_ee_x": (f"{prefix}/end/position", (1, 0)), "right_ee_y": (f"{prefix}/end/position", (1, 1)),
        "right_ee_z": (f"{prefix}/end/position", (1, 2)),
        "left_ee_qx": (f"{prefix}/end/orientation", (0, 0)), "left_ee_qy": (f"{prefix}/end/orientation", (0, 1)),
        "left_ee_qz": (f"{prefix}/end/orientation", (0, 2)), "left_ee_qw": (f"{prefix}/end/orientation", (0, 3)),
        "right_ee_qx": (f"{prefix}/end/orientation", (1, 0)), "right_ee_qy": (f"{prefix}/end/orientation", (1, 1)),
        "right_ee_qz": (f"{prefix}/end/orientation", (1, 2)), "right_ee_qw": (f"{prefix}/end/orientation", (1, 3)),
        "head_yaw": (f"{prefix}/head/position", (0,)), "head_pitch": (f"{prefix}/head/position", (1,)),
        "waist_pitch": (f"{prefix}/waist/position", (0,)), "waist_lift": (f"{prefix}/waist/position", (1,)),
    })
    return pairs


GRIPPERS = {  # layout -> (state grippers, action grippers): name's arm -> (h5 key, index)
    "effector": ({"left": ("state/effector/position", (0,)), "right": ("state/effector/position", (1,))},
                 {"left": ("action/effector/position", (0,)), "right": ("action/effector/position", (1,))}),
    "per_arm": ({"left": ("state/left_effector/position", (0,)), "right": ("state/right_effector/position", (0,))},
                {"left": ("action/left_effector/position", (0,)), "right": ("action/right_effector/position", (0,))}),
}


def documented_state(layout: str) -> dict:
    return {**_arm_pairs("state", "gripper_opening_mm", GRIPPERS[layout][0]),
            "base_x": ("state/robot/position", (0,)), "base_y": ("state/robot/position", (1,)),
            "base_qx": ("state/robot/orientation", (0,)), "base_qy": ("state/robot/orientation", (1,)),
            "base_qz": ("state/robot/orientation", (2,)), "base_qw": ("state/robot/orientation", (3,))}


def documented_action(layout: str) -> dict:
    return {**_arm_pairs("action", "gripper_open", GRIPPERS[layout][1]),
            "base_forward_velocity": ("action/robot/velocity", (0,)), "base_yaw_rate": ("action/robot/velocity", (1,))}


SHAPES = {  # the card's per-frame shapes (section 3.1 / 3.2); grippers per layout below
    "state/joint/position": (14,), "state/end/position": (2, 3), "state/end/orientation": (2, 4),
    "state/head/position": (2,), "state/waist/position": (2,), "state/robot/position": (3,),
    "state/robot/orientation": (4,), "action/joint/position": (14,), "action/end/position": (2, 3),
    "action/end/orientation": (2, 4), "action/head/position": (2,), "action/waist/position": (2,),
    "action/robot/velocity": (2,),
}
GRIPPER_SHAPES = {"effector": {"state/effector/position": (2,), "action/effector/position": (2,)},
                  "per_arm": {f"{p}/{arm}_effector/position": (1,) for p in ("state", "action")
                              for arm in ("left", "right")}}


def _plant(h5: str, layout: str) -> dict[str, np.ndarray]:
    """Overwrite the episode's proprio_stats.h5: value = key number + 0.05 x component + 0.001 x
    frame, unique over every key, component and frame."""
    shapes = {**SHAPES, **GRIPPER_SHAPES[layout]}
    planted = {}
    t = np.arange(FRAMES)[:, None]
    for k, (key, shape) in enumerate(sorted(shapes.items())):
        values = k + 1 + 0.05 * np.arange(int(np.prod(shape)))[None, :] + 0.001 * t
        planted[key] = values.reshape(FRAMES, *shape).astype(np.float32)
    with h5py.File(h5, "w") as f:
        f["timestamp"] = (np.arange(FRAMES) * 33_333_333).astype(np.int64)
        for key, values in planted.items():
            f[key] = values
    return planted


def _holds(column: np.ndarray, planted: dict[str, np.ndarray]) -> str:
    """Which h5 value a stored column holds, to say what landed where on a failure."""
    for key, values in planted.items():
        for idx in np.ndindex(values.shape[1:]):
            v = values[(slice(None), *idx)]
            if np.allclose(column, v, atol=1e-5):
                return f"{key}{list(idx)}"
            if np.allclose(column, 1 - v, atol=1e-5):
                return f"1 - {key}{list(idx)}"
    return "no planted value"


@pytest.mark.parametrize("layout", ["effector", "per_arm"])
def test_each_named_column_holds_the_documented_h5_value(tmp_path, layout):
    raw = write_release(tmp_path / "raw", {327: [EpisodeSpec(1, FRAMES, layout=layout)]}, cameras=())
    planted = _plant(raw / "proprio_stats" / "327" / "1" / "proprio_stats.h5", layout)
    run_agibot(raw, tmp_path / "store", AgibotOptions(progress=False, cameras=(), cache=False))
    r = DatasetReader(tmp_path / "store" / NAME)
    cols = r.frames(0, columns=["observation.state", "action"])
    for feature, documented in (("observation.state", documented_state(layout)), ("action", documented_action(layout))):
        names = r.features[feature].names
        assert sorted(names) == sorted(documented), feature  # every stored dimension is a documented one
        for name, (key, idx) in documented.items():
            got = cols[feature][:, names.index(name)]
            want = planted[key][(slice(None), *idx)]
            if feature == "action" and "effector" in key:
                want = 1 - want  # closedness -> openness
            assert np.allclose(got, want, atol=1e-5), \
                f"{feature} {name}: documented {key}{list(idx)}, holds {_holds(got, planted)}"
    r.close()
