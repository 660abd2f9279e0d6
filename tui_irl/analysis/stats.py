"""Statistics across runs: mean, standard deviation, a 95 % interval of the mean, the IQM.

The interval depends on the number of runs (:func:`interval`): none for one run, the t-interval
``mean ± t₀.₉₇₅,ₙ₋₁ · sd/√n`` below :data:`BOOTSTRAP_MIN_RUNS` (30) runs, and a seeded
percentile bootstrap from there on. A percentile bootstrap is too narrow with few runs — at
n = 2 it is the range of the data and covers the mean about half the time, at n = 5 about 84 %
of the time — while the t-interval keeps close to 95 % there for roughly normal values.
Every :class:`Stat` names the method its interval came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LEVEL = 0.95
"""The confidence level of every interval."""
BOOTSTRAP_RESAMPLES = 10_000
"""Resamples of the percentile bootstrap."""
BOOTSTRAP_BLOCK = 1 << 22
"""Resampled values drawn at once (32 MiB of indices): the bootstrap's memory is bounded whatever
the number of runs. Up to 419 runs, all 10,000 resamples come from one draw."""
BOOTSTRAP_MIN_RUNS = 30
"""From this many runs on the interval is the percentile bootstrap; below, the t-interval."""
IQM_MIN_RUNS = 5
"""The interquartile mean is given from this many runs on."""

T_INTERVAL = "t"
"""Method name of the t-interval (in :attr:`Stat.interval`, the CSV and the JSON)."""
BOOTSTRAP = "bootstrap"
"""Method name of the seeded percentile bootstrap."""
METHOD_LABELS = {T_INTERVAL: "t-interval", BOOTSTRAP: "percentile bootstrap"}
"""How a table names each method."""


@dataclass(frozen=True)
class Stat:
    """A metric summarised over the runs of a group."""

    n: int
    mean: float
    std: float
    """Sample standard deviation (ddof 1; 0 for a single run)."""
    ci_low: float | None
    ci_high: float | None
    """The 95 % confidence interval of the mean (None for a single run): see :attr:`interval`."""
    iqm: float | None
    """The interquartile mean (the mean of the middle half), from :data:`IQM_MIN_RUNS` runs."""
    interval: str | None = None
    """The interval's method: :data:`T_INTERVAL` below :data:`BOOTSTRAP_MIN_RUNS` runs,
    :data:`BOOTSTRAP` from there on, None for a single run (no interval)."""

    @property
    def ci(self) -> tuple[float, float] | None:
        """The confidence interval as ``(low, high)``, None for a single run."""
        if self.ci_low is None or self.ci_high is None:
            return None
        return self.ci_low, self.ci_high

    def as_dict(self) -> dict:
        return {"n": self.n, "mean": self.mean, "std": self.std, "interval": self.interval,
                "ci_low": self.ci_low, "ci_high": self.ci_high, "iqm": self.iqm}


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
                 level: float = LEVEL) -> tuple[float, float]:
    """The percentile-bootstrap confidence interval of the mean, from a seeded generator.

    Too narrow for few values (see the module docstring); :func:`interval` uses it from
    :data:`BOOTSTRAP_MIN_RUNS` values on.
    """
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


def t_ci(values, level: float = LEVEL) -> tuple[float, float]:
    """The t-interval of the mean: ``mean ± t(1 − (1 − level)/2, n − 1) · sd / √n``.

    Raises:
        ValueError: for fewer than two values.
    """
    from scipy.special import stdtrit  # the t quantile; scipy.stats takes seconds to load

    x = np.asarray(values, dtype=float)
    if x.size < 2:
        raise ValueError("a t-interval needs two values or more")
    mean, sd = float(x.mean()), float(x.std(ddof=1))
    half = float(stdtrit(x.size - 1, 0.5 + level / 2)) * sd / math.sqrt(x.size)
    return mean - half, mean + half


def method(n: int) -> str | None:
    """The interval's method for ``n`` values.

    None for fewer than two (no interval), the t-interval (:data:`T_INTERVAL`) below
    :data:`BOOTSTRAP_MIN_RUNS`, else the percentile bootstrap (:data:`BOOTSTRAP`).
    """
    if n < 2:
        return None
    return T_INTERVAL if n < BOOTSTRAP_MIN_RUNS else BOOTSTRAP


def interval(values, *, seed: int = 0,
             resamples: int = BOOTSTRAP_RESAMPLES) -> tuple[str, float, float] | None:
    """The 95 % interval of the mean that suits the number of values, with its method's name.

    The method is :func:`method`'s; None for one value.
    """
    x = np.asarray(values, dtype=float)
    name = method(int(x.size))
    if name is None:
        return None
    if name == T_INTERVAL:
        return (name, *t_ci(x))
    return (name, *bootstrap_ci(x, seed=seed, resamples=resamples))


def describe(values, *, seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES) -> Stat:
    """Summarise one metric of a group's runs (``seed`` and ``resamples``: the bootstrap's)."""
    x = np.asarray(values, dtype=float)
    n = int(x.size)
    ci = interval(x, seed=seed, resamples=resamples)
    return Stat(
        n=n,
        mean=float(x.mean()),
        std=float(x.std(ddof=1)) if n > 1 else 0.0,
        ci_low=None if ci is None else ci[1],
        ci_high=None if ci is None else ci[2],
        iqm=iqm(x) if n >= IQM_MIN_RUNS else None,
        interval=None if ci is None else ci[0],
    )
