"""Every OXE transform checked on values, one table row per registry dataset.

Each dataset gets an episode in its real feature structure (../shared/fixtures/oxe-specs, written
by tfds' own serializer) whose every numeric step field holds planted values unique to that field,
element and step; gripper fields hold sequences that cross each operation's thresholds on both
sides. All 26 go through the real converter in one run. The stored `observation.state`, `action`
and instruction must equal what the row says Octo's and OpenVLA's standardization makes of those
values: slices of the planted arrays, and gripper columns worked out by hand from the reference
rules (never by calling converters.oxe.standardize). The functions each row follows are cited in
docs/oxe.md.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
import pytest

from converters.oxe.action_encodings import ACTION_ENCODINGS
from converters.oxe.convert import OxeOptions, run_oxe
from converters.oxe.rlds_writer import fake_episode, load_features, write_rlds
from lola_data.store import DatasetReader
from oxe_helpers import NAMES, SPEC_STEM, numeric_step_keys, smooth_image, spec_path

T = 8  # steps per planted episode

# (raw source column, standardized column), worked out by hand from the reference rules
# rel2abs: < -0.1 opens, > 0.1 closes (exactly +-0.1 is no command), held until the next command;
# before the first command the gripper is in the opposite state; no command at all: open.
REL2ABS_A = ([0.0, -0.3, 0.05, 0.5, 0.09, -0.11, 0.0, 0.2], [0, 1, 1, 0, 0, 1, 1, 0])
REL2ABS_B = ([0.0, 0.0, 0.7, 0.0, -0.9, 0.0, 0.1, -0.1], [1, 1, 0, 0, 1, 1, 1, 1])
REL2ABS_C = ([0.1, -0.1, 0.0, 0.8, -0.1, -0.4, 0.3, 0.0], [1, 1, 1, 0, 0, 1, 0, 0])
REL2ABS_NONE = ([0.0, 0.1, -0.1, 0.05, -0.02, 0.0, 0.08, -0.09], [1] * T)
# binarize: > 0.95 open, < 0.05 closed (0.95 and 0.05 themselves are in between); an in-between
# value takes the next decisive one; trailing in-between values keep the last raw value
BINARIZE = ([1.0, 0.95, 0.5, 0.03, 0.05, 0.96, 0.3, 0.4], [1, 0, 0, 0, 1, 1, 0.4, 0.4])
CLIP_INVERT = ([-1.0, 1.0, 0.25, 1.5, 0.0, -0.2, 0.6, 0.9], [1, 0, 0.75, 0, 1, 1, 0.4, 0.1])
INVERT = ([0.0, 1.0, 0.3, 0.8, 1.0, 0.0, 0.45, 0.1], [1, 0, 0.7, 0.2, 0, 1, 0.55, 0.9])
CLIP = ([-1.0, 1.0, 0.4, 2.0, -0.5, 1.0, -1.0, 0.7], [0, 1, 0.4, 1, 0, 1, 0, 0.7])
AS_IS = ([0.0, 1.0, 0.6, 1.0, 0.0, 0.0, 0.35, 1.0],) * 2
OPEN_BOOL = ([True, False, False, True, True, False, True, False], [1, 0, 0, 1, 1, 0, 1, 0])
CLOSE_INT = ([1, 0, 0, 1, 1, 0, 1, 0], [0, 1, 1, 0, 0, 1, 0, 1])  # bc_z target_close, inverted
STATE_INVERT = ([1.0, 0.0, 0.0, 1.0, 0.5, 0.0, 1.0, 0.2], [0, 1, 1, 0, 0.5, 1, 0, 0.8])  # Fanuc: from the state

# roll, pitch, yaw per step, planted as an (x, y, z, w) quaternion where a source stores one; the
# last step is at gimbal lock (pitch 90 degrees), where only roll - yaw is defined and
# tensorflow_graphics gives it all to roll
PLANTED_RPY = np.stack([0.3 + 0.1 * np.arange(T), -0.4 + 0.05 * np.arange(T), 1.2 - 0.3 * np.arange(T)], 1)
PLANTED_RPY[-1] = [0.5, np.pi / 2, 0.2]
RPY = PLANTED_RPY.copy()
RPY[-1] = [0.5 - 0.2, np.pi / 2, 0.0]


def _axis_quat(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros((len(angle), 4))
    q[:, axis], q[:, 3] = np.sin(angle / 2), np.cos(angle / 2)
    return q


def _hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    (x1, y1, z1, w1), (x2, y2, z2, w2) = a.T, b.T
    return np.stack([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2], 1)


# R = Rz(yaw) Ry(pitch) Rx(roll), the convention of tensorflow_graphics' euler.from_quaternion
QUAT = _hamilton(_hamilton(_axis_quat(2, PLANTED_RPY[:, 2]), _axis_quat(1, PLANTED_RPY[:, 1])),
                 _axis_quat(0, PLANTED_RPY[:, 0]))


def cat(*parts) -> np.ndarray:
    arrays = [np.asarray(p, np.float64) for p in parts]
    return np.concatenate([a.reshape(len(a), -1) for a in arrays], 1)


def col(values) -> np.ndarray:
    return np.asarray(values, np.float64).reshape(T, 1)


def zeros(n: int) -> np.ndarray:
    return np.zeros((T, n))


Planted = dict[str, np.ndarray]  # step key path ("action/world_vector") -> [T, ...]


@dataclass(frozen=True)
class Case:
    octo: str  # function of octo/data/oxe/oxe_standardization_transforms.py
    openvla: str  # function of prismatic/vla/datasets/rlds/oxe/transforms.py
    encoding: str  # the source's own action encoding (its feature descriptions)
    action: Callable[[Planted], np.ndarray]
    state: Callable[[Planted], np.ndarray] | None  # None: the dataset has no proprio
    sets: tuple = ()  # (step key, element or None for a scalar, values [T] or [T, k]) planted on top
    relabel: bool = False  # Bridge: xyz/rpy from consecutive states, last step dropped


S, A = "observation/state", "action"
WV, RD, GCA = "action/world_vector", "action/rotation_delta", "action/gripper_closedness_action"
DELTA = "delta_eef_xyz_rpy_gripper"


def seven(fn: str, gripper: tuple, state: Callable[[Planted], np.ndarray], encoding: str = DELTA) -> Case:
    """A 7-float action whose last dim goes through a gripper rule: dims 0-5 as stored."""
    return Case(fn, fn, encoding, sets=((A, 6, gripper[0]),), action=lambda p: cat(p[A][:, :6], col(gripper[1])),
                state=state)


CASES: dict[str, Case] = {
    "fractal20220817_data": Case(
        "rt1_dataset_transform", "rt1_dataset_transform", DELTA,
        sets=((GCA, 0, REL2ABS_A[0]),),
        action=lambda p: cat(p[WV], p[RD], col(REL2ABS_A[1])),
        state=lambda p: cat(p["observation/base_pose_tool_reached"], p["observation/gripper_closed"])),
    "kuka": Case(  # episode 0 fails `success` and is dropped; episode 1 is planted as below
        "kuka_dataset_transform", "kuka_dataset_transform", DELTA,
        sets=((GCA, 0, REL2ABS_B[0]),),
        action=lambda p: cat(p[WV], p[RD], col(REL2ABS_B[1])),
        state=lambda p: cat(p["observation/clip_function_input/base_pose_tool_reached"],
                            p["observation/gripper_closed"])),
    "bridge_dataset": Case(
        "bridge_dataset_transform", "bridge_orig_dataset_transform", DELTA,
        sets=((A, 6, BINARIZE[0]),), relabel=True,
        action=lambda p: cat(p[S][1:, :6] - p[S][:-1, :6], col(BINARIZE[1])[:-1]),
        state=lambda p: p[S][:-1]),
    "taco_play": Case(  # state: gripper width robot_obs[6] where the references take [7] (docs/oxe.md)
        "taco_dataset_transform", "taco_play_dataset_transform", DELTA,
        sets=(("action/rel_actions_world", 6, CLIP[0]),),
        action=lambda p: cat(p["action/rel_actions_world"][:, :6], col(CLIP[1])),
        state=lambda p: cat(p["observation/robot_obs"][:, :6], p["observation/robot_obs"][:, 6:7])),
    "jaco_play": Case(
        "jaco_play_dataset_transform", "jaco_play_dataset_transform", "delta_eef_xyz_gripper",
        sets=((GCA, 0, REL2ABS_NONE[0]),),
        action=lambda p: cat(p[WV], zeros(3), col(REL2ABS_NONE[1])),
        state=lambda p: p["observation/end_effector_cartesian_pos"]),
    "berkeley_cable_routing": Case(
        "berkeley_cable_routing_dataset_transform", "berkeley_cable_routing_dataset_transform",
        "eef_velocity_xyz_rpy",
        action=lambda p: cat(p[WV], p[RD], zeros(1)),
        state=lambda p: p["observation/robot_state"]),
    "roboturk": Case(
        "roboturk_dataset_transform", "roboturk_dataset_transform", DELTA,
        sets=((GCA, 0, CLIP_INVERT[0]),),
        action=lambda p: cat(p[WV], p[RD], col(CLIP_INVERT[1])),
        state=None),
    "viola": Case(
        "viola_dataset_transform", "viola_dataset_transform", DELTA,
        sets=((GCA, None, CLIP_INVERT[0]),),
        action=lambda p: cat(p[WV], p[RD], col(CLIP_INVERT[1])),
        state=lambda p: cat(p["observation/joint_states"], p["observation/gripper_states"])),
    "berkeley_autolab_ur5": Case(
        "berkeley_autolab_ur5_dataset_transform", "berkeley_autolab_ur5_dataset_transform", DELTA,
        sets=((GCA, None, REL2ABS_C[0]),),
        action=lambda p: cat(p[WV], p[RD], col(REL2ABS_C[1])),
        state=lambda p: p["observation/robot_state"][:, 6:14]),
    "toto": Case(
        "toto_dataset_transform", "toto_dataset_transform", DELTA,
        sets=(("action/open_gripper", None, OPEN_BOOL[0]),),
        action=lambda p: cat(p[WV], p[RD], col(OPEN_BOOL[1])),
        state=lambda p: p[S]),
    "language_table": Case(
        "language_table_dataset_transform", "language_table_dataset_transform", "delta_eef_xy_planar",
        action=lambda p: cat(p[A], zeros(4), np.ones((T, 1))),
        state=lambda p: p["observation/effector_translation"]),
    "stanford_hydra_dataset_converted_externally_to_rlds": seven(
        "stanford_hydra_dataset_transform", INVERT, lambda p: cat(p[S][:, :3], p[S][:, 7:10], p[S][:, -3:-2])),
    "austin_buds_dataset_converted_externally_to_rlds": seven(
        "austin_buds_dataset_transform", CLIP_INVERT, lambda p: p[S][:, :8]),
    "nyu_franka_play_dataset_converted_externally_to_rlds": Case(
        "nyu_franka_play_dataset_transform", "nyu_franka_play_dataset_transform", DELTA,
        sets=((A, 13, CLIP[0]),),
        action=lambda p: cat(p[A][:, -8:-2], col(CLIP[1])),
        state=lambda p: p[S][:, -6:]),
    "furniture_bench_dataset_converted_externally_to_rlds": Case(
        "furniture_bench_dataset_transform", "furniture_bench_dataset_transform", DELTA,
        sets=((A, slice(3, 7), QUAT), (A, 7, CLIP_INVERT[0])),
        action=lambda p: cat(p[A][:, :3], RPY, col(CLIP_INVERT[1])),
        state=lambda p: cat(p[S][:, :7], p[S][:, -1:])),
    "ucsd_kitchen_dataset_converted_externally_to_rlds": Case(
        "ucsd_kitchen_dataset_transform", "ucsd_kitchen_dataset_transform", "absolute_eef_xyz_rpy_gripper",
        sets=((A, 6, AS_IS[0]),),
        action=lambda p: p[A][:, :-1],
        state=lambda p: p[S][:, :7]),
    "austin_sailor_dataset_converted_externally_to_rlds": seven(
        "austin_sailor_dataset_transform", CLIP_INVERT, lambda p: p[S]),
    "austin_sirius_dataset_converted_externally_to_rlds": seven(
        "austin_sirius_dataset_transform", CLIP_INVERT, lambda p: p[S]),
    "dlr_edan_shared_control_converted_externally_to_rlds": seven(
        "dlr_edan_shared_control_dataset_transform", INVERT, lambda p: p[S], "absolute_eef_xyz_ypr_gripper"),
    "iamlab_cmu_pickup_insert_converted_externally_to_rlds": Case(
        "iamlab_pick_insert_dataset_transform", "iamlab_pick_insert_dataset_transform",
        "absolute_eef_xyz_rpy_gripper",
        sets=((A, slice(3, 7), QUAT), (A, 7, AS_IS[0])),
        action=lambda p: cat(p[A][:, :3], RPY, p[A][:, 7:8]),
        state=lambda p: cat(p[S][:, :7], p[S][:, 7:8])),
    "utaustin_mutex": seven("utaustin_mutex_dataset_transform", CLIP_INVERT, lambda p: p[S][:, :8]),
    "berkeley_fanuc_manipulation": Case(  # no gripper action: the inverted gripper state stands in
        "berkeley_fanuc_dataset_transform", "berkeley_fanuc_dataset_transform", DELTA,
        sets=((S, 6, STATE_INVERT[0]),),
        action=lambda p: cat(p[A], col(STATE_INVERT[1])),
        state=lambda p: cat(p[S][:, :6], p[S][:, 6:7])),
    "cmu_stretch": Case(  # state: the references' xyz + gripper, without their three zero columns
        "cmu_stretch_dataset_transform", "cmu_stretch_dataset_transform", "absolute_eef_xyz_rpy_gripper",
        sets=((A, 6, AS_IS[0]),),
        action=lambda p: p[A][:, :-1],
        state=lambda p: cat(p[S][:, :3], p[S][:, -1:])),
    "bc_z": Case(
        "bc_z_dataset_transform", "bc_z_dataset_transform", "delta_eef_xyz_axis_angle_gripper",
        sets=(("action/future/target_close", slice(0, 10), np.array(CLOSE_INT[0])[:, None] ^ (np.arange(10) > 0)),),
        action=lambda p: cat(p["action/future/xyz_residual"][:, :3], p["action/future/axis_angle_residual"][:, :3],
                             col(CLOSE_INT[1])),
        state=lambda p: cat(p["observation/present/xyz"], p["observation/present/axis_angle"],
                            p["observation/present/sensed_close"])),
    "fmb": Case(
        "fmb_dataset_transform", "fmb_dataset_transform", DELTA,
        sets=((A, 6, AS_IS[0]),),
        action=lambda p: p[A],
        state=lambda p: cat(p["observation/eef_pose"], p["observation/state_gripper_pose"])),
    "dobbe": Case(
        "dobbe_dataset_transform", "dobbe_dataset_transform", DELTA,
        sets=((A, 6, AS_IS[0]),),
        action=lambda p: p[A],
        state=lambda p: p[S]),
}


def instruction_of(name: str) -> str:
    if name == "language_table":
        return "push the red star to the top left"  # code points: ASCII, as the source's own data
    return f"{name}: put the crème brûlée in the bowl"


def planted(features, case: Case, offset: int) -> Planted:
    """Unique values for every numeric step field: field f, element k, step t -> +-(f + k/100 + t/1000)
    (sign alternating with k; booleans and integers cycle), then the row's gripper and pose columns."""
    out: Planted = {}
    t = np.arange(T)[:, None]
    for f, (path, (shape, dtype)) in enumerate(sorted(numeric_step_keys(features).items()), start=1 + offset):
        k = np.arange(int(np.prod(shape)))[None, :]
        if dtype == np.bool_:
            values = (k + t + f) % 3 == 0
        elif np.issubdtype(dtype, np.integer):
            values = (k + t + f) % 5
        else:
            values = (f + 0.01 * (k % 50) + 0.001 * t) * np.where(k % 2, -1.0, 1.0)
        out[path] = values.reshape((T, *shape)).astype(dtype)
    for path, index, values in case.sets:
        arr = out[path]
        if index is None:
            arr[:] = np.asarray(values).astype(arr.dtype)
        else:
            arr[:, index] = np.asarray(values).astype(arr.dtype)
    return out


