"""Statistics across runs: mean, standard deviation, a seeded bootstrap CI, the IQM."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BOOTSTRAP_RESAMPLES = 10_000
"""Resamples of the percentile bootstrap."""
BOOTSTRAP_BLOCK = 1 << 22
"""Resampled values drawn at once (32 MiB of indices): the bootstrap's memory is bounded whatever
the number of runs. Up to 419 runs, all 10,000 resamples come from one draw."""
IQM_MIN_RUNS = 5
"""The interquartile mean is given from this many runs on."""


@dataclass(frozen=True)
class Stat:
    """A metric summarised over the runs of a group."""

    n: int
    mean: float
    std: float
    """Sample standard deviation (ddof 1; 0 for a single run)."""
    ci_low: float
    ci_high: float
    """The 95 % percentile-bootstrap confidence interval of the mean (the mean itself for n = 1)."""
    iqm: float | None
    """The interquartile mean (the mean of the middle half), from :data:`IQM_MIN_RUNS` runs."""

    def as_dict(self) -> dict:
        return {"n": self.n, "mean": self.mean, "std": self.std, "ci_low": self.ci_low,
                "ci_high": self.ci_high, "iqm": self.iqm}


def iqm(values) -> float:
    """The interquartile mean: the mean of the sorted values with a quarter cut from each end.

    ``int(n / 4)`` values are cut from each end, as ``scipy.stats.trim_mean(x, 0.25)`` does and
    as Agarwal et al. (2021, "Deep RL at the edge of the statistical precipice") use it.
    """
    x = np.sort(np.asarray(values, dtype=float))
    n = x.size
    if n == 0:
        raise ValueError("iqm of no values")
    cut = int(0.25 * n)
    return float(x[cut : n - cut].mean())


def bootstrap_ci(values, *, seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES,
                 level: float = 0.95) -> tuple[float, float]:
    """The percentile-bootstrap confidence interval of the mean, from a seeded generator."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("bootstrap of no values")
    if x.size == 1:
        return float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    rows = max(1, BOOTSTRAP_BLOCK // x.size)
    means = np.concatenate([x[rng.integers(0, x.size, size=(min(rows, resamples - i), x.size))].mean(axis=1)
                            for i in range(0, resamples, rows)])
    alpha = (1.0 - level) / 2
    lo, hi = np.quantile(means, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def describe(values, *, seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES) -> Stat:
    """Summarise one metric of a group's runs."""
    x = np.asarray(values, dtype=float)
    n = int(x.size)
    lo, hi = bootstrap_ci(x, seed=seed, resamples=resamples)
    return Stat(
        n=n,
        mean=float(x.mean()),
        std=float(x.std(ddof=1)) if n > 1 else 0.0,
        ci_low=lo,
        ci_high=hi,
        iqm=iqm(x) if n >= IQM_MIN_RUNS else None,
    )
