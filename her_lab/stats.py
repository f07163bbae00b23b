"""Statistics over training seeds, as "Deep RL at the Edge of the Statistical Precipice"
(Agarwal et al., 2021) recommends: the interquartile mean (IQM) and a 95% bootstrap
confidence interval over runs.

IQM is the mean of the middle half of the runs (25% trimmed from each end): less thrown
by one lucky or one failed seed than the mean, less coarse than the median with few runs.
With one task the paper's stratified bootstrap is the plain bootstrap over runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np
from scipy import stats as _scipy_stats


def iqm(values: Sequence[float] | np.ndarray, axis: int = -1) -> float | np.ndarray:
    """Interquartile mean: the mean of the values left after cutting 25% from each end."""
    out = _scipy_stats.trim_mean(np.asarray(values, dtype=np.float64), 0.25, axis=axis)
    return float(out) if np.ndim(out) == 0 else out


def bootstrap_ci(values: Sequence[float], confidence: float = 0.95, n_resamples: int = 10_000,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the IQM over runs (resampled with replacement).

    One run has no spread to resample: its interval is the value itself.
    """
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ValueError("no values: a confidence interval needs at least one run")
    if x.size == 1 or np.all(x == x[0]):
        return float(x[0]), float(x[0])
    result = _scipy_stats.bootstrap((x,), iqm, confidence_level=confidence, n_resamples=n_resamples,
                                    method="percentile", vectorized=True, rng=np.random.default_rng(seed))
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def steps_to_reach(rows: Sequence[dict], level: float, smooth: int = 3, key: str = "env_steps") -> float | None:
    """``key`` (env steps, or wall_time) at the first epoch whose test success over the last
    ``smooth`` epochs is >= ``level``; None if the run never gets there. One lucky epoch of 20
    test episodes does not count as reaching it. Counted in episodes (``test_successes`` of
    ``test_episodes``, as runs.read_run_metrics gives every row), the comparison is exact: 54
    of 60 is 0.9, however a float would round it."""
    if len(rows) < smooth:
        return None
    level_fraction = Fraction(str(level))
    for end in range(smooth, len(rows) + 1):
        window = rows[end - smooth:end]
        successes, episodes = _test_counts(window)
        if successes * level_fraction.denominator >= level_fraction.numerator * episodes:
            return float(rows[end - 1][key])
    return None


def _test_counts(rows: Sequence[dict]) -> tuple[Fraction, int]:
    """Successful and total test episodes of ``rows``. A row without counts (one built by hand,
    or read with runs.read_metrics) counts as one episode scoring its success rate, read as the
    nearest fraction of a few hundred episodes (float32's 0.8999999762 is 9/10)."""
    if all(_has_counts(r) for r in rows):
        return Fraction(sum(int(r["test_successes"]) for r in rows)), sum(int(r["test_episodes"]) for r in rows)
    return sum((Fraction(float(r["test_success"])).limit_denominator(1000) for r in rows), Fraction(0)), len(rows)


def _has_counts(row: dict) -> bool:
    count = row.get("test_successes")
    return count is not None and count == count  # (NaN: a row written before counts were kept)


def band_over_steps(curves: Sequence[Sequence[dict]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Median and interquartile band of test success over env steps, across runs.

    Uses the epochs every run has reached (a run still going shortens the curve).
    Returns (env_steps, median, q25, q75), each of shape (epochs,).
    """
    n = min(len(c) for c in curves)
    success = np.array([[r["test_success"] for r in c[:n]] for c in curves], dtype=np.float64)
    steps = np.array([r["env_steps"] for r in curves[0][:n]], dtype=np.float64)
    q25, median, q75 = np.percentile(success, [25, 50, 75], axis=0)
    return steps, median, q25, q75


__all__ = ["iqm", "bootstrap_ci", "steps_to_reach", "band_over_steps"]