CODEPOINTS = "observation/instruction"  # Language Table: UTF-8 bytes as int32, zero-padded


def _text(name: str) -> Callable[[str, int], str]:
    """The instruction where the references read it (a step's `language_instruction` or its
    observation's `natural_language_instruction`); every other text field says where it is."""
    def text(path: str, step: int) -> str:
        if path in ("steps/language_instruction", "steps/observation/natural_language_instruction"):
            return instruction_of(name)
        return f"{path} {step}"
    return text


def _episode(features, name: str, p: Planted, episode_fields: dict) -> dict:
    over = {f"steps/{path}": (lambda s, path=path: p[path][s]) for path in p}
    if name == "language_table":
        raw = instruction_of(name).encode()
        codes = np.zeros(512, np.int32)
        codes[:len(raw)] = np.frombuffer(raw, np.uint8)
        codes[len(raw) + 1:len(raw) + 4] = [120, 121, 122]  # after the first 0: not part of the text
        over[f"steps/{CODEPOINTS}"] = lambda s: codes
    over.update({k: (lambda s, v=v: v) for k, v in episode_fields.items()})
    return fake_episode(features, T, np.random.default_rng(0), image=smooth_image, text=_text(name), overrides=over)


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    """All 26 planted datasets in one TFDS data_dir, converted in one run."""
    root = tmp_path_factory.mktemp("oxe_values")
    plants: dict[str, Planted] = {}
    for name in NAMES:
        case, features = CASES[name], load_features(spec_path(name))
        plants[name] = planted(features, case, offset=0)
        episodes = [_episode(features, name, plants[name], {})]
        if name == "kuka":  # a failed episode first, with other values: it must not be the one stored
            episodes = [_episode(features, name, planted(features, case, offset=40), {"success": False}),
                        _episode(features, name, plants[name], {"success": True})]
        write_rlds(root / "src", SPEC_STEM.get(name, name), "0.1.0", features, {"train": [episodes]})
    report = run_oxe(root / "src", root / "store", OxeOptions(progress=False, cache=False))
    assert report["gripper_clipped"] == []  # every planted gripper stays in [0, 1] under the reference rules
    return root / "store", plants


