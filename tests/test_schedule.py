"""Index -> anchor schedule: permutation, per-pass coverage, determinism, ranks, resume."""

import numpy as np
import pytest

from lola_data.mixture.anchors import Anchors
from lola_data.mixture.permutation import Permutation
from lola_data.mixture.schedule import Schedule

LENGTHS = [np.array([30, 5, 12, 20]), np.array([8, 25]), np.array([3])]
WEIGHTS = [5, 3, 1]


@pytest.mark.parametrize("n", [1, 2, 3, 7, 64, 1000, 4097])
def test_permutation_is_a_bijection(n):
    p = Permutation(n, (1, 2))
    assert sorted(p.apply(np.arange(n)).tolist()) == list(range(n))


def test_permutation_depends_on_its_key_and_only_on_it():
    a, b = Permutation(1000, (0, 1)), Permutation(1000, (0, 2))
    assert (a.apply(np.arange(1000)) == Permutation(1000, (0, 1)).apply(np.arange(1000))).all()
    assert (a.apply(np.arange(1000)) != b.apply(np.arange(1000))).mean() > 0.9


def test_each_pass_visits_every_anchor_once_in_a_new_order():
    a = Anchors(LENGTHS[0], (7, 0))
    f = a.frames
    passes = [a.locate(np.arange(p * f, (p + 1) * f)) for p in range(2)]
    for e, t in passes:
        assert sorted(zip(e.tolist(), t.tolist())) == [(i, j) for i, n in enumerate(LENGTHS[0]) for j in range(n)]
    assert (passes[0][0] != passes[1][0]).any() or (passes[0][1] != passes[1][1]).any()


def _sequence(seed, steps=30, batch=12):
    s = Schedule(LENGTHS, WEIGHTS, batch, seed)
    rows = [s.rows(k) for k in range(steps)]
    return np.stack([np.concatenate([getattr(r, f) for r in rows]) for f in ("dataset", "episode", "frame")])


def test_same_seed_same_stream_other_seed_other_stream():
    assert (_sequence(1) == _sequence(1)).all()
    assert (_sequence(1) != _sequence(2)).any()


def test_a_fresh_schedule_at_step_k_continues_the_uninterrupted_one():
    full = Schedule(LENGTHS, WEIGHTS, 12, 5)
    expected = [full.rows(k) for k in range(40)]
    resumed = Schedule(LENGTHS, WEIGHTS, 12, 5)
    for k in range(23, 40):
        got = resumed.rows(k)
        for f in ("global_index", "dataset", "episode", "frame"):
            assert (getattr(got, f) == getattr(expected[k], f)).all()


@pytest.mark.parametrize("world", [1, 2, 3, 4, 6, 12])
def test_rank_slices_concatenate_to_the_global_batch(world):
    s = Schedule(LENGTHS, WEIGHTS, 12, 0)
    for step in (0, 9):
        whole = s.rows(step)
        parts = [s.rows(step, r, world) for r in range(world)]
        for f in ("global_index", "dataset", "episode", "frame"):
            assert (np.concatenate([getattr(p, f) for p in parts]) == getattr(whole, f)).all()


def test_sample_by_global_index_matches_the_batches():
    s = Schedule(LENGTHS, WEIGHTS, 12, 0)
    r = s.rows(4)
    for pos in (0, 5, 11):
        assert s.sample(int(r.global_index[pos])) == (int(r.dataset[pos]), int(r.episode[pos]), int(r.frame[pos]))


def test_world_size_must_divide_the_global_batch():
    with pytest.raises(ValueError, match="does not divide"):
        Schedule(LENGTHS, WEIGHTS, 12, 0).rows(0, 0, 5)
