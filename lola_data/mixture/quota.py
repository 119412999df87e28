"""Exact per-global-batch dataset counts: the deficit rule with carry-over.

At global step s, dataset k is owed `p_k * B * (s + 1) - C_k(s)` samples, where C_k(s) is what
it was given before step s. Each dataset gets the floor of what it is owed and the leftover
slots go to the largest fractional parts (ties to the lower index). Running counts therefore
stay within about one sample of target for every dataset, however small, and every batch
holds exactly B samples. Plain largest-remainder on the cumulative totals is not used: it is
not house-monotone and can ask a step for a negative count.

Everything is integer arithmetic on the weights as exact fractions, so the counts are the
same on every machine. Counts before step s need the recurrence up to s; two things keep
that cheap: the schedule repeats with period `Q / gcd(Q, B)` steps whenever targets become
whole numbers at that step (checked, not assumed), and replays resume from memoized
checkpoints otherwise.
"""

from __future__ import annotations

from fractions import Fraction
from math import gcd, lcm
from typing import Sequence

import numpy as np

_MEMO_EVERY = 1024  # steps between memoized count vectors when the schedule is not periodic


class Quota:
    def __init__(self, weights: Sequence[Fraction | int | float | str], batch_size: int):
        fr = [Fraction(str(w)) if isinstance(w, float) else Fraction(w) for w in weights]
        if not fr or any(f <= 0 for f in fr):
            raise ValueError(f"weights must be positive, got {[float(f) for f in fr]}")
        if batch_size < 1:
            raise ValueError(f"batch size must be >= 1, got {batch_size}")
        denom = lcm(*(f.denominator for f in fr))
        q = [int(f * denom) for f in fr]
        g = gcd(*q)
        self.q = [x // g for x in q]  # integer weights: target fraction of dataset k is q[k] / Q
        self.Q = sum(self.q)
        self.B = batch_size
        self.period = self.Q // gcd(self.Q, self.B)
        self._memo: dict[int, list[int]] = {0: [0] * len(self.q)}
        self._periodic: bool | None = None
        self._last: tuple[int, list[int]] = (0, [0] * len(self.q))  # sequential reads advance from here

    @property
    def fractions(self) -> list[Fraction]:
        return [Fraction(x, self.Q) for x in self.q]

    def target(self, step: int) -> np.ndarray:
        """Ideal (fractional) counts of each dataset over the first `step` batches."""
        return np.array([x * self.B * step / self.Q for x in self.q])

    def _advance(self, counts: list[int], step: int) -> list[int]:
        """Counts issued at `step`, given `counts` issued before it."""
        owed = [max(0, x * self.B * (step + 1) - c * self.Q) for x, c in zip(self.q, counts)]
        n = [o // self.Q for o in owed]
        short = self.B - sum(n)
        if short > 0:
            order = sorted(range(len(n)), key=lambda k: (-(owed[k] % self.Q), k))
            for k in order[:short]:
                n[k] += 1
        while short < 0:  # only when some dataset ran ahead of target; take from the least owed
            k = min((k for k in range(len(n)) if n[k] > 0), key=lambda k: (owed[k] % self.Q, -k))
            n[k] -= 1
            short += 1
        return n

    def _replay(self, step: int) -> list[int]:
        base = max(s for s in self._memo if s <= step)
        counts = list(self._memo[base])
        if base < self._last[0] <= step:
            base, counts = self._last[0], list(self._last[1])
        for s in range(base, step):
            counts = [c + n for c, n in zip(counts, self._advance(counts, s))]
            if (s + 1) % _MEMO_EVERY == 0:
                self._memo[s + 1] = list(counts)
        self._last = (step, list(counts))
        return counts

    def _is_periodic(self) -> bool:
        if self._periodic is None:
            whole = [x * self.B * self.period // self.Q for x in self.q]
            self._periodic = self.period <= 1 << 20 and self._replay(self.period) == whole
        return self._periodic

    def counts_before(self, step: int) -> np.ndarray:
        """int64 [K]: samples of each dataset in global batches 0 .. step-1."""
        if step < 0:
            raise ValueError(f"step must be >= 0, got {step}")
        if step > self.period and self._is_periodic():
            cycles, rest = divmod(step, self.period)
            per_cycle = np.array([x * self.B * self.period // self.Q for x in self.q], dtype=np.int64)
            return cycles * per_cycle + np.array(self._replay(rest), dtype=np.int64)
        return np.array(self._replay(step), dtype=np.int64)

    def step_counts(self, step: int) -> np.ndarray:
        """int64 [K]: samples of each dataset in global batch `step` (they sum to B)."""
        before = self.counts_before(step)
        return np.array(self._advance(before.tolist(), step), dtype=np.int64)