def test_every_registry_dataset_has_a_row():
    assert sorted(CASES) == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_stored_values_follow_the_reference_transform(converted, name):
    store, plants = converted
    case, p = CASES[name], plants[name]
    r = DatasetReader(store / name)
    assert r.num_episodes == 1
    frames = T - 1 if case.relabel else T
    cols = r.frames(0, columns=["action", "task_index"] + (["observation.state"] if case.state else []))
    want_action = case.action(p)
    assert want_action.shape == (frames, 7)
    np.testing.assert_allclose(cols["action"], want_action, rtol=1e-6, atol=1e-5, err_msg=f"{name}: action")
    if case.state is None:
        assert "observation.state" not in r.features
    else:
        np.testing.assert_allclose(cols["observation.state"], case.state(p), rtol=1e-6, atol=1e-5,
                                   err_msg=f"{name}: observation.state")
    assert [r.tasks[i] for i in cols["task_index"]] == [instruction_of(name)] * frames
    r.close()


@pytest.mark.parametrize("name", NAMES)
def test_each_dataset_records_its_own_action_encoding(converted, name):
    store, _ = converted
    source = json.loads((store / name / "lola" / "source.json").read_text())
    encoding = CASES[name].encoding
    assert source["action_encoding"] == encoding
    assert source["action_encoding_meaning"] == ACTION_ENCODINGS[encoding].meaning
    r = DatasetReader(store / name)
    assert r.features["action"].names == list(ACTION_ENCODINGS[encoding].names)
    r.close()


def test_a_gripper_the_references_leave_outside_0_1_is_clipped_and_reported(tmp_path, capsys):
    raw = [1.4, -0.2, 0.5, 1.0, 0.0, 1.0, 2.0, 0.3]  # DobbE's gripper is used as stored
    case = replace(CASES["dobbe"], sets=((A, 6, raw),))
    features = load_features(spec_path("dobbe"))
    p = planted(features, case, offset=0)
    write_rlds(tmp_path / "src", "dobbe", "0.1.0", features, {"train": [[_episode(features, "dobbe", p, {})]]})
    report = run_oxe(tmp_path / "src", tmp_path / "store", OxeOptions(progress=False, cache=False))
    assert report["gripper_clipped"] == [{"dataset": "dobbe", "episode": "train/00000/000000000", "frames": 3}]
    assert "dobbe: gripper outside [0, 1] clipped in 3 frame(s) of 1 episode(s)" in capsys.readouterr().out
    r = DatasetReader(tmp_path / "store" / "dobbe")
    np.testing.assert_allclose(r.frames(0, columns=["action"])["action"][:, 6], np.clip(raw, 0, 1), atol=1e-7)
    r.close()

