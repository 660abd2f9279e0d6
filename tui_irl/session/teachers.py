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

import re
from dataclasses import dataclass

import numpy as np

from tui_irl.core.planning import Plan
from tui_irl.errors import UserError
from tui_irl.limits import BoundsError, ascii_only

ACCEPT, REJECT = "accept", "reject"


class TeacherSpecError(UserError):
    """A teacher spec that cannot be parsed."""


@dataclass(frozen=True)
class TeacherSpec:
    """A parsed teacher spec."""

    name: str
    param: float | None = None
    budget: int | None = None
    path: str | None = None
    """``model``'s logs: a file, a folder or a glob."""

    def __str__(self) -> str:
        text = self.name
        if self.path is not None:
            text += f":{self.path}"
        if self.param is not None:
            p = self.param
            short = f"{p:g}"
            text += f":{int(p)}" if self.name == "early" else f":{short if float(short) == p else repr(p)}"
        if self.budget is not None:
            text += f"@{self.budget}"
        return text


# name -> (parameter meaning, parameter required, check)
_PARAMS = {
    "none": None,
    "oracle": None,
    "noisy": "probability",
    "probabilistic": "probability",
    "early": "count",
    "importance": "threshold",
    "mistake": "threshold",
    "model": "path",
}
TEACHER_NAMES = tuple(_PARAMS)

_NAME = re.compile(r"[a-z]+")
_WHOLE = re.compile(r"[0-9]+")


def _split(spec: str) -> tuple[str, str | None, str | None]:
    """``NAME[:PARAM][@BUDGET]`` as name, parameter and budget text (None where left out).

    The budget follows the last ``@``. A model's path may hold ``@`` itself, so there the last
    ``@`` starts the budget only if a whole number follows it.
    """
    name = spec.partition(":")[0].partition("@")[0]
    body, at, budget = spec.rpartition("@")
    if not at or (name == "model" and not _WHOLE.fullmatch(budget)):
        body, budget = spec, None
    param_text = body.partition(":")[2] if ":" in body else None
    return name, param_text, budget


def parse_teacher(spec: str) -> TeacherSpec:
    """Parse ``NAME[:PARAM][@BUDGET]``.

    Raises:
        TeacherSpecError: with what is wrong and the accepted forms.
    """
    if not isinstance(spec, str):
        raise TeacherSpecError(f"teacher must be a string like 'noisy:0.2', not {spec!r}")
    name, param_text, budget_text = _split(spec.strip())
    forms = "none, oracle, noisy:P, probabilistic:P, early:N, importance:T, mistake:T, model:PATH"
    if not _NAME.fullmatch(name) or name not in _PARAMS:
        raise TeacherSpecError(f"unknown teacher {spec!r} (choose from {forms}; add @BUDGET)")
    kind = _PARAMS[name]
    param: float | None = None
    if kind is None and param_text is not None:
        raise TeacherSpecError(f"teacher {name!r} takes no parameter (got {spec!r})")
    if kind is not None:
        if param_text is None or not param_text.strip():
            example = {"probability": "0.2", "count": "200", "threshold": "2", "path": "sessions/"}[kind]
            raise TeacherSpecError(f"teacher {name!r} needs a {kind}, as in {name}:{example}")
    if kind == "path":
        return TeacherSpec(name, None, _budget(name, budget_text), path=param_text.strip())
    if kind is not None:
        try:
            param = float(ascii_only(param_text))
        except BoundsError as exc:
            raise TeacherSpecError(f"teacher {name!r}: {kind} {exc}") from None
        except ValueError:
            raise TeacherSpecError(f"teacher {name!r}: {kind} must be a number, not {param_text!r}") from None
        if kind == "probability" and not 0.0 <= param <= 1.0:  # also refuses nan
            raise TeacherSpecError(f"teacher {name!r}: probability must be in [0, 1], not {param_text}")
        if kind == "count" and not (np.isfinite(param) and param >= 0 and param == int(param)):
            raise TeacherSpecError(f"teacher {name!r}: count must be a whole number ≥ 0, not {param_text}")
        if kind == "threshold" and not (np.isfinite(param) and param >= 0):
            raise TeacherSpecError(f"teacher {name!r}: threshold must be a finite number ≥ 0, not {param_text}")
    return TeacherSpec(name, param, _budget(name, budget_text))


