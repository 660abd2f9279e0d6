"""A sweep's seed is the session of that seed: the batch engine gives, seed for seed, exactly
the episodes, metrics and final Q-table of the one-session loop driven by its teacher.

The loop (``Session`` + ``teacher_step``, as ``train --headless --seed s`` runs it) is the
reference; ``run_batch`` must reproduce it number for number, for every algorithm, feedback
mode and teacher, with and without an advice budget.
"""

from __future__ import annotations

import numpy as np
import pytest

from tui_irl.analysis.compare import run_from_log
from tui_irl.analysis.sweep import runs_from_batch
from tui_irl.core.layout import Layout
from tui_irl.session import Session, SessionConfig, open_log, read_log
from tui_irl.session.batch import run_batch

SMALL = dict(episodes=6, max_steps=25, alpha=0.5, gamma=0.9, epsilon=0.4, epsilon_decay=0.9,
             epsilon_min=0.05, step_reward=-0.1, reward_size=0.7)
SEEDS = range(11, 14)
TEACHERS = ["none", "oracle", "noisy:0.3", "probabilistic:0.5", "early:30", "importance:1", "mistake:1"]
BUDGETED = [t + "@20" for t in TEACHERS if t != "none"]


def session_of(config: SessionConfig, seed: int, sink=None) -> Session:
    """The one-session loop of ``seed``, driven by its teacher to the end."""
    session = Session(config.replace(seed=seed), sink=sink, undo_depth=0)
    while not session.finished:
        session.teacher_step()
    session.close()
    return session


def assert_batch_is_the_loop(config: SessionConfig, seeds=SEEDS) -> None:
    result = run_batch(config, seeds)
    for i, seed in enumerate(seeds):
        session = session_of(config, seed)
        assert result.episode_records(i) == [e.as_record() for e in session.episodes], f"seed {seed}"
        assert result.q[i].tobytes() == session.q.tobytes(), f"seed {seed}: final Q-table"


@pytest.mark.parametrize("teacher", TEACHERS + BUDGETED)
@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
@pytest.mark.parametrize("algo", ["q", "sarsa"])
def test_each_seed_of_the_batch_is_the_session_of_that_seed(algo, mode, teacher):
    assert_batch_is_the_loop(SessionConfig(**SMALL, algo=algo, mode=mode, teacher=teacher))


@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
@pytest.mark.parametrize("algo", ["q", "sarsa"])
def test_the_fitted_teacher_too(tmp_path, algo, mode):
    person = SessionConfig(episodes=8, alpha=0.5, max_steps=30, seed=3)
    writer = open_log(person, tmp_path)
    session = Session(person, sink=writer)
    rng = np.random.default_rng(5)
    while not session.finished:  # a 'person' who accepts at random, two times in three
        session.feedback("accept" if rng.random() < 0.67 else "reject", response_ms=250.0)
    session.close()
    for teacher in (f"model:{writer.path}", f"model:{writer.path}@15"):
        assert_batch_is_the_loop(SessionConfig(**SMALL, algo=algo, mode=mode, teacher=teacher))


def test_a_fixed_start_and_shelves_too():
    layout = Layout(rows=4, cols=5, goal=(0, 4), hazards=((2, 2),), shelves=((1, 1), (1, 3)), start=(3, 0))
    for algo in ("q", "sarsa"):
        for mode in ("replace", "veto"):
            assert_batch_is_the_loop(SessionConfig(**SMALL, algo=algo, mode=mode, teacher="noisy:0.2",
                                                   layout=layout))


@pytest.mark.parametrize("algo", ["q", "sarsa"])
def test_a_sweep_run_has_the_metrics_of_the_sessions_log(tmp_path, algo):
    config = SessionConfig(**SMALL, algo=algo, mode="veto", teacher="noisy:0.3@40")
    seeds = [7, 8]
    runs = runs_from_batch(run_batch(config, seeds))
    for run, seed in zip(runs, seeds, strict=True):
        writer = open_log(config.replace(seed=seed), tmp_path)
        session_of(config, seed, sink=writer)
        assert run.metrics == run_from_log(read_log(writer.path)).metrics
