"""The study report's tests, written out so that their results cannot drift with scipy's defaults.

* :func:`exact_differences` and :func:`exact_units` — differences (and values) as whole
  multiples of one quantum (:data:`SIGNIFICANT_DIGITS` significant digits of the largest
  magnitude), so that differences of rates such as ``3/30 − 6/30``, which floating point makes
  ``0.09999999999999998`` or ``0.10000000000000003``, tie exactly where they are equal;
* :func:`signed_rank` — the Wilcoxon signed-rank test, two-sided, zero differences dropped
  (Wilcoxon's "wilcox" zero method), tied magnitudes given their mean rank: the exact null
  distribution (every sign pattern equally likely, by dynamic programming over the doubled
  ranks, which are whole numbers even with ties) up to :data:`EXACT_MAX_N` differences, the
  normal approximation with tie and continuity correction above;
* :func:`paired_t` — the paired t-test (``t = mean / (sd / √n)``, ``2 · t.sf(|t|, n − 1)``);
* :func:`dz_interval` — the confidence interval of Cohen's d_z by the normal approximation of its
  standard error, ``√((1 + d_z²/2) / n)``;
* :func:`friedman` — the Friedman test, chi-square approximation with df = k − 1, ties
  corrected;
* :func:`adjust` — Holm's step-down or Bonferroni's correction of a family of p-values.

scipy is used only for the t, chi-square and normal distributions, whose results are the same
across its versions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from scipy import stats

SIGNIFICANT_DIGITS = 12
"""Values are compared at this many significant digits of the largest magnitude among them."""
EXACT_MAX_N = 300
"""Up to this many non-zero differences, the signed-rank p-value is exact."""
CORRECTIONS = ("holm", "bonferroni", "none")
WILCOXON_METHOD = (f"Wilcoxon signed-rank, two-sided, zero differences dropped, ties at their mean rank; "
                   f"exact null distribution up to n = {EXACT_MAX_N}, normal approximation with tie and "
                   "continuity correction above")
T_METHOD = "paired t-test, two-sided"
DZ_METHOD = "normal approximation, SE = √((1 + d_z²/2) / n)"
FRIEDMAN_METHOD = "Friedman test, chi-square approximation (df = k − 1), ties corrected"


def quantum(values) -> float:
    """``10 ** (e − SIGNIFICANT_DIGITS + 1)``, ``e`` the decimal exponent of the largest magnitude (1 if all are 0).

    Raises:
        ValueError: if a value is not finite.
    """
    x = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(x)):
        raise ValueError("values must be finite")
    top = float(np.max(np.abs(x))) if x.size else 0.0
    if top == 0.0:
        return 1.0
    return max(10.0 ** (math.floor(math.log10(top)) - SIGNIFICANT_DIGITS + 1), math.ulp(0.0))  # subnormals


def exact_units(values) -> tuple[np.ndarray, float]:
    """``values`` as whole multiples of their :func:`quantum`, and the quantum.

    Every value keeps 12 significant digits of the largest; values closer than that are equal.
    """
    q = quantum(values)
    return np.rint(np.asarray(values, dtype=float) / q).astype(np.int64), q


def exact_differences(x, y) -> tuple[np.ndarray, float]:
    """``x − y`` as whole multiples of the quantum of ``x`` and ``y`` together, and the quantum.

    The difference is rounded, not its terms: ``7/30 − 2/30`` and ``8/30 − 3/30`` are both
    ``1/6`` to the last digit kept, whatever floating point made of each term.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    q = quantum(np.concatenate([x, y]))
    return np.rint(x / q - y / q).astype(np.int64), q  # x − y itself could overflow


def doubled_ranks(values) -> np.ndarray:
    """Twice the ranks of ``values`` (1 for the smallest), ties at their mean: whole numbers."""
    a = np.asarray(values)
    order = np.argsort(a, kind="stable")
    ordered = a[order]
    starts = np.flatnonzero(np.r_[True, ordered[1:] != ordered[:-1]])
    ends = np.r_[starts[1:], a.size]
    out = np.empty(a.size, dtype=np.int64)
    out[order] = np.repeat(starts + 1 + ends, ends - starts)  # first rank + last rank of each tie group
    return out


def _tie_sizes(values) -> np.ndarray:
    _, counts = np.unique(np.asarray(values), return_counts=True)
    return counts.astype(np.int64)


@dataclass(frozen=True)
class SignedRank:
    """A signed-rank test of paired differences."""

    n: int
    """Non-zero differences."""
    w_plus: float
    """Sum of the ranks of the positive differences."""
    p: float
    method: str
    """``exact`` or ``normal``."""


def signed_rank_null(doubled) -> np.ndarray:
    """Probabilities of each sum of the positive signs' doubled ranks (0 to their total).

    Each difference is positive or negative with probability ½, independently: the distribution
    is built one rank at a time, ``P'(s) = ½ P(s) + ½ P(s − r)``.
    """
    ranks = [int(v) for v in doubled]
    dist = np.zeros(sum(ranks) + 1)
    dist[0] = 1.0
    reach = 0
    for r in ranks:
        shifted = dist[: reach + 1].copy()
        dist[: reach + 1] *= 0.5
        dist[r : r + reach + 1] += 0.5 * shifted
        reach += r
    return dist


