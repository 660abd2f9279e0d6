"""Simulated teachers: they sit where the person sits and accept or reject each proposal.

A teacher spec is ``NAME[:PARAM][@BUDGET]``:

=================  ============================================================================
``none``           accepts everything and gives no feedback: plain reinforcement learning
``oracle``         accepts the optimal actions by Q* (value iteration), rejects the rest
``noisy:P``        the oracle, but its judgement is flipped with probability P
``probabilistic:P`` gives the oracle's feedback with probability P, otherwise accepts silently
``early:N``        the oracle for the session's first N decisions, then silent
``importance:T``   the oracle where Q*'s spread ``max Q*(s,·) − min Q*(s,·)`` exceeds T
``mistake:T``      like ``importance:T``, but speaks only to reject a non-optimal action
``model:PATH``     a person, fitted to their recorded decisions (:mod:`.model_teacher`)
=================  ============================================================================

``early``, ``importance`` and ``mistake`` are the advising strategies of Torrey & Taylor (2013),
which the reference study's literature review cites. ``@BUDGET`` caps the feedback a teacher
gives in the whole session (every teacher but ``none`` takes one); once it is spent the teacher
accepts silently. The budget is what follows the last ``@``; in ``model:PATH`` only if that is a
whole number, so a path may hold ``@`` (``model:runs/p@1.jsonl``, ``model:runs/p@1.jsonl@50``).
Numbers are written with the digits 0-9. Feedback is +h for an accept and −h for a reject, h the session's reward size;
a silent accept carries no human reward.

Each decision is ``(decision, human_reward, advised)``; ``advised`` tells whether the teacher gave
feedback (counted as human effort and against the budget) or merely let the proposal pass.
"""

from __future__ import annotations

import numpy as np

from tui_irl.core.planning import Plan
from tui_irl.session.model_teacher import ModelTeacher, fit_model
from tui_irl.session.teacher import (
    ACCEPT,
    REJECT,
    TEACHER_NAMES,
    Teacher,
    TeacherSpec,
    TeacherSpecError,
    parse_teacher,
)

__all__ = ["ACCEPT", "REJECT", "TEACHER_NAMES", "Early", "Importance", "Mistake", "ModelTeacher", "NoTeacher",
           "Noisy", "Oracle", "Probabilistic", "Teacher", "TeacherSpec", "TeacherSpecError", "load_teacher_spec",
           "make_teacher", "needs_plan", "parse_teacher"]


def load_teacher_spec(spec: str) -> TeacherSpec:
    """Parse a spec and, for ``model:PATH``, fit the model now (to fail early on a bad path).

    Raises:
        UserError: for a bad spec, or logs that cannot be fitted.
    """
    parsed = parse_teacher(spec)
    if parsed.name == "model":
        fit_model(parsed.logs)
    return parsed


class NoTeacher(Teacher):
    """Accepts everything with no feedback: plain RL."""

    def decide(self, proposal):  # noqa: D102  (the hot path of plain RL)
        return self._silent

    def judge(self, state, action, lucky):  # noqa: D102
        return None


class Oracle(Teacher):
    """Accepts optimal actions by Q*, rejects the others."""

    def judge(self, state, action, lucky):  # noqa: D102
        return self.optimal(state, action)


class Noisy(Teacher):
    """The oracle, wrong with probability ``param``."""

    def chance(self, state, action):  # noqa: D102
        return self.spec.param

    def judge(self, state, action, lucky):  # noqa: D102
        right = self.optimal(state, action)
        return (not right) if lucky else right


class Probabilistic(Teacher):
    """The oracle's feedback with probability ``param``, otherwise a silent accept."""

    def chance(self, state, action):  # noqa: D102
        return self.spec.param

    def judge(self, state, action, lucky):  # noqa: D102
        return self.optimal(state, action) if lucky else None


class Early(Teacher):
    """The oracle for the first ``param`` decisions of the session."""

    def speaks(self, step):  # noqa: D102
        return step < self.param

    def judge(self, state, action, lucky):  # noqa: D102
        return self.optimal(state, action)


class Importance(Teacher):
    """The oracle where the Q*-spread of the state exceeds ``param``."""

    def judge(self, state, action, lucky):  # noqa: D102
        return self.optimal(state, action) if self.spread(state) > self.param else None


class Mistake(Teacher):
    """Rejects non-optimal actions where the Q*-spread exceeds ``param``; silent otherwise."""

    def judge(self, state, action, lucky):  # noqa: D102
        if self.spread(state) > self.param and not self.optimal(state, action):
            return False
        return None


TEACHERS: dict[str, type[Teacher]] = {
    "none": NoTeacher,
    "oracle": Oracle,
    "noisy": Noisy,
    "probabilistic": Probabilistic,
    "early": Early,
    "importance": Importance,
    "mistake": Mistake,
}


def needs_plan(spec: TeacherSpec) -> bool:
    """Whether the teacher judges actions by Q* (all but ``none``)."""
    return spec.name != "none"


def make_teacher(spec: str | TeacherSpec, plan: Plan | None, rng: np.random.Generator, reward_size: float,
                 *, layout=None, rates=None) -> Teacher:
    """Build the teacher a spec names (``layout``: the session's, for ``model``'s per-state rates).

    ``rates``: ``model``'s :class:`~.model_teacher.FittedRates` from a log, instead of a fit now.

    Raises:
        TeacherSpecError: if the spec is bad.
        ValueError: if the teacher needs a plan and none is given.
    """
    parsed = spec if isinstance(spec, TeacherSpec) else parse_teacher(spec)
    if needs_plan(parsed) and plan is None:
        raise ValueError(f"teacher {parsed} needs a plan (value iteration) of the environment")
    if parsed.name == "model":
        return ModelTeacher(parsed, plan, rng, reward_size, layout=layout, rates=rates)
    return TEACHERS[parsed.name](parsed, plan, rng, reward_size)
