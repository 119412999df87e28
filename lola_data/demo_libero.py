"""The demo's LIBERO step: a generated LIBERO release (the four suites, one task file each, in the
release's HDF5 layout, upside-down images and planted no-op steps) converted with
`convert libero --rotate-180` (no-ops kept on purpose), then mixed with `mixtures/libero.yaml`,
whose no-op frame filter removes exactly the planted no-op anchors, shown per suite in the report."""

from __future__ import annotations

from pathlib import Path

from converters.libero.cleaning import Cleaning
from converters.libero.convert import LiberoOptions, run_libero
from converters.libero.release_writer import synthetic_demo, write_task_file
from lola_data.stream.run import MixOptions, run_mix

LIBERO_SPEC = Path(__file__).parents[1] / "mixtures" / "libero.yaml"
# suite -> (task file stem, instruction)
TASKS = {"libero_spatial": ("pick_up_the_black_bowl_next_to_the_plate_and_place_it_on_the_plate_demo",
                            "pick up the black bowl next to the plate and place it on the plate"),
         "libero_object": ("pick_up_the_ketchup_and_place_it_in_the_basket_demo",
                           "pick up the ketchup and place it in the basket"),
         "libero_goal": ("open_the_middle_drawer_of_the_cabinet_demo", "open the middle drawer of the cabinet"),
         "libero_10": ("put_both_the_alphabet_soup_and_the_tomato_sauce_in_the_basket_demo",
                       "put both the alphabet soup and the tomato sauce in the basket")}
NOOPS = (0, 1, 12, 25)  # planted in every demo: a still start, then two pauses


def run_libero_demo(out: Path, store: Path, reports: Path, demos: int = 2, length: int = 36,
                    samples: int = 256) -> dict:
    src = out / "sources" / "libero"
    for k, (suite, (stem, text)) in enumerate(TASKS.items()):
        write_task_file(src / suite / f"{stem}.hdf5", text,
                        [synthetic_demo(10 * k + d, length, 128, NOOPS) for d in range(demos)])
    conv = run_libero(src, store, LiberoOptions(cleaning=Cleaning(rotate_180=True)))
    opt = MixOptions(samples=samples, batch_size=64, report=reports / "libero-mix.json",
                     preview=reports / "libero-mix-preview.png")
    mix = run_mix(LIBERO_SPEC, store, opt)
    print(f"libero mix report: {opt.report}\nlibero mix preview: {opt.preview}")
    return {"episodes": sum(s["episodes"] for s in conv["suites"].values()),
            "noop_anchors_removed": {name: f["removed"][0]["frames"] for name, f in mix["filters"].items()},
            "planted_noops_per_suite": demos * len(NOOPS)}
