"""A seeded permutation of range(n) with random access and O(1) memory.

`Permutation(n, key).apply(i)` maps positions to a shuffled order without materializing an
n-sized array, so a dataset of 60M frames costs nothing to shuffle and a resume at any
position is immediate. It is a 4-round Feistel network on the smallest even-bit domain that
covers n, with cycle-walking to stay inside [0, n) (the construction behind
`tf.random_index_shuffle`). Pure integer arithmetic and keys from a hash: identical on every
platform and every numpy version.
"""

from __future__ import annotations

import hashlib

import numpy as np

_ROUNDS = 4
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finalizer on uint64 arrays (multiplication wraps mod 2^64)."""
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


def round_keys(key: tuple[int, ...]) -> np.ndarray:
    """The Feistel round keys of a key tuple: BLAKE2b of its decimal text, so they never depend
    on a library's random stream (numpy promises no stream stability across versions)."""
    digest = hashlib.blake2b(",".join(str(int(k)) for k in key).encode(), digest_size=8 * _ROUNDS).digest()
    return np.frombuffer(digest, dtype="<u8").astype(np.uint64)


class Permutation:
    def __init__(self, n: int, key: tuple[int, ...]):
        if n < 1:
            raise ValueError(f"cannot permute an empty range (n={n})")
        self.n = n
        self.half = max(1, ((n - 1).bit_length() + 1) // 2)  # bits per Feistel half
        self._mask = np.uint64((1 << self.half) - 1)
        self._keys = round_keys(key)

    def _encrypt(self, x: np.ndarray) -> np.ndarray:
        h = np.uint64(self.half)
        left, right = x >> h, x & self._mask
        for k in self._keys:
            left, right = right, left ^ (_mix(right ^ k) & self._mask)
        return (left << h) | right

    def apply(self, positions: np.ndarray | int) -> np.ndarray:
        """The permuted value of each position (positions in [0, n))."""
        x = np.atleast_1d(np.asarray(positions, dtype=np.int64))
        if x.size and (x.min() < 0 or x.max() >= self.n):
            raise ValueError(f"positions must lie in [0, {self.n})")
        y = self._encrypt(x.astype(np.uint64))
        out = y >= np.uint64(self.n)
        while out.any():  # cycle-walk: at most ~4 rounds expected since the domain is < 4n
            y[out] = self._encrypt(y[out])
            out = y >= np.uint64(self.n)
        return y.astype(np.int64)
