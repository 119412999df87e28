"""The carry-over quota: exact per-batch counts for the paper's 27-way mixture."""

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from lola_data.mixture.quota import Quota
from lola_data.mixture.spec import load_spec

PRETRAIN = Path(__file__).parents[1] / "mixtures" / "pretrain.yaml"


def paper_weights() -> list[float]:
    return [d.weight for d in load_spec(PRETRAIN).datasets]


@pytest.mark.parametrize("batch", [1280, 256, 100])
def test_running_counts_stay_within_1_5_samples_of_target_over_100k_samples(batch):
    w = paper_weights()
    assert len(w) == 27 and max(w) == 14.4 and min(w) == 0.05
    q = Quota(w, batch)
    counts = np.zeros(27, np.int64)
    steps = -(-100_000 // batch)
    worst = 0.0
    for s in range(steps):
        n = q.step_counts(s)
        assert n.sum() == batch and (n >= 0).all()
        counts += n
        worst = max(worst, float(np.abs(counts - q.target(s + 1)).max()))
    assert worst <= 1.5, worst
    # the 0.05% datasets are not starved: each got its share of 100k samples to within one sample
    share = np.array([Fraction(str(x)) / Fraction(str(sum(Fraction(str(v)) for v in w))) for x in w], dtype=float)
    assert np.all(np.abs(counts - share * steps * batch) <= 1.5)


def test_counts_before_agrees_whether_replayed_or_taken_from_the_period():
    w = paper_weights()
    q = Quota(w, 1280)
    replay = Quota(w, 1280)
    replay._periodic = False  # force the plain recurrence
    assert q.period < 5000
    for step in (0, 1, q.period - 1, q.period, q.period + 1, 3 * q.period + 17):
        assert (q.counts_before(step) == replay.counts_before(step)).all(), step


def test_step_counts_are_a_pure_function_of_the_step():
    w = paper_weights()
    forward = [Quota(w, 64).step_counts(s) for s in range(50)]
    q = Quota(w, 64)
    backward = [q.step_counts(s) for s in reversed(range(50))][::-1]
    assert all((a == b).all() for a, b in zip(forward, backward))


def test_tiny_dataset_appears_at_its_rate_not_never():
    q = Quota([999, 1], 100)  # 0.1% of a batch of 100: once every 10 batches
    seen = [int(q.step_counts(s)[1]) for s in range(100)]
    assert sum(seen) == 10 and max(seen) == 1


@pytest.mark.parametrize("weights,batch", [([1, 0], 8), ([1, -2], 8), ([], 8), ([1], 0)])
def test_bad_weights_are_rejected(weights, batch):
    with pytest.raises(ValueError):
        Quota(weights, batch)
