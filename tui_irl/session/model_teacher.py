"""A teacher fitted to a person: ``model:PATH`` plays back how someone judged proposals.

From recorded human decisions (``who == "human"`` steps of the logs PATH names: a log, a folder
of logs, or a glob) the model estimates how often the person accepted an **optimal** proposal
and how often a **non-optimal** one (optimal by value iteration on each log's own environment).
Each rate is the posterior mean under a Beta(1, 1) prior, ``(accepts + 1) / (decisions + 2)``:

* per state, where the person made at least :data:`MIN_DECISIONS` decisions of that kind there
  (only in sessions on the layout the fitted logs used);
* pooled over all states (and all logs) otherwise.

As a teacher it judges every proposal, like a person: it accepts with the fitted probability
of the proposal's kind and state, and rejects otherwise (one uniform draw from the session's
generator per decision). ``@BUDGET`` caps its feedback as for the other teachers.

A session's log keeps what its teacher decides by (:class:`FittedRates`: the pooled rates, each
state's own, and the SHA-256 of every log fitted) in its header's ``teacher_model`` (schema 3),
and replay uses those rates: the log verifies on its own, whatever becomes of the logs it was
fitted on. A schema 2 log has only the path; replay fits those logs again (the fit is
deterministic), so it verifies as long as they are unchanged.
"""

from __future__ import annotations

import glob
import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from tui_irl.base.errors import UserError
from tui_irl.base.files import path_too_long, shortened
from tui_irl.core.env import Warehouse
from tui_irl.core.layout import Layout
from tui_irl.core.planning import Plan, value_iteration
from tui_irl.session.teacher import Teacher, TeacherSpec, parse_teacher

MIN_DECISIONS = 5
"""Decisions of a kind (optimal / non-optimal proposal) a state needs for its own estimate."""


def layout_key(layout: Layout) -> str:
    """A layout as a comparable string."""
    return json.dumps(layout.to_dict(), sort_keys=True)


@dataclass(frozen=True)
class FittedRates:
    """What a fitted teacher decides by in one session, as the header of its log keeps it.

    ``pooled`` is the accept rate of an optimal and of a non-optimal proposal over all states;
    ``states`` has an ``(optimal, non-optimal)`` pair for each state of the session's layout,
    each a rate of the state's own or None where the pooled rate applies; ``decisions`` counts
    the human decisions fitted, and ``sources`` holds the SHA-256 of each log fitted.
    """

    pooled: tuple[float, float]
    states: tuple[tuple[float | None, float | None], ...]
    decisions: int
    sources: tuple[str, ...]

    def accept_table(self, optimal: np.ndarray) -> np.ndarray:
        """The accept probability of every ``(state, action)``.

        Args:
            optimal: the ``(n_states, 4)`` optimal-action table of the session's environment.
        """
        if optimal.shape[0] != len(self.states):
            raise ValueError(f"fitted rates for {len(self.states)} states, not {optimal.shape[0]}")
        p_opt, p_non = self.pooled
        opt = np.array([p_opt if o is None else o for o, _ in self.states], float)
        non = np.array([p_non if n is None else n for _, n in self.states], float)
        return np.where(optimal, opt[:, None], non[:, None])

    def to_record(self) -> dict:
        """The header field ``teacher_model`` (declared and checked in :mod:`.log`)."""
        return {"pooled": list(self.pooled), "states": [list(pair) for pair in self.states],
                "decisions": self.decisions, "sources": list(self.sources)}

    @classmethod
    def from_record(cls, record: dict) -> FittedRates:
        """Read back :meth:`to_record`'s output (a header the log reader has checked)."""
        return cls(pooled=tuple(record["pooled"]), states=tuple(tuple(pair) for pair in record["states"]),
                   decisions=record["decisions"], sources=tuple(record["sources"]))


@dataclass(frozen=True)
class HumanModel:
    """Accept counts of a person's recorded decisions.

    ``counts`` is ``(n_states, 4)``: accepted optimal, optimal, accepted non-optimal, non-optimal
    proposals per state, on the layout :attr:`layout` (the first log's; logs on other layouts
    count in the pooled rates only). ``digests`` holds the SHA-256 of each of the ``sources``.
    """

    sources: tuple[str, ...]
    layout: str
    counts: np.ndarray
    pooled: tuple[int, int, int, int]
    decisions: int = field(default=0)
    digests: tuple[str, ...] = field(default=())

    @staticmethod
    def rate(accepts, n):
        """The Beta(1, 1) posterior mean of an accept probability."""
        return (np.asarray(accepts, float) + 1.0) / (np.asarray(n, float) + 2.0)

    @property
    def pooled_rates(self) -> tuple[float, float]:
        """Accept rates of optimal and of non-optimal proposals, pooled."""
        a_opt, n_opt, a_non, n_non = self.pooled
        return float(self.rate(a_opt, n_opt)), float(self.rate(a_non, n_non))

    def rates(self, layout: Layout | None, n_states: int) -> FittedRates:
        """The rates a teacher decides by in an environment.

        Args:
            layout: its layout; per-state rates apply only if it is the fitted one.
            n_states: its number of states.
        """
        own: list[tuple[float | None, float | None]] = [(None, None)] * n_states
        if layout is not None and layout_key(layout) == self.layout and self.counts.shape[0] == n_states:
            c = self.counts
            opt = self.rate(c[:, 0], c[:, 1])
            non = self.rate(c[:, 2], c[:, 3])
            own = [(float(opt[s]) if c[s, 1] >= MIN_DECISIONS else None,
                    float(non[s]) if c[s, 3] >= MIN_DECISIONS else None) for s in range(n_states)]
        return FittedRates(pooled=self.pooled_rates, states=tuple(own), decisions=self.decisions,
                           sources=self.digests)

    def accept_table(self, optimal: np.ndarray, layout: Layout | None) -> np.ndarray:
        """The accept probability of every ``(state, action)`` of an environment.

        Args:
            optimal: the environment's ``(n_states, 4)`` optimal-action table.
            layout: its layout; per-state rates apply only if it is the fitted one.
        """
        return self.rates(layout, optimal.shape[0]).accept_table(optimal)


