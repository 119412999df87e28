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
