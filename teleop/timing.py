"""Achieved loop rates and jitter from the times each loop iteration actually ran."""

from __future__ import annotations

import numpy as np


def loop_stats(times_s: list[float], nominal_hz: float) -> dict:
    """Rate and period jitter of a loop from the times its iterations started (seconds)."""
    t = np.asarray(times_s, float)
    if len(t) < 2:
        return {"nominal_hz": nominal_hz, "iterations": int(len(t)), "achieved_hz": None, "jitter_ms_std": None,
                "jitter_ms_max": None}
    periods = np.diff(t)
    err = periods - 1.0 / nominal_hz
    return {"nominal_hz": nominal_hz, "iterations": int(len(t)),
            "achieved_hz": round(float((len(t) - 1) / (t[-1] - t[0])), 3),
            "jitter_ms_std": round(float(periods.std() * 1e3), 4),
            "jitter_ms_max": round(float(np.abs(err).max() * 1e3), 4)}


def compute_stats(durations_s: list[float], period_s: float) -> dict:
    """How long the work of each iteration took, against the period it has."""
    d = np.asarray(durations_s, float) * 1e3
    if not len(d):
        return {"p50_ms": None, "p99_ms": None, "max_ms": None, "overruns": 0}
    return {"p50_ms": round(float(np.percentile(d, 50)), 4), "p99_ms": round(float(np.percentile(d, 99)), 4),
            "max_ms": round(float(d.max()), 4), "overruns": int((d > period_s * 1e3).sum())}