def model_paths(spec: str) -> list[Path]:
    """The logs ``spec`` names: a file, a folder (its ``.jsonl`` files, recursively) or a glob.

    Raises:
        UserError: if it names no log, or a path too long for the system.
    """
    problem = path_too_long(spec)
    if problem:
        raise UserError(f"teacher model:{shortened(spec)}: {problem}")
    p = Path(spec)
    if p.is_dir():
        found = sorted(p.rglob("*.jsonl"))
    elif p.is_file():
        found = [p]
    else:
        found = sorted(Path(x) for x in glob.glob(spec, recursive=True) if Path(x).is_file())
    if not found:
        raise UserError(f"teacher model:{spec}: no session logs there (a log, a folder of logs, or a glob)")
    return found


def fit_model(spec: str) -> HumanModel:
    """Fit the model to the human decisions in the logs ``spec`` names.

    Raises:
        UserError: if a log cannot be read or none holds a human decision.
    """
    paths = model_paths(spec)
    return _fit(tuple(str(p) for p in paths), tuple(p.stat().st_mtime_ns for p in paths))


@lru_cache(maxsize=16)
def _fit(paths: tuple[str, ...], _mtimes: tuple[int, ...]) -> HumanModel:
    # start-up time: the log reader loads only to fit a model (not for the app's first screen)
    from tui_irl.session.log import read_log_and_digest

    pooled = np.zeros(4, np.int64)
    first: tuple[str, np.ndarray] | None = None  # the first log's layout, and the counts of the logs on it
    plans: dict[str, np.ndarray] = {}
    used = []
    digests = []
    for path in paths:
        log, sha256 = read_log_and_digest(path)
        human = [s for s in log.steps if s["who"] == "human"]
        if not human:
            continue
        c = log.config
        key = json.dumps([layout_key(c.layout), c.gamma, c.goal_reward, c.hazard_reward, c.step_reward])
        if key not in plans:
            env = Warehouse(layout=c.layout, max_steps=c.max_steps, goal_reward=c.goal_reward,
                            hazard_reward=c.hazard_reward, step_reward=c.step_reward,
                            rng=np.random.default_rng(0))
            plans[key] = value_iteration(env, c.gamma).optimal
        optimal = plans[key]
        states = np.array([s["state"] for s in human])
        actions = np.array([s["action"] for s in human])
        accepted = np.array([s["decision"] == "accept" for s in human])
        is_opt = optimal[states, actions]
        here = np.zeros((optimal.shape[0], 4), np.int64)
        np.add.at(here[:, 0], states[is_opt], accepted[is_opt])
        np.add.at(here[:, 1], states[is_opt], 1)
        np.add.at(here[:, 2], states[~is_opt], accepted[~is_opt])
        np.add.at(here[:, 3], states[~is_opt], 1)
        pooled += here.sum(axis=0)
        if first is None:
            first = layout_key(c.layout), here
        elif layout_key(c.layout) == first[0]:
            first = first[0], first[1] + here
        used.append(path)
        digests.append(sha256)
    if first is None:
        raise UserError(f"teacher model: none of the {len(paths)} logs holds a human decision to fit")
    first_layout, counts = first
    return HumanModel(sources=tuple(used), layout=first_layout, counts=counts,
                      pooled=(int(pooled[0]), int(pooled[1]), int(pooled[2]), int(pooled[3])),
                      decisions=int(pooled[1] + pooled[3]), digests=tuple(digests))


def session_rates(spec: str, layout: Layout) -> FittedRates:
    """The rates a session with teacher ``spec`` (``model:PATH``) on ``layout`` decides by.

    Fitted now: what a new log's header records.

    Raises:
        UserError: as :func:`fit_model`.
    """
    return fit_model(parse_teacher(spec).logs).rates(layout, layout.n_cells)


class ModelTeacher(Teacher):
    """Accepts with the fitted person's probability for the proposal's kind and state.

    ``rates``: what to decide by (a log's ``teacher_model``); without them, the logs the spec
    names are fitted now.
    """

    def __init__(self, spec: TeacherSpec, plan: Plan | None, rng: np.random.Generator, reward_size: float, *,
                 layout: Layout | None = None, rates: FittedRates | None = None) -> None:
        super().__init__(spec, plan, rng, reward_size)
        optimal = self._plan().optimal
        if rates is None:
            rates = fit_model(spec.logs).rates(layout, optimal.shape[0])
        self.rates = rates
        self.table = rates.accept_table(optimal)
        """Accept probability by ``(state, action)``."""

    def chance(self, state, action):  # noqa: D102
        return float(self.table[state, action])

    def judge(self, state, action, lucky):  # noqa: D102
        return lucky
