"""Sweeps: every combination of algorithm, mode and teacher, for many seeds, as comparison runs.

The vectorised engine (:func:`tui_irl.session.batch.run_batch`) trains all seeds of one
combination together; this module turns each of its agents into a :class:`~.compare.Run` with
the same :class:`~.metrics.SessionMetrics` a log of that session would give, so that a sweep's
comparison is made and exported exactly as ``tui-irl compare`` makes it.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable, Sequence

from tui_irl.analysis.compare import Run
from tui_irl.analysis.metrics import SessionMetrics, environment, policy_quality
from tui_irl.core.planning import value_iteration
from tui_irl.session.batch import GOAL, HAZARD, TIMEOUT, BatchResult, run_batch
from tui_irl.session.config import SessionConfig


def combinations(base: dict, algos: Sequence[str], modes: Sequence[str], teachers: Sequence[str],
                 presets: Callable[[str], dict]) -> list[SessionConfig]:
    """One configuration per algorithm × mode × teacher.

    Args:
        base: field values given on the command line (they override the preset's).
        algos: the algorithms to combine.
        modes: the feedback modes to combine.
        teachers: the teacher specs to combine.
        presets: the preset values for an algorithm (its paper preset unless one was named).
    """
    configs = []
    for algo, mode, teacher in itertools.product(algos, modes, teachers):
        values = {**presets(algo), **base, "algo": algo, "mode": mode, "teacher": teacher}
        configs.append(SessionConfig(**values))
    return configs


SWEEP_BYTES_PER_EPISODE = 300
SWEEP_BYTES_PER_RUN = 24_576
"""Memory a sweep takes per run and per episode of a run, measured (with ``/usr/bin/time``) at
2,000 and 8,000 seeds of 100 and 1,000 episodes, rounded up."""


def sweep_bytes(configs: Sequence[SessionConfig], n_seeds: int) -> int:
    """An upper estimate of the memory a sweep of ``configs`` × ``n_seeds`` seeds takes."""
    return sum(n_seeds * (SWEEP_BYTES_PER_EPISODE * c.episodes + SWEEP_BYTES_PER_RUN) for c in configs)


def runs_from_batch(result: BatchResult) -> list[Run]:
    """One run per agent, with the metrics its session's log would give."""
    config = result.config
    env = environment(config)
    plan = value_iteration(env, config.gamma)
    steps_total = result.steps.sum(axis=1)
    decisions_total = result.decisions.sum(axis=1)
    runs = []
    for i, seed in enumerate(result.seeds.tolist()):
        steps = result.steps[i]
        outcome = result.outcome[i]
        decisions = int(decisions_total[i])
        rejects = int(result.rejects[i].sum())
        feedback = int(result.feedback[i].sum())  # every reject is feedback
        metrics = SessionMetrics(
            episodes=result.episodes,
            avg_total_reward=float(result.env_reward[i].mean()),
            success_rate=float((outcome == GOAL).mean()),
            avg_steps=float(steps.mean()),
            exploration_rate=float(result.explored[i].sum() / steps_total[i]) if steps_total[i] else 0.0,
            hazard_rate=float((outcome == HAZARD).mean()),
            timeout_rate=float((outcome == TIMEOUT).mean()),
            decisions=decisions,
            feedback=feedback,
            rejects=rejects,
            reject_share_of_decisions=rejects / decisions if decisions else 0.0,
            reject_share_of_feedback=rejects / feedback if feedback else None,
            human_decisions=0,
            mean_response_ms=None,
            total_human_reward=float(result.total_human_reward[i]),
            undos=0,
            mean_q=result.q[i].mean(axis=0).tolist(),
            policy=policy_quality(result.q[i], env, plan),
            steps_per_episode=steps.tolist(),
            reward_per_episode=result.env_reward[i].tolist(),
        )
        label = f"{config.algo}-{config.mode}-{config.teacher}-s{seed}"
        runs.append(Run(label=label, config=config.replace(seed=int(seed)), metrics=metrics, source=None,
                        episode_records=functools.partial(result.episode_records, i)))
    return runs


def sweep(configs: Sequence[SessionConfig], seeds: Sequence[int], *,
          progress: Callable[[int], None] | None = None) -> tuple[list[Run], list[BatchResult]]:
    """Train every configuration for every seed with the vectorised engine.

    Args:
        configs: the combinations.
        seeds: the seeds, the same for every combination.
        progress: called with the episodes finished so far over the whole sweep.

    Returns:
        The runs (all seeds of the first combination, then the next, …) and the raw batches.
    """
    runs: list[Run] = []
    batches: list[BatchResult] = []
    done_before = 0
    for config in configs:
        report = None if progress is None else (lambda n, base=done_before: progress(base + n))
        batch = run_batch(config, seeds, progress=report)
        done_before += len(seeds) * config.episodes
        if progress is not None:
            progress(done_before)
        batches.append(batch)
        runs.extend(runs_from_batch(batch))
    return runs, batches


def agent_steps_per_second(batches: Sequence[BatchResult]) -> float:
    """Decisions per second over the whole sweep."""
    steps = sum(b.agent_steps for b in batches)
    seconds = sum(b.wall_time for b in batches)
    return steps / seconds if seconds else float("inf")

