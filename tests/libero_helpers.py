"""A small LIBERO release in the real layout (h5py, converters/libero/release_writer.py) with
planted no-ops, shared by the LIBERO converter, RLDS-agreement and filter tests."""

from __future__ import annotations

from pathlib import Path

from converters.libero.release_writer import synthetic_demo, write_task_file

SIZE = 64
# suite -> task file stem -> (instruction, [(seed, length, planted no-op steps)])
PLANTED = {
    "libero_spatial": {"pick_up_the_black_bowl_on_the_plate_demo": (
        "pick up the black bowl on the plate and place it on the tray", [(0, 14, (0, 5)), (1, 12, (9,))])},
    "libero_goal": {"open_the_middle_drawer_of_the_cabinet_demo": (
        "open the middle drawer of the cabinet", [(2, 10, ())])},
}


def write_release(root: Path) -> Path:
    for suite, files in PLANTED.items():
        for stem, (text, demos) in files.items():
            write_task_file(root / suite / f"{stem}.hdf5", text,
                            [synthetic_demo(seed, n, SIZE, noops) for seed, n, noops in demos])
    return root


def planted_demo(suite: str, i: int):
    stem, (text, demos) = next(iter(PLANTED[suite].items()))
    seed, n, noops = demos[i]
    return synthetic_demo(seed, n, SIZE, noops), text, noops


def no_noops_features(size: int):
    """The feature structure of OpenVLA's `libero_*_no_noops` RLDS release (its LIBERO dataset builder)."""
    import numpy as np
    import tensorflow_datasets as tfds

    f = tfds.features
    img = f.Image(shape=(size, size, 3), encoding_format="jpeg")
    step = {"observation": f.FeaturesDict({"image": img, "wrist_image": img,
                                           "state": f.Tensor(shape=(8,), dtype=np.float32),
                                           "joint_state": f.Tensor(shape=(7,), dtype=np.float32)}),
            "action": f.Tensor(shape=(7,), dtype=np.float32), "discount": f.Scalar(dtype=np.float32),
            "reward": f.Scalar(dtype=np.float32), "is_first": np.bool_, "is_last": np.bool_,
            "is_terminal": np.bool_, "language_instruction": f.Text()}
    return f.FeaturesDict({"steps": f.Dataset(f.FeaturesDict(step)),
                           "episode_metadata": f.FeaturesDict({"file_path": f.Text()})})


def no_noops_episode(demo, text: str, noops: tuple[int, ...], file_path: str) -> dict:
    """The RLDS episode OpenVLA's regeneration makes of a demo: no-op steps gone, images rotated 180."""
    import cv2
    import numpy as np

    keep = [t for t in range(len(demo.actions)) if t not in noops]
    def jpeg(img):
        upright = cv2.cvtColor(np.ascontiguousarray(img[::-1, ::-1]), cv2.COLOR_RGB2BGR)
        return cv2.imencode(".jpg", upright, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()

    steps = []
    for i, t in enumerate(keep):
        state = np.concatenate([demo.ee_pos[t], demo.ee_ori[t], demo.gripper_states[t]]).astype(np.float32)
        obs = {"image": jpeg(demo.agentview_rgb[t]), "wrist_image": jpeg(demo.eye_in_hand_rgb[t]), "state": state,
               "joint_state": demo.joint_states[t].astype(np.float32)}
        steps.append({"observation": obs,
                      "action": demo.actions[t].astype(np.float32), "discount": np.float32(1),
                      "reward": np.float32(i == len(keep) - 1), "is_first": i == 0, "is_last": i == len(keep) - 1,
                      "is_terminal": i == len(keep) - 1, "language_instruction": text})
    return {"steps": steps, "episode_metadata": {"file_path": file_path}}
