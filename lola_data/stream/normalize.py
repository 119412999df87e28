"""Per-dataset normalization of state and actions from the store's own stats.

Both modes are an affine map `(x - offset) / scale`:
  mean_std: offset = mean, scale = std                       (pi0, Octo)
  q01_q99:  offset = (q01 + q99) / 2, scale = (q99 - q01) / 2  (maps [q01, q99] onto [-1, 1])
Dimensions that never vary (scale below 1e-6) keep scale 1, so they stay finite and invertible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lola_data.errors import StoreError

_MIN_SCALE = 1e-6


@dataclass(frozen=True)
class Normalizer:
    offset: np.ndarray  # float32 [D]
    scale: np.ndarray  # float32 [D]

    @classmethod
    def from_stats(cls, stats: dict, mode: str, where: str) -> "Normalizer":
        try:
            if mode == "mean_std":
                offset, scale = np.asarray(stats["mean"]), np.asarray(stats["std"])
            elif mode == "q01_q99":
                lo, hi = np.asarray(stats["q01"]), np.asarray(stats["q99"])
                offset, scale = (lo + hi) / 2, (hi - lo) / 2
            else:
                raise StoreError(f"{where}: unknown normalization {mode!r}")
        except KeyError as exc:
            raise StoreError(f"{where}: stats have no {exc.args[0]!r} (needed by normalization {mode!r})") from exc
        scale = np.where(np.abs(scale) < _MIN_SCALE, 1.0, scale)
        return cls(offset.astype(np.float32).ravel(), scale.astype(np.float32).ravel())

    @classmethod
    def identity(cls, dim: int) -> "Normalizer":
        return cls(np.zeros(dim, np.float32), np.ones(dim, np.float32))

    def normalize(self, x: np.ndarray) -> np.ndarray:
        return (x - self.offset) / self.scale

    def denormalize(self, y: np.ndarray) -> np.ndarray:
        return y * self.scale + self.offset
