"""Agent-steps per second of the vectorised many-seed engine against the Gymnasium tutorial loop.

Run:  python benchmarks/bench_sweep.py [--seeds N] [--episodes E] [--rounds R] [--tutorial-steps N]

Both run in this one process, in interleaved rounds (the machine is shared and noisy, so only
ratios measured side by side mean much); the median of the rounds is reported.

* tutorial — the Gymnasium tutorial's tabular Q-learning on FrozenLake 4×4 (``tutorial_loop`` of
  ``bench_loop.py``): one agent, one step at a time.
* batch — ``tui_irl.session.batch.run_batch`` training ``--seeds`` agents for ``--episodes``
  episodes each on the ``paper-q`` preset, teacher ``none``. Its rate is the decisions made,
  summed over the agents, over the whole call's wall time (set-up and result included).

The ratio compares one agent-step of the batch with one step of the tutorial loop.

Target: batch ≥ 50× the tutorial loop per agent-step where it can be while each agent stays its
seed's session, number for number (that equality comes first).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

from tui_irl.session import SessionConfig, preset_values
from tui_irl.session.batch import run_batch

sys.path.insert(0, str(Path(__file__).parent))
from bench_loop import tutorial_loop  # noqa: E402

TARGET = 50.0


def batch_rate(n_seeds: int, episodes: int, round_: int) -> float:
    """Agent-steps per second of one ``run_batch`` call on the paper-q preset, teacher none."""
    values = preset_values("paper-q")
    values["episodes"] = episodes
    config = SessionConfig(**values, teacher="none", seed=round_)
    result = run_batch(config, range(n_seeds))
    return result.agent_steps / result.wall_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1000, help="agents in the batch")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per agent")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (median reported)")
    parser.add_argument("--tutorial-steps", type=int, default=200_000, help="tutorial loop steps per round")
    args = parser.parse_args()
    tutorial: list[float] = []
    batch: list[float] = []
    for i in range(args.rounds):
        tutorial.append(tutorial_loop(args.tutorial_steps))
        batch.append(batch_rate(args.seeds, args.episodes, i))
    base = statistics.median(tutorial)
    rate = statistics.median(batch)
    ratio = rate / base
    print(f"{args.seeds:,} seeds x {args.episodes} episodes (paper-q, teacher none) vs "
          f"{args.tutorial_steps:,} tutorial steps, {args.rounds} rounds, medians")
    print(f"{'loop':<20} {'steps/s':>12} {'ratio':>8}  target")
    print(f"{'tutorial':<20} {base:>12,.0f} {1.0:>7.2f}x")
    verdict = "met" if ratio >= TARGET else "NOT met"
    print(f"{'batch (agent-steps)':<20} {rate:>12,.0f} {ratio:>7.2f}x  >= {TARGET:.0f}x  {verdict}")


if __name__ == "__main__":
    main()
