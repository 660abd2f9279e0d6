"""What every teacher is: its name, parsed and checked, and the base class with its decision rule.

A name as written: ``noisy:0.2``, ``early:200@50``, ``model:PATH``; the base class: :class:`Teacher`.

The teachers themselves are :mod:`tui_irl.session.teachers` (and the fitted one
:mod:`tui_irl.session.model_teacher`); the configuration and the log reader check a name here
without loading them.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tui_irl.base.errors import UserError
from tui_irl.base.limits import BoundsError, ascii_only

if TYPE_CHECKING:  # annotations only: the configuration checks a teacher's name without numpy
    from collections.abc import Callable

    import numpy as np

    from tui_irl.core.planning import Plan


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

    @property
    def logs(self) -> str:
        """``model``'s logs (:attr:`path`).

        Raises:
            TeacherSpecError: for a teacher that names none.
        """
        if self.path is None:
            raise TeacherSpecError(f"teacher {self} names no logs to fit")
        return self.path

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
    budget: str | None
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
    if kind is None:
        if param_text is not None:
            raise TeacherSpecError(f"teacher {name!r} takes no parameter (got {spec!r})")
        return TeacherSpec(name, None, _budget(name, budget_text))
    if param_text is None or not param_text.strip():
        example = {"probability": "0.2", "count": "200", "threshold": "2", "path": "sessions/"}[kind]
        raise TeacherSpecError(f"teacher {name!r} needs a {kind}, as in {name}:{example}")
    if kind == "path":
        return TeacherSpec(name, None, _budget(name, budget_text), path=param_text.strip())
    try:
        param = float(ascii_only(param_text))
    except BoundsError as exc:
        raise TeacherSpecError(f"teacher {name!r}: {kind} {exc}") from None
    except ValueError:
        raise TeacherSpecError(f"teacher {name!r}: {kind} must be a number, not {param_text!r}") from None
    if kind == "probability" and not 0.0 <= param <= 1.0:  # also refuses nan
        raise TeacherSpecError(f"teacher {name!r}: probability must be in [0, 1], not {param_text}")
    if kind == "count" and not (math.isfinite(param) and param >= 0 and param == int(param)):
        raise TeacherSpecError(f"teacher {name!r}: count must be a whole number ≥ 0, not {param_text}")
    if kind == "threshold" and not (math.isfinite(param) and param >= 0):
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


ACCEPT, REJECT = "accept", "reject"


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
        self.uniform: Callable[[], float] = rng.random
        """Where ``noisy`` and ``probabilistic`` draw their numbers (a session's shared stream)."""
        self.h = float(reward_size)
        self.param = math.nan if spec.param is None else spec.param
        """The spec's parameter (nan for a teacher that takes none)."""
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

    def _plan(self) -> Plan:
        if self.plan is None:
            raise ValueError(f"teacher {self.name} judges by Q* and has no plan of the environment")
        return self.plan

    def optimal(self, state: int, action: int) -> bool:
        """Whether ``action`` is optimal in ``state`` by Q*."""
        return bool(self._plan().optimal[state, action])

    def spread(self, state: int) -> float:
        """How much the choice matters in ``state``: Q*'s :meth:`~tui_irl.core.planning.Plan.spread`."""
        return self._plan().spread(state)