def signed_rank(diff_units) -> SignedRank | None:
    """The two-sided Wilcoxon signed-rank test of whole-number differences (None if all are 0)."""
    d = np.asarray(diff_units, dtype=np.int64)
    d = d[d != 0]
    n = int(d.size)
    if n == 0:
        return None
    doubled = doubled_ranks(np.abs(d))
    t = int(doubled[d > 0].sum())
    total = n * (n + 1)
    if n <= EXACT_MAX_N:
        dist = signed_rank_null(doubled)
        lower, upper = math.fsum(dist[: t + 1]), math.fsum(dist[t:])
        return SignedRank(n, t / 2, min(1.0, 2.0 * min(lower, upper)), "exact")
    ties = _tie_sizes(np.abs(d))
    var = n * (n + 1) * (2 * n + 1) / 24 - float(np.sum(ties**3 - ties)) / 48
    excess = max(abs(t / 2 - total / 4) - 0.5, 0.0)
    p = math.erfc(excess / math.sqrt(var) / math.sqrt(2)) if var > 0 else 1.0
    return SignedRank(n, t / 2, min(1.0, p), "normal")


def paired_t(diffs) -> tuple[float, float] | None:
    """``(t, p)`` of the two-sided paired t-test of ``diffs`` (None below 2 or with sd 0)."""
    d = np.asarray(diffs, dtype=float)
    if d.size < 2:
        return None
    sd = float(d.std(ddof=1))
    if not sd > 0:
        return None
    t = float(d.mean()) / (sd / math.sqrt(d.size))
    return t, float(min(1.0, 2.0 * stats.t.sf(abs(t), d.size - 1)))


def dz_interval(dz: float, n: int, level: float = 0.95) -> tuple[float, float] | None:
    """The interval ``d_z ± z · SE`` of Cohen's d_z from ``n`` differences (None below 2).

    ``SE = √((1 + d_z² / 2) / n)``, the large-sample standard error of d_z; ``z`` the normal
    quantile of ``level`` (1.96 for 95 %).
    """
    if n < 2 or not math.isfinite(dz):
        return None
    z = float(stats.norm.ppf(0.5 + level / 2))
    half = z * math.sqrt((1 + dz * dz / 2) / n)
    return dz - half, dz + half


@dataclass(frozen=True)
class Omnibus:
    """A Friedman test of ``k`` related samples."""

    n: int
    k: int
    chi2: float
    df: int
    p: float


def friedman(units) -> Omnibus | None:
    """The Friedman test of an ``n × k`` table of whole numbers (a row per participant).

    ``chi² = (12 / (n k (k+1)) · Σ R_j² − 3 n (k+1)) / C`` with the column rank sums ``R_j``
    and the tie correction ``C = 1 − Σ (t³ − t) / (n k (k² − 1))``, computed in exact fractions;
    ``p = P(χ²_{k−1} ≥ chi²)``. None for fewer than 2 rows or columns, or every row tied.
    """
    table = np.asarray(units, dtype=np.int64)
    if table.ndim != 2 or table.shape[0] < 2 or table.shape[1] < 2:
        return None
    n, k = table.shape
    sums = np.zeros(k, dtype=np.int64)
    tie_term = 0
    for row in table:
        sums += doubled_ranks(row)
        ties = _tie_sizes(row)
        tie_term += int(np.sum(ties**3 - ties))
    correction = 1 - Fraction(tie_term, n * k * (k * k - 1))
    if correction == 0:
        return None
    squares = sum(int(s) ** 2 for s in sums)  # Σ (2 R_j)²
    chi2 = (Fraction(3 * squares, n * k * (k + 1)) - 3 * n * (k + 1)) / correction
    value = float(chi2)
    return Omnibus(n, k, value, k - 1, float(stats.chi2.sf(value, k - 1)))


def adjust(pvalues: list[float | None], method: str) -> list[float | None]:
    """The p-values corrected for their family (the tests done: None stays None).

    ``holm``: Holm's step-down, ``min(1, max_{j≤i} (m − j + 1) p_(j))``; ``bonferroni``:
    ``min(1, m p)``; ``none``: as they are.
    """
    if method not in CORRECTIONS:
        raise ValueError(f"correction must be one of {', '.join(CORRECTIONS)}, not {method!r}")
    done = [(p, i) for i, p in enumerate(pvalues) if p is not None]
    m = len(done)
    out: list[float | None] = list(pvalues)
    if method == "none" or m == 0:
        return out
    if method == "bonferroni":
        return [None if p is None else min(1.0, m * p) for p in pvalues]
    running = 0.0
    for j, (p, i) in enumerate(sorted(done)):
        running = max(running, min(1.0, (m - j) * p))
        out[i] = running
    return out
