"""Steps per second of the headless session loop against the canonical Gymnasium tutorial loop.

Run:  python benchmarks/bench_loop.py [--steps N] [--rounds R]

All loops run in this one process, in interleaved rounds (the machine is shared and noisy, so
only ratios measured side by side mean much); the median of the rounds is reported.

* tutorial — the Gymnasium tutorial's tabular Q-learning: ``gym.make("FrozenLake-v1", map_name=
  "4x4", is_slippery=False)``, a numpy Q-table, ε-greedy with ``action_space.sample()`` and
  ``np.argmax``, the ``q[s, a] += α(...)`` update. It logs nothing.
* bare — a hand-written 4×4 grid with a list-of-lists Q-table and ``random.random``: about the
  ceiling for one tabular agent in pure Python (for context; no target).
* session, no log — ``tui_irl`` ``Session.teacher_step()`` on the default layout (the paper-q
  preset), teacher ``none``, no sink, undo off.
* session, full log — the same, writing the JSON Lines session log (schema 2, hash-chained,
  formatted in this process and written in batches of at most about a millisecond).

Targets ("One declaration, one rulebook"): session without log ≥ 2× the tutorial loop; with the
full log ≥ 1× (never slower than the tutorial loop, which logs nothing). The loop is plain code
that uses the environment and the agent through their public methods only; bulk work is the
vectorised engine's (``bench_sweep.py``).

``--without-chain`` adds a row for comparison only: the full log with every SHA-256 call of the
hash chain replaced by a constant digest (the log it writes does not verify; no mode of the
tool writes such a log). It shows what the chain costs and what the rest of the log costs.
"""

from __future__ import annotations

import argparse
import random
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from tui_irl.session import Session, SessionConfig, logline, open_log


def tutorial_loop(n_steps: int) -> float:
    """The Gymnasium tutorial's tabular Q-learning on FrozenLake 4×4, not slippery."""
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=False)
    q = np.zeros((env.observation_space.n, env.action_space.n))
    rng = np.random.default_rng(0)
    env.action_space.seed(0)
    alpha, gamma, epsilon = 0.1, 0.99, 0.1
    obs, _ = env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(n_steps):
        if rng.random() < epsilon:
            action = env.action_space.sample()
        else:
            action = int(np.argmax(q[obs]))
        nxt, reward, terminated, truncated, _ = env.step(action)
        q[obs, action] += alpha * (reward + gamma * np.max(q[nxt]) * (not terminated) - q[obs, action])
        obs = nxt
        if terminated or truncated:
            obs, _ = env.reset()
    return n_steps / (time.perf_counter() - start)


def bare_loop(n_steps: int) -> float:
    """A hand-written 4×4 grid, list Q-table, random.random: the pure-Python ceiling."""
    size, goal, hazards = 4, 10, {6, 14}
    moves = ((-1, 0), (1, 0), (0, -1), (0, 1))
    table = []
    for s in range(16):
        r, c = divmod(s, size)
        row = []
        for dr, dc in moves:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < size and 0 <= nc < size):
                nr, nc = r, c
            ns = nr * size + nc
            row.append((ns, 10.0 if ns == goal else -10.0 if ns in hazards else 0.0, ns == goal or ns in hazards))
        table.append(row)
    q = [[0.0] * 4 for _ in range(16)]
    rnd = random.Random(0).random
    free = [s for s in range(16) if s != goal and s not in hazards]
    alpha, gamma, epsilon = 0.001, 0.89, 0.1
    s, t = free[int(rnd() * len(free))], 0
    start = time.perf_counter()
    for _ in range(n_steps):
        qs = q[s]
        if rnd() < epsilon:
            a = int(rnd() * 4)
        else:
            best = max(qs)
            a = qs.index(best)
        ns, r, done = table[s][a]
        target = r if done else r + gamma * max(q[ns])
        qs[a] += alpha * (target - qs[a])
        t += 1
        if done or t >= 120:
            s, t = free[int(rnd() * len(free))], 0
        else:
            s = ns
    return n_steps / (time.perf_counter() - start)


def session_loop(n_steps: int, log_dir: Path | None) -> float:
    """tui-irl's session loop, teacher none, default layout, with or without the log."""
    config = SessionConfig(teacher="none", seed=1, episodes=10**9)
    sink = open_log(config, log_dir) if log_dir is not None else None
    session = Session(config, sink=sink, undo_depth=0)
    step = session.teacher_step
    start = time.perf_counter()
    for _ in range(n_steps):
        step()
    rate = n_steps / (time.perf_counter() - start)
    session.close()
    return rate


class _ConstantDigest:
    """Stands in for ``hashlib.sha256`` in the ``--without-chain`` row: no hashing at all."""

    def __init__(self, data: bytes) -> None:
        pass

    def hexdigest(self) -> str:
        return "0" * 64


def session_loop_without_chain(n_steps: int, log_dir: Path) -> float:
    """The full-log loop with the hash chain's SHA-256 replaced by a constant (comparison only)."""
    saved = logline._sha256
    logline._sha256 = _ConstantDigest
    try:
        return session_loop(n_steps, log_dir)
    finally:
        logline._sha256 = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000, help="steps per loop per round")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (median reported)")
    parser.add_argument("--without-chain", action="store_true",
                        help="also time the full log with its hash chain replaced by a constant (comparison only)")
    args = parser.parse_args()
    rates: dict[str, list[float]] = {"tutorial": [], "bare": [], "session, no log": [], "session, full log": []}
    if args.without_chain:
        rates["full log, no chain"] = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.rounds):
            rates["tutorial"].append(tutorial_loop(args.steps))
            rates["bare"].append(bare_loop(args.steps))
            rates["session, no log"].append(session_loop(args.steps, None))
            rates["session, full log"].append(session_loop(args.steps, Path(tmp) / f"r{i}"))
            if args.without_chain:
                rates["full log, no chain"].append(session_loop_without_chain(args.steps, Path(tmp) / f"c{i}"))
    base = statistics.median(rates["tutorial"])
    targets = {"session, no log": 2.0, "session, full log": 1.0}
    print(f"{args.steps:,} steps x {args.rounds} rounds, median steps/s, ratio to the tutorial loop")
    print(f"{'loop':<20} {'steps/s':>12} {'ratio':>7}  target")
    for name, values in rates.items():
        med = statistics.median(values)
        ratio = med / base
        target = targets.get(name)
        verdict = "" if target is None else f">= {target:g}x  {'met' if ratio >= target else 'NOT met'}"
        print(f"{name:<20} {med:>12,.0f} {ratio:>6.2f}x  {verdict}")


if __name__ == "__main__":
    main()
