"""run_batch: shapes and budgets, exact cases, the same distribution as the one-session loop.

The distribution tests compare per-agent figures of ``run_batch`` over N seeds with those of
``Session`` driven by ``teacher_step()`` over N other seeds: the means of each figure must agree
within K standard errors (estimated from the data). At K = 5 a correct engine fails a comparison
with probability below 1e-6; ``test_the_check_catches_a_difference`` shows that the same check
does fail for configurations that really differ.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from tui_irl.core.layout import Layout, load_layout
from tui_irl.session.batch import GOAL, HAZARD, TIMEOUT, BatchResult, run_batch
from tui_irl.session.config import SessionConfig
from tui_irl.session.loop import Session

FAST = dict(episodes=30, alpha=0.5, gamma=0.9, epsilon=0.5, epsilon_decay=0.95, epsilon_min=0.02)
N = 240
"""Seeds on each side of a distribution comparison."""
K = 5.0
"""Standard errors the means may differ by."""
FIGURES = ("success_rate", "avg_steps", "avg_decisions", "avg_rejects")


def fast(**changes) -> SessionConfig:
    return SessionConfig(**{**FAST, **changes})


def loop_figures(config: SessionConfig, seeds) -> dict[str, np.ndarray]:
    """Per-seed figures of one-session loops driven by their teacher to the end."""
    rows = []
    for seed in seeds:
        session = Session(config.replace(seed=seed), undo_depth=0)
        rejects = 0
        while not session.finished:
            rejects += session.teacher_step().decision == "reject"
        eps = session.episodes
        rows.append((np.mean([e.outcome == "goal" for e in eps]), np.mean([e.steps for e in eps]),
                     np.mean([e.decisions for e in eps]), rejects / len(eps)))
    return dict(zip(FIGURES, np.array(rows).T, strict=True))


def batch_figures(result: BatchResult) -> dict[str, np.ndarray]:
    return dict(zip(FIGURES, (result.success_rate(), result.avg_steps(), result.decisions.mean(axis=1),
                              result.rejects.mean(axis=1)), strict=True))


def differing(a: dict[str, np.ndarray], b: dict[str, np.ndarray], k: float = K) -> list[str]:
    """The figures whose means differ by more than ``k`` standard errors of their difference."""
    out = []
    for name in FIGURES:
        x, y = a[name], b[name]
        se = np.sqrt(x.var(ddof=1) / x.size + y.var(ddof=1) / y.size)
        if abs(x.mean() - y.mean()) > k * se + 1e-12:
            out.append(f"{name}: loop {x.mean():.4f} batch {y.mean():.4f} ({(x.mean() - y.mean()) / se:+.1f} SE)")
    return out


# --- the same distribution as the loop ----------------------------------------------------------
@pytest.mark.parametrize("teacher", ["none", "oracle", "noisy:0.2", "mistake:2@30"])
@pytest.mark.parametrize("algo", ["q", "sarsa"])
@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
def test_same_distribution_as_the_loop(mode, algo, teacher):
    config = fast(mode=mode, algo=algo, teacher=teacher)
    result = run_batch(config, range(10_000, 10_000 + N))
    assert differing(loop_figures(config, range(N)), batch_figures(result)) == []


@pytest.mark.parametrize("layout, teacher, mode", [
    ("aisle-5x8", "oracle", "replace"),  # a fixed start and shelves
    ("shelves-6x6", "importance:1@40", "veto"),
    ("paper", "probabilistic:0.5", "shape"),
])
def test_same_distribution_on_other_layouts_and_teachers(layout, teacher, mode):
    config = fast(layout=load_layout(layout), teacher=teacher, mode=mode, max_steps=40)
    result = run_batch(config, range(20_000, 20_000 + N))
    assert differing(loop_figures(config, range(N)), batch_figures(result)) == []


@pytest.mark.parametrize("loop_config, batch_config", [
    # SARSA against Q-learning, where they differ: constant exploration makes SARSA play safe.
    (fast(epsilon_decay=1.0, episodes=60), fast(epsilon_decay=1.0, episodes=60, algo="sarsa")),
    (fast(teacher="noisy:0.2"), fast(teacher="noisy:0.3")),
    (fast(teacher="oracle"), fast(teacher="oracle@5")),
    (fast(teacher="oracle"), fast(teacher="oracle", mode="veto")),
], ids=["sarsa-vs-q", "noise-0.3-vs-0.2", "budget-5-vs-none", "veto-vs-replace"])
def test_the_check_catches_a_difference(loop_config, batch_config):
    result = run_batch(batch_config, range(10_000, 10_000 + N))
    assert differing(loop_figures(loop_config, range(N)), batch_figures(result)) != []


# --- shapes, invariants, budgets ----------------------------------------------------------------
@pytest.mark.parametrize("algo", ["q", "sarsa"])
@pytest.mark.parametrize("mode", ["replace", "shape", "veto"])
@pytest.mark.parametrize("teacher, max_steps", [("none", 120), ("noisy:0.3", 6), ("oracle@40", 120)])
def test_shapes_and_invariants(mode, algo, teacher, max_steps):
    config = fast(mode=mode, algo=algo, teacher=teacher, max_steps=max_steps)
    seeds = list(range(60))
    r = run_batch(config, seeds)
    shape = (60, config.episodes)
    for name in ("steps", "env_reward", "human_reward", "outcome", "explored", "feedback", "rejects",
                 "decisions", "epsilon"):
        assert getattr(r, name).shape == shape, name
    assert r.q.shape == (60, 16, 4)
    assert r.seeds.tolist() == seeds and r.n_agents == 60 and r.episodes == config.episodes
    # Every agent finished every episode of its budget, each at least one step long.
    assert (r.steps >= 1).all() and (r.steps <= max_steps).all()
    assert set(np.unique(r.outcome)) <= {GOAL, HAZARD, TIMEOUT}
    assert (r.env_reward[r.outcome == GOAL] == 10.0).all()
    assert (r.env_reward[r.outcome == HAZARD] == -10.0).all()
    assert (r.env_reward[r.outcome == TIMEOUT] == 0.0).all()
    assert (r.steps[r.outcome == TIMEOUT] == max_steps).all()
    assert ((r.explored >= 0) & (r.explored <= r.steps)).all()
    assert ((r.rejects >= 0) & (r.rejects <= r.feedback) & (r.feedback <= r.decisions)).all()
    if mode == "veto":
        assert (r.decisions - r.steps == r.rejects).all()
    else:
        assert (r.decisions == r.steps).all()
    if mode == "shape":  # an advised accept adds +h, a reject −h
        assert np.array_equal(r.human_reward, 1.0 * (r.feedback - 2 * r.rejects))
    else:  # only a reject's −h enters an update
        assert np.array_equal(r.human_reward, -1.0 * r.rejects)
    assert r.agent_steps == int(r.decisions.sum())
    assert r.wall_time > 0 and r.agent_steps_per_second() > 0
    if teacher == "none":
        assert not r.feedback.any() and not r.rejects.any()
    if max_steps == 6:
        assert (r.outcome == TIMEOUT).any()
    # ε in effect is the loop's, episode by episode.
    session = Session(config, undo_depth=0)
    while not session.finished:
        session.teacher_step()
    assert (r.epsilon == np.array([e.epsilon for e in session.episodes])).all()


def test_accessors_and_episode_records():
    r = run_batch(fast(teacher="oracle", mode="veto"), range(5))
    assert np.array_equal(r.success_rate(), (r.outcome == GOAL).mean(axis=1))
    assert np.allclose(r.hazard_rate() + r.timeout_rate() + r.success_rate(), 1.0)
    assert np.array_equal(r.avg_total_reward(), r.env_reward.mean(axis=1))
    assert np.array_equal(r.exploration_rate(), r.explored.sum(axis=1) / r.steps.sum(axis=1))
    records = r.episode_records(3)
    assert len(records) == r.episodes
    first = records[0]
    assert set(first) == {"type", "episode", "steps", "env_reward", "human_reward", "outcome", "epsilon",
                          "explored", "feedback", "decisions"}
    assert first["steps"] == r.steps[3, 0] and first["outcome"] in ("goal", "hazard", "timeout")
    assert first["explored"] == r.explored[3, 0] / r.steps[3, 0]


def test_an_advice_budget_is_spent_exactly():
    r = run_batch(fast(teacher="oracle@5"), range(100))
    assert (r.feedback.sum(axis=1) == 5).all()
    r = run_batch(fast(teacher="mistake:2@30", mode="veto"), range(100))
    assert (r.feedback.sum(axis=1) <= 30).all()
    assert np.array_equal(r.feedback, r.rejects)  # mistake only ever rejects


@pytest.mark.parametrize("mode", ["replace", "veto"])
def test_early_advises_only_in_the_first_decisions(mode):
    r = run_batch(fast(teacher="early:20", mode=mode), range(100))
    assert (r.feedback.sum(axis=1) == 20).all()
    # Decisions 0..19 of each agent are advised (the oracle always has a verdict), no others.
    ends = np.cumsum(r.decisions, axis=1)
    starts = ends - r.decisions
    assert np.array_equal(r.feedback, np.minimum(ends, 20) - np.minimum(starts, 20))


def test_egreedy_many_is_egreedy_row_by_row_each_row_with_its_own_numbers():
    from tui_irl.core.rules import egreedy, egreedy_many

    n = 400
    draw = np.random.default_rng(0)
    rows = draw.integers(0, 3, size=(n, 4)).astype(float)  # many ties
    rows[: n // 4] = 0.0  # and four-way ties
    eps = draw.choice([0.0, 0.3, 1.0], size=n)
    numbers = draw.random((n, 2))
    action, explored, drawn = egreedy_many(rows.T.copy(), eps, numbers[:, 0], numbers[:, 1])
    for i in range(n):
        mine = iter(numbers[i].tolist())
        assert egreedy(rows[i].tolist(), float(eps[i]), mine.__next__) == (action[i], explored[i])
        assert drawn[i] == 2 - len(list(mine))  # the same count of numbers drawn
    assert explored.any() and (~explored).any() and len(set(action.tolist())) == 4 and (drawn == 1).any()


# --- exact cases --------------------------------------------------------------------------------
def test_veto_with_the_oracle_walks_a_shortest_path():
    """ε 0, start (0,0): every executed action is optimal, so each episode is the 4 moves to the
    goal; a vetoed action only moves Q(s, a) towards -h, so every negative entry is
    -h (1 - (1 - α)^k) for k vetoes."""
    alpha, h = 0.5, 2.0
    config = fast(layout=Layout(start=(0, 0)), teacher="oracle", mode="veto", epsilon=0.0, epsilon_min=0.0,
                  alpha=alpha, reward_size=h)
    for algo in ("q", "sarsa"):
        r = run_batch(config.replace(algo=algo), range(50))
        assert (r.steps == 4).all() and (r.outcome == GOAL).all() and (r.env_reward == 10.0).all()
        assert (r.explored == 0).all()
        assert np.array_equal(r.rejects, r.decisions - 4)
        assert np.array_equal(r.human_reward, -h * r.rejects)  # the accepts' +h is not learnt
        assert r.rejects[:, 0].min() >= 0 and r.rejects.sum() > 0
        negative = r.q[r.q < 0]
        vetoes = np.log1p(negative / h) / np.log(1 - alpha)
        assert np.allclose(vetoes, np.round(vetoes)) and (np.round(vetoes) >= 1).all()


def test_episodes_truncate_after_max_steps():
    config = fast(layout=Layout(start=(0, 0)), max_steps=1, episodes=20, epsilon=0.0, epsilon_min=0.0)
    r = run_batch(config, range(30))  # no move from (0,0) ends an episode
    assert (r.steps == 1).all() and (r.outcome == TIMEOUT).all() and (r.decisions == 1).all()
    assert r.agent_steps == 30 * 20


# --- random numbers, progress, errors, imports --------------------------------------------------
def _same(a: BatchResult, b: BatchResult) -> bool:
    names = ("seeds", "steps", "env_reward", "human_reward", "outcome", "explored", "feedback", "rejects",
             "decisions", "epsilon", "q")
    return all(np.array_equal(getattr(a, n), getattr(b, n)) for n in names) and a.agent_steps == b.agent_steps


@pytest.mark.parametrize("teacher, algo", [("none", "q"), ("noisy:0.2", "sarsa")])
def test_reproducible_for_the_same_seeds(teacher, algo):
    config = fast(teacher=teacher, algo=algo)
    seeds = [3, 1, 4, 1, 5, 9, 2, 6]
    assert _same(run_batch(config, seeds), run_batch(config, seeds))
    assert not _same(run_batch(config, seeds), run_batch(config, [*seeds[:-1], 7]))
    # Each agent is its seed's session: the seeds, not the configuration's own seed, decide.
    assert _same(run_batch(config, seeds), run_batch(config.replace(seed=1), seeds))


def test_progress_counts_finished_episodes():
    calls: list[int] = []
    config = fast(episodes=200)
    run_batch(config, range(300), progress=calls.append)
    total = 300 * 200
    assert calls and calls[-1] == total
    assert calls == sorted(calls) and all(0 <= c <= total for c in calls)


@pytest.mark.parametrize("seeds", [[], [-1], [1.5]])
def test_bad_seeds_are_refused(seeds):
    with pytest.raises(ValueError):
        run_batch(fast(), seeds)


def test_the_module_imports_no_ui_library():
    code = ("import sys, tui_irl.session.batch; "
            "print([m for m in ('textual', 'plotext', 'rich', 'pygame') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
