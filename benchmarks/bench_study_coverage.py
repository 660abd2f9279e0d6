"""Coverage of 95 % intervals of a mean at the sample sizes of a study: n = 5, 12, 30.

Run:  python benchmarks/bench_study_coverage.py [--trials N] [--resamples R] [--seed S]

For each distribution and n, ``trials`` samples are drawn; the share of intervals that contain
the true mean is the coverage (its Monte Carlo standard error is about 0.5 points at 2,000
trials). Three intervals are measured:

* ``t`` — the t-interval ``mean ± t₀.₉₇₅,ₙ₋₁ · sd/√n`` that ``tui-irl study report`` uses
  (:func:`tui_irl.analysis.study_report.t_interval`);
* ``bootstrap`` — the seeded percentile bootstrap that ``compare`` uses
  (:func:`tui_irl.analysis.stats.bootstrap_ci`, here with ``resamples`` resamples);
* ``BCa`` — scipy's bias-corrected and accelerated bootstrap (``scipy.stats.bootstrap``,
  ``resamples`` resamples), on the first ``--bca-trials`` samples only (it is slow).

Distributions, shaped like per-participant study metrics:

* ``normal`` — N(0.5, 0.1²), e.g. a success rate far from its bounds;
* ``success`` — the share of 30 episodes reaching the goal, each participant with their own
  chance p ~ Beta(6, 4) (bounded and discrete);
* ``skewed`` — lognormal(0, 0.75), e.g. mean response times;
* ``exponential`` — Exp(1), strongly skewed.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from scipy import stats

from tui_irl.analysis.stats import bootstrap_ci
from tui_irl.analysis.study_report import t_interval

DISTRIBUTIONS = {
    "normal": (lambda rng, n: rng.normal(0.5, 0.1, n), 0.5),
    "success": (lambda rng, n: rng.binomial(30, rng.beta(6, 4, n)) / 30, 0.6),
    "skewed": (lambda rng, n: rng.lognormal(0.0, 0.75, n), float(np.exp(0.75**2 / 2))),
    "exponential": (lambda rng, n: rng.exponential(1.0, n), 1.0),
}
SIZES = (5, 12, 30)


def coverage(draw, truth: float, n: int, trials: int, resamples: int, bca_trials: int,
             rng: np.random.Generator) -> tuple[float, float, float]:
    hits_t = hits_b = hits_bca = 0
    for trial in range(trials):
        x = draw(rng, n)
        lo, hi = t_interval(x)
        hits_t += lo <= truth <= hi
        lo, hi = bootstrap_ci(x, seed=trial, resamples=resamples)
        hits_b += lo <= truth <= hi
        if trial < bca_trials:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a degenerate resample (all equal) gives nan
                ci = stats.bootstrap((x,), np.mean, n_resamples=resamples, method="BCa",
                                     random_state=trial).confidence_interval
            hits_bca += ci.low <= truth <= ci.high
    return hits_t / trials, hits_b / trials, hits_bca / max(1, bca_trials)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--resamples", type=int, default=2000)
    ap.add_argument("--bca-trials", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    started = time.perf_counter()
    print(f"coverage of nominal 95 % intervals, {args.trials} trials each, BCa {args.bca_trials} "
          f"(bootstraps: {args.resamples} resamples)\n")
    print("| distribution | n | t-interval | percentile bootstrap | BCa bootstrap |")
    print("|---|---:|---:|---:|---:|")
    for name, (draw, truth) in DISTRIBUTIONS.items():
        for n in SIZES:
            t_cov, b_cov, bca_cov = coverage(draw, truth, n, args.trials, args.resamples, args.bca_trials, rng)
            print(f"| {name} | {n} | {100 * t_cov:.1f} % | {100 * b_cov:.1f} % | {100 * bca_cov:.1f} % |", flush=True)
    print(f"\n({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