def _budget(name: str, budget_text: str | None) -> int | None:
    budget: int | None = None
    if budget_text is not None:
        if name == "none":
            raise TeacherSpecError("teacher 'none' gives no feedback, so it takes no budget")
        try:
            budget = int(ascii_only(budget_text))
        except ValueError:
            budget = -1
        if budget < 0:
            raise TeacherSpecError(f"advice budget must be a whole number ≥ 0, not {budget_text!r}")
    return budget


def load_teacher_spec(spec: str) -> TeacherSpec:
    """Parse a spec and, for ``model:PATH``, fit the model now (to fail early on a bad path).

    Raises:
        UserError: for a bad spec, or logs that cannot be fitted.
    """
    parsed = parse_teacher(spec)
    if parsed.name == "model":
        from tui_irl.session.model_teacher import fit_model

        fit_model(parsed.path)
    return parsed


class Teacher:
    """Base class; :meth:`decide` judges one proposal.

    Args:
        spec: the parsed spec.
        plan: value iteration's result for the session's environment.
        rng: the session's generator (``noisy`` and ``probabilistic`` draw from it).
        reward_size: h, the size of the human reward given with feedback.
    """

    def __init__(self, spec: TeacherSpec, plan: Plan | None, rng: np.random.Generator, reward_size: float):
        self.spec = spec
        self.name = str(spec)
        self.who = f"teacher:{spec.name}"
        self.plan = plan
        self.rng = rng
        self.uniform = rng.random
        """Where ``noisy`` and ``probabilistic`` draw their numbers (a session's shared stream)."""
        self.h = float(reward_size)
        self.budget = spec.budget
        self.used = 0
        self._silent = (ACCEPT, 0.0, False)

    @property
    def remaining(self) -> int | None:
        """Feedback left in the budget, or None when there is no budget."""
        return None if self.budget is None else self.budget - self.used

    def get_state(self) -> int:
        """What changes as the teacher works (for undo)."""
        return self.used

    def set_state(self, state: int) -> None:
        """Restore :meth:`get_state` output."""
        self.used = state

    def decide(self, proposal) -> tuple[str, float, bool]:
        """Judge ``proposal``; returns ``(decision, human_reward, advised)``.

        The rule, in order: a spent budget, or a decision the teacher does not speak at
        (:meth:`speaks`), is a silent accept; a teacher with a :meth:`chance` draws one uniform
        number u and is *lucky* when u is below it; :meth:`judge` gives the verdict, and
        :meth:`feedback` turns it into the decision.
        """
        if self.budget is not None and self.used >= self.budget:
            return self._silent
        if not self.speaks(proposal.step):
            return self._silent
        state, action = proposal.state, proposal.action
        chance = self.chance(state, action)
        lucky = chance is not None and self.uniform() < chance
        verdict = self.judge(state, action, lucky)
        if verdict is not None:
            self.used += 1
        return self.feedback(verdict)

    def feedback(self, verdict: bool | None) -> tuple[str, float, bool]:
        """``(decision, human_reward, advised)`` of a verdict: +h, −h, or a silent accept."""
        if verdict is None:
            return self._silent
        return (ACCEPT, self.h, True) if verdict else (REJECT, -self.h, True)

    def speaks(self, step: int) -> bool:
        """Whether the teacher judges the session's decision number ``step`` at all."""
        return True

    def chance(self, state: int, action: int) -> float | None:
        """The probability of the draw that :meth:`judge` depends on, or None: no draw."""
        return None

    def judge(self, state: int, action: int, lucky: bool) -> bool | None:
        """True to accept, False to reject, None to stay silent (``lucky``: the draw's outcome)."""
        raise NotImplementedError

    def optimal(self, state: int, action: int) -> bool:
        """Whether ``action`` is optimal in ``state`` by Q*."""
        return bool(self.plan.optimal[state, action])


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
        return step < self.spec.param

    def judge(self, state, action, lucky):  # noqa: D102
        return self.optimal(state, action)


class Importance(Teacher):
    """The oracle where the Q*-spread of the state exceeds ``param``."""

    def judge(self, state, action, lucky):  # noqa: D102
        return self.optimal(state, action) if self.plan.spread(state) > self.spec.param else None


class Mistake(Teacher):
    """Rejects non-optimal actions where the Q*-spread exceeds ``param``; silent otherwise."""

    def judge(self, state, action, lucky):  # noqa: D102
        if self.plan.spread(state) > self.spec.param and not self.optimal(state, action):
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
        from tui_irl.session.model_teacher import ModelTeacher

        return ModelTeacher(parsed, plan, rng, reward_size, layout=layout, rates=rates)
    return TEACHERS[parsed.name](parsed, plan, rng, reward_size)
