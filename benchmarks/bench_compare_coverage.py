"""Coverage of the 95 % intervals ``compare`` gives, at the group sizes it meets: n = 2 to 100.

Run:  python benchmarks/bench_compare_coverage.py [--trials N] [--resamples R] [--seed S]

For each distribution and n, ``trials`` samples are drawn and summarised by
:func:`tui_irl.analysis.stats.describe` — the t-interval below 30 runs, the seeded percentile
bootstrap (``resamples`` resamples) from 30 on — and, for comparison, by the percentile bootstrap
at every n (:func:`tui_irl.analysis.stats.bootstrap_ci`, what ``compare`` gave at every n before).
The share of intervals that contain the true mean is the coverage; its Monte Carlo standard
error is about 0.5 points at 2,000 trials. The distributions are ``bench_study_coverage.py``'s:
``normal`` N(0.5, 0.1²), ``success`` (the share of 30 episodes reaching the goal, p ~ Beta(6, 4)),
``skewed`` lognormal(0, 0.75), ``exponential`` Exp(1).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from bench_study_coverage import DISTRIBUTIONS  # the same shapes of per-run values

from tui_irl.analysis.stats import bootstrap_ci, describe

SIZES = (2, 3, 5, 10, 29, 30, 100)


def coverage(draw, truth: float, n: int, trials: int, resamples: int,
             rng: np.random.Generator) -> tuple[str, float, float]:
    """The method ``describe`` uses at ``n``, its coverage, and the percentile bootstrap's."""
    hits = hits_b = 0
    method = ""
    for trial in range(trials):
        x = draw(rng, n)
        st = describe(x, seed=trial, resamples=resamples)
        method = st.interval or ""
        hits += st.ci_low <= truth <= st.ci_high
        lo, hi = bootstrap_ci(x, seed=trial, resamples=resamples)
        hits_b += lo <= truth <= hi
    return method, hits / trials, hits_b / trials


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--resamples", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    started = time.perf_counter()
    lines = [f"coverage of nominal 95 % intervals, {args.trials} trials each (bootstraps: {args.resamples} "
             "resamples)", "", "| distribution | n | compare's method | its coverage | percentile bootstrap |",
             "|---|---:|---|---:|---:|"]
    print("\n".join(lines), flush=True)
    for (name, (draw, truth)), n in ((d, n) for d in DISTRIBUTIONS.items() for n in SIZES):
        found = coverage(draw, truth, n, args.trials, args.resamples, rng)
        print(f"| {name} | {n} | {found[0]} | {100 * found[1]:.1f} % | {100 * found[2]:.1f} % |", flush=True)
    print(f"\n({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
