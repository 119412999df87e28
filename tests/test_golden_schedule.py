"""The first 1,000 samples of a fixed mixture, pinned: the order must not move with numpy, Python
or platform upgrades (it comes from the project's own keyed permutation and integer quotas).

If a deliberate change to the sampler moves the order, regenerate the file with
`python tests/test_golden_schedule.py` and say so in the change: every resumed run moves with it.
"""

from __future__ import annotations

import sys
from fractions import Fraction
from pathlib import Path

import numpy as np

from lola_data.mixture.permutation import Permutation
from lola_data.mixture.schedule import Schedule

GOLDEN = Path(__file__).parent / "data" / "golden_schedule.txt"
WEIGHTS = [Fraction(30), Fraction(20), Fraction(15), Fraction("0.05"), Fraction(7)]
LENGTHS = [[40, 17, 93, 5], [120] * 3, [7, 8, 9, 10, 11, 12], [300], list(range(1, 30))]
SEED, BATCH = 7, 48


def _first_1000() -> np.ndarray:
    schedule = Schedule([np.array(x) for x in LENGTHS], [w / sum(WEIGHTS) for w in WEIGHTS], BATCH, SEED)
    rows = [schedule.rows(step) for step in range(-(-1000 // BATCH))]
    out = np.stack([np.concatenate([getattr(r, k) for r in rows]) for k in ("dataset", "episode", "frame")], 1)
    return out[:1000]


def test_first_1000_samples_match_the_pinned_order():
    want = np.loadtxt(GOLDEN, dtype=np.int64, comments="#")
    got = _first_1000()
    diff = np.nonzero((got != want).any(axis=1))[0]
    assert diff.size == 0, f"sample {diff[0]} is {got[diff[0]].tolist()}, pinned {want[diff[0]].tolist()}"


def test_permutation_values_are_pinned():
    assert Permutation(1000, (1, 2, 3)).apply(np.arange(8)).tolist() == [
        int(x) for x in GOLDEN.read_text().splitlines()[0].rsplit(":", 1)[1].split()]


if __name__ == "__main__":  # regenerate (see the module docstring)
    perm = " ".join(str(x) for x in Permutation(1000, (1, 2, 3)).apply(np.arange(8)))
    header = f"# permutation(1000, (1,2,3))[:8]: {perm}\n# dataset episode frame, samples 0..999\n"
    GOLDEN.write_text(header + "\n".join(" ".join(map(str, r)) for r in _first_1000()) + "\n")
    sys.exit(0)
