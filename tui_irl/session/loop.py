"""The interaction loop every front end drives: propose → feedback → learn.

::

    session = Session(SessionConfig(teacher="oracle", seed=1))
    while not session.finished:
        proposal = session.propose()           # state, action, explored, ε, Q row
        step = session.feedback("accept")      # or "reject", a human reward, who decided
    session.close()

The Textual app, the headless runner and replay all call these same methods. A teacher's
decision and a person's go through :meth:`Session.feedback` alike (:meth:`Session.teacher_step`
asks the teacher, then calls it).

Feedback modes (``SessionConfig.mode``; h is the human reward given with the decision):

* ``replace`` — the reference study's Fig. 2/3 as its text describes them: the action is
  executed either way; accepted, the update uses the environment reward; rejected, it uses the
  human reward *in place of* the environment reward. (The study's listings print the
  environment reward in both branches; its prose says the human reward is observed on a
  reject. This mode follows the prose; ``shape`` is the additive reading.)
* ``shape`` — the action is executed; the update uses environment reward + h (accept gives +h,
  reject −h by default), TAMER+RL-style reward shaping.
* ``veto`` — a rejected action is not executed: ``Q(s, a)`` moves towards h alone (a one-step
  target with no successor, so the agent learns that the action is unwanted here), the robot
  stays, and the agent proposes again from the same cell. Vetoed decisions are logged but not
  counted as steps of the episode.

  SARSA under ``veto``: a′ is the next action *executed*, as on-policy learning wants (the
  target follows the actions the robot really takes; a vetoed proposal is never taken). So the
  update of an executed step waits until the next action is executed, and is made then, with
  ``Q(s′, a′)`` as it is at that moment; the vetoes in between are learnt as usual. The step's
  log record waits with it (and the records made meanwhile wait behind it), so the log still
  changes one Q entry per record — with one exception: a veto of the waiting update's own
  entry (the robot stayed, and the same action was proposed and vetoed) is learnt at once, so
  its record shows its own update, and the waiting update lands on it afterwards: the next
  executed record of that cell shows the landed value too (or the end record, when the session
  closes first). An episode's last step bootstraps from the proposal drawn for it (truncation)
  or not at all (termination); closing the session makes a waiting update with the proposal
  then waiting. An undo of the step that made a waiting update takes back the step but not
  that update, which is logged already.

The human reward of a record (and an episode's total) is the part that entered the update:
all of it in ``shape`` and on a reject, none on an accept in ``replace`` or ``veto`` (recorded
as 0; see :func:`human_reward_used`). These are the record rules of log schema 3. Schemas 1
and 2 record the human reward as given, and a veto of a waiting SARSA update's entry there
shows that update's value; ``Session(config, schema=2)`` makes its records so (the learning is
the same), and replay verifies a log by the rules of its header's schema.

Everything random — start cells, ε-greedy choices and tie-breaks, noisy teachers — comes from
one ``numpy.random.Generator`` made from ``config.seed``; undo restores its state exactly.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np

from tui_irl.base.errors import UserError
from tui_irl.base.limits import MAX_REWARD
from tui_irl.core.agents import AGENTS, TabularAgent
from tui_irl.core.env import Warehouse
from tui_irl.core.planning import Plan, value_iteration
from tui_irl.core.rng import UniformStream
from tui_irl.core.rules import egreedy
from tui_irl.session.config import SessionConfig
from tui_irl.session.logline import SCHEMA, SELF_CONTAINED
from tui_irl.session.modes import defers_update, executes, human_reward_used, learned_reward
from tui_irl.session.teachers import ACCEPT, REJECT, Teacher, make_teacher, needs_plan, parse_teacher

if TYPE_CHECKING:
    from tui_irl.session.model_teacher import FittedRates

GOAL, HAZARD, TIMEOUT = "goal", "hazard", "timeout"
DEFAULT_UNDO_DEPTH = 1_000
_RESERVE = 16
"""Random numbers kept ready before each decision: one draws at most six (teacher 1, SARSA's
next action 2, a new episode's start cell 1 and first proposal 2)."""


def _finite_reward(value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"human reward must be a number, not {value!r}") from None
    if x - x != 0.0:
        raise ValueError(f"human reward must be a finite number, not {value!r}")
    if abs(x) > MAX_REWARD:  # the bound of every reward: totals and Q-values stay finite
        raise ValueError(f"human reward must be in [-{MAX_REWARD:.0f}, {MAX_REWARD:.0f}], not {value!r}")
    return x + 0.0  # -0.0 becomes 0.0: the same reward, and one text for it in the log


class SessionError(UserError):
    """A call that does not fit the session's state (no proposal waiting, nothing to undo)."""


class Proposal(NamedTuple):
    """What the agent proposes to do next, waiting for a decision."""

    step: int
    """Index of this decision in the whole session (0-based; an undone step's index is reused)."""
    episode: int
    """Episode index (0-based)."""
    t: int
    """Executed steps so far in the episode."""
    state: int
    """The robot's cell as a state index."""
    action: int
    """The proposed action (0 UP, 1 DOWN, 2 LEFT, 3 RIGHT)."""
    explored: bool
    """True if ε-greedy drew a random action, False if it took a greedy one."""
    epsilon: float
    """ε in effect."""
    q: list
    """Q(state, ·) when the proposal was made."""


class Step(NamedTuple):
    """One decision and what it did: the content of a ``step`` log record (``delta`` aside)."""

    step: int
    episode: int
    t: int
    state: int
    action: int
    explored: bool
    epsilon: float
    decision: str
    """``accept`` or ``reject``."""
    who: str
    """``human`` or ``teacher:<name>``."""
    feedback: bool
    """Whether the decider gave feedback (always for a person; teachers may stay silent)."""
    human_reward: float
    """The human reward that entered the update (0 where the mode ignores it: see
    :func:`human_reward_used`)."""
    env_reward: float
    reward: float
    """The reward the update used."""
    executed: bool
    """False only for a vetoed action."""
    next_state: int
    terminated: bool
    truncated: bool
    q: list
    """Q(state, ·) after the update."""
    response_ms: float | None
    delta: float
    """ΔQ(state, action) of the update (not logged: it is q minus the proposal's row)."""

    def as_record(self) -> dict[str, Any]:
        """The step's log record as a dict (``type`` first, as the log writes it)."""
        rec: dict[str, Any] = {"type": "step"}
        rec.update(zip(STEP_FIELDS, self[:-1], strict=True))
        return rec


STEP_FIELDS = Step._fields[:-1]
"""The fields of a ``step`` log record, in the order the log writes them."""


class Episode(NamedTuple):
    """The summary of a finished episode: the content of an ``episode`` log record."""

    episode: int
    steps: int
    """Executed steps."""
    env_reward: float
    """Total environment reward (+10 goal, −10 hazard, 0 timeout with the default rewards)."""
    human_reward: float
    """Total human reward that entered the episode's updates."""
    outcome: str
    """``goal``, ``hazard`` or ``timeout``."""
    epsilon: float
    """ε in effect during the episode (it decays after it)."""
    explored: float
    """Share of the executed steps whose action was exploratory."""
    feedback: int
    """Decisions with feedback from the person or teacher."""
    decisions: int
    """All decisions, vetoed ones included."""

    def as_record(self) -> dict[str, Any]:
        """The episode's log record as a dict."""
        rec: dict[str, Any] = {"type": "episode"}
        rec.update(zip(self._fields, self, strict=True))
        return rec


@dataclass(slots=True)
class _Tally:
    """What the running episode has added up so far (its executed steps are the env's ``t``)."""

    first_step: int
    """The session step the episode began at."""
    env_reward: float = 0.0
    human_reward: float = 0.0
    feedback: int = 0
    explored: int = 0


class Sink(Protocol):
    """Where a session reports what happens (the log writer; replay's checker).

    The session passes every argument by position, so a sink may name its parameters as it likes.

    A sink may also have ``row_changed(state)``: the session calls it when a waiting SARSA
    update lands on an entry whose last record showed another value (a veto of that entry came
    in between), so the next record of ``state`` changes two entries (the log writer then writes
    that row afresh). And it may have ``teacher_model``: the fitted rates
    (:class:`~.model_teacher.FittedRates`) its log's header records, which a ``model:PATH``
    teacher then decides by.
    """

    def step(self, step: Step, /) -> None: ...
    def undo(self, step: int, episode: int, t: int, state: int, /) -> None: ...
    def episode(self, episode: Episode, /) -> None: ...
    def end(self, session: Session, reason: str, /) -> None: ...
    def resume(self, session: Session, episodes: int, /) -> None: ...


class _Pending:
    """An executed step whose SARSA update waits for the next action taken (``veto`` mode).

    Its record and those of the decisions made meanwhile (vetoes, undos) are held in
    :attr:`held` and reach the sink in order once the update is made.
    """

    __slots__ = ("s", "a", "reward", "ns", "held", "done", "value")

    def __init__(self, s: int, a: int, reward: float, ns: int) -> None:
        self.s, self.a, self.reward, self.ns = s, a, reward, ns
        self.held: list = []
        """The executed step's record (its Q row and ΔQ still to come), then vetoes and undos."""
        self.done = False
        self.value = 0.0
        """Q(s, a) right after the update, once it is made."""


def make_agent(config: SessionConfig, n_states: int, n_actions: int, rng: np.random.Generator) -> TabularAgent:
    """The agent a configuration names."""
    return AGENTS[config.algo](n_states=n_states, n_actions=n_actions, rng=rng, **config.agent_settings())


class Session:
    """One interactive training session.

    Args:
        config: what to train and how.
        sink: receives every step, undo, episode and the end (a :class:`~.log.LogWriter`);
            None keeps nothing.
        undo_depth: how many steps :meth:`undo` can take back; 0 keeps no snapshots (the
            fastest, for scripts).
        buffered_rng: draw the generator's numbers a block at a time (the same numbers; see
            :mod:`tui_irl.core.rng`). Only a test turns it off, to prove that.
        schema: the log schema whose record rules the records follow: 3 (the default, what
            the writer writes) or 1 and 2 (the human reward as given, used or not; a veto of a
            waiting SARSA update's entry showing that update's value). The learning is the same;
            replay passes a log's schema.
        teacher_model: the rates a ``model:PATH`` teacher decides by (a log's
            :attr:`~.log.SessionLog.teacher_model`, read back); without them, the sink's
            ``teacher_model``, else a fit of the logs PATH names, made now.

    Raises:
        ValueError: for a schema that is no log schema.
    """

    def __init__(self, config: SessionConfig, *, sink: Sink | None = None,
                 undo_depth: int = DEFAULT_UNDO_DEPTH, buffered_rng: bool = True,
                 schema: int = SCHEMA, teacher_model: FittedRates | None = None) -> None:
        if isinstance(schema, bool) or schema not in range(1, SCHEMA + 1):
            raise ValueError(f"no log schema {schema!r} (1 to {SCHEMA})")
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        self.env = Warehouse(
            layout=config.layout, max_steps=config.max_steps, goal_reward=config.goal_reward,
            hazard_reward=config.hazard_reward, step_reward=config.step_reward,
            cell_size=config.cell_size, rng=self.rng,
        )
        self.agent = make_agent(config, self.env.n_states, self.env.n_actions, self.rng)
        spec = parse_teacher(config.teacher)
        self._plan: Plan | None = None
        if teacher_model is None:
            teacher_model = getattr(sink, "teacher_model", None)
        self.teacher: Teacher = make_teacher(
            spec, self.plan if needs_plan(spec) else None, self.rng, config.reward_size, layout=config.layout,
            rates=teacher_model,
        )
        self.stream = UniformStream(self.rng) if buffered_rng else None
        # What the hot path checks before each decision (a full dummy list without a stream).
        self._waiting = self.stream.waiting if self.stream is not None else [0.0] * _RESERVE
        if self.stream is not None:
            self.stream.reserve(_RESERVE)
            self.env.uniform = self.agent.uniform = self.teacher.uniform = self.stream.random
        self.sink = sink
        self.reward_size = config.reward_size
        """h: the human reward of an accept (+h) or reject (−h) when none is given."""
        self.episodes_target = config.episodes
        """Episodes in the budget; :meth:`extend` raises it."""
        self.episodes: list[Episode] = []
        """Summaries of the finished episodes."""
        self.last_step: Step | None = None
        """The most recent step (None at the start and after undoing the first)."""
        self.step_count = 0
        """Decisions made so far (undone ones excluded)."""
        self.closed = False
        self._busy = False
        self._proposal: Proposal | None = None
        self._silent_teacher = spec.name == "none"
        self._sarsa = config.algo == "sarsa"
        self._defer = defers_update(config.algo, config.mode)
        """SARSA under veto: an executed step's update waits for the next action executed."""
        self._pending: _Pending | None = None
        self._old_records = schema < SELF_CONTAINED
        """Records by the rules of schemas 1 and 2."""
        self._accept_counts = self._old_records or human_reward_used(config.mode, ACCEPT)
        """Whether an accept's human reward goes into its record (a reject's always does)."""
        self._goal = self.env.layout.index(self.env.layout.goal)
        self._undo: deque | None = deque(maxlen=undo_depth) if undo_depth > 0 else None
        self._new_episode()

    # --- properties ---------------------------------------------------------------------------
    @property
    def plan(self) -> Plan:
        """Value iteration on the environment with the session's γ (computed once, lazily)."""
        if self._plan is None:
            self._plan = value_iteration(self.env, self.config.gamma)
        return self._plan

    @property
    def q(self) -> np.ndarray:
        """The agent's Q-table."""
        return self.agent.q

    @property
    def episode(self) -> int:
        """Index of the current episode (equals the number of finished ones)."""
        return len(self.episodes)

    @property
    def finished(self) -> bool:
        """True once the episode budget is used up (no proposal waits)."""
        return self._proposal is None

    @property
    def cut_mid_step(self) -> bool:
        """True if an exception stopped a step half-way (its update made, its record not).

        :meth:`close` then writes no end record, so the log ends at its last complete step.
        """
        return self._busy

    @property
    def can_undo(self) -> bool:
        """Whether :meth:`undo` has a step to take back."""
        return bool(self._undo) and not self.closed

    # --- the loop -----------------------------------------------------------------------------
    def _new_episode(self) -> None:
        if len(self.episodes) >= self.episodes_target:
            self._proposal = None
            return
        state, _ = self.env.reset()
        self._tally = _Tally(first_step=self.step_count)
        self._proposal = self._propose(state)

    def _propose(self, state: int) -> Proposal:
        """The agent's proposal in ``state`` (the robot's cell)."""
        agent = self.agent
        row = agent.q[state].tolist()
        action, explored = egreedy(row, agent.epsilon, agent.uniform)  # agent.act's rule, on this row
        return Proposal(self.step_count, len(self.episodes), self.env.t, state, action, explored,
                        self.agent.epsilon, row)

    def propose(self) -> Proposal:
        """The proposal waiting for a decision (the same object until :meth:`feedback`).

        Raises:
            SessionError: if the session is finished.
        """
        p = self._proposal
        if p is None:
            raise SessionError("the session is finished: no proposal is waiting")
        return p

    def feedback(self, decision: str, human_reward: float | None = None, *, who: str = "human",
                 feedback: bool = True, response_ms: float | None = None) -> Step:
        """Decide on the waiting proposal, execute it (unless vetoed) and learn.

        Args:
            decision: ``"accept"`` or ``"reject"``.
            human_reward: the human reward; None gives +h for an accept and −h for a reject.
            who: ``"human"`` or ``"teacher:<name>"``.
            feedback: whether this decision counts as feedback (a silent teacher passes False).
            response_ms: how long the person took, for the effort metrics.

        Returns:
            The :class:`Step` that was made (also sent to the sink).

        Raises:
            SessionError: if no proposal is waiting or the session is closed.
            ValueError: for a decision that is neither accept nor reject, or a reward that is not
                a finite number.
        """
        if decision != ACCEPT and decision != REJECT:
            raise ValueError(f"decision must be 'accept' or 'reject', not {decision!r}")
        if human_reward is None:
            human_reward = self.reward_size if decision == ACCEPT else -self.reward_size
        else:
            human_reward = _finite_reward(human_reward)
        if response_ms is not None:
            response_ms = _finite_reward(response_ms)
        self._check_open()
        if self._undo is not None:
            self._undo.append(self._snapshot())
        return self._decide(decision, human_reward, who, bool(feedback), response_ms)

    def teacher_step(self) -> Step:
        """Let the session's teacher decide on the waiting proposal.

        Raises:
            SessionError: if the session is finished or closed.
        """
        if self.closed or self._proposal is None:
            self._check_open()
        if self._undo is not None:  # before the teacher draws or spends its budget
            self._undo.append(self._snapshot())
        if self._silent_teacher:  # plain RL: no need to ask
            return self._decide(ACCEPT, 0.0, "teacher:none", False, None)
        if len(self._waiting) < _RESERVE and self.stream is not None:
            self.stream.reserve(_RESERVE)
        decision, human_reward, advised = self.teacher.decide(self._proposal)
        return self._decide(decision, human_reward, self.teacher.who, advised, None)

    def _check_open(self) -> None:
        if self.closed:
            raise SessionError("the session is closed")
        if self._proposal is None:
            raise SessionError("the session is finished: no proposal is waiting")

    def _decide(self, decision: str, human_reward: float, who: str, feedback: bool,
                response_ms: float | None) -> Step:
        # The caller has checked that the session is open and taken the undo snapshot.
        p = self._proposal
        assert p is not None
        if len(self._waiting) < _RESERVE and self.stream is not None:
            self.stream.reserve(_RESERVE)
        self._busy = True  # until the step is recorded and the next proposal made
        agent = self.agent
        s, a = p.state, p.action
        mode = self.config.mode
        chosen = None  # SARSA's next proposal, drawn before its update
        executed = executes(mode, decision)
        if executed:
            if self._pending is not None:  # SARSA under veto: a is the next action taken
                self._resolve(a)
            ns, env_r, term, trunc, _ = self.env.step(a)
            reward = learned_reward(mode, decision, env_r, human_reward)
            if self._sarsa and not term:
                chosen = self._propose(ns)
                if self._defer and not trunc:  # the update waits for the next action taken
                    self._pending = _Pending(s, a, reward, ns)
                    delta = 0.0
                else:
                    delta = agent.update(s, a, reward, ns, False, chosen.action)
            else:
                delta = agent.update(s, a, reward, ns, term)
        else:  # veto: not executed; Q(s, a) learns the human reward alone
            ns, env_r, term, trunc = s, 0.0, False, False
            reward = learned_reward(mode, decision, env_r, human_reward)
            delta = agent.update(s, a, reward, s, True)
        if decision == ACCEPT and not self._accept_counts:  # the update did not use it
            human_reward = 0.0
        step = Step(p.step, p.episode, p.t, s, a, p.explored, p.epsilon, decision, who, feedback,
                    human_reward, env_r, reward, executed, ns, term, trunc, agent.q[s].tolist(),
                    response_ms, delta)
        self.step_count = p.step + 1
        tally = self._tally
        if feedback:
            tally.feedback += 1
            tally.human_reward += human_reward
        if env_r:
            tally.env_reward += env_r
        if p.explored and executed:
            tally.explored += 1
        self.last_step = step
        if self._pending is not None:  # a record waits until the update before it is made
            self._pending.held.append(step)
        elif self.sink is not None:
            self.sink.step(step)
        if term or trunc:
            self._end_episode(ns, term)
        elif chosen is None:
            self._proposal = self._propose(ns)
        else:  # SARSA chose before its update, which changes the row if the robot stayed
            self._proposal = chosen._replace(step=self.step_count, q=agent.q[ns].tolist())
        self._busy = False
        return step

    def _resolve(self, next_action: int) -> None:
        """Make the waiting SARSA update with ``next_action`` as a′, then send the held records.

        The executed step's record gets its Q row and ΔQ now; the vetoes (and undos) made
        while it waited follow it to the sink in their order.
        """
        w = self._pending
        assert w is not None
        self._pending = None
        agent = self.agent
        delta = agent.update(w.s, w.a, w.reward, w.ns, False, next_action)
        w.value = agent.q.item(w.s, w.a)
        w.done = True
        # A log record changes one Q entry, its own (the log writer and every reader rely on
        # it): the executed step's record shows its row as it was then with the update made,
        # and the records held after it that show the same row (the robot stayed) show that
        # entry's new value too — up to a veto of that same entry, whose record shows its own
        # update (learnt before this one); from there on the rows are the agent's, and the
        # update lands after them, in the row of the next record of that cell.
        held = w.held
        patching = True
        before: list[bool] = []  # for each step held (undone ones dropped): patching before it
        for i in range(len(held)):
            rec = held[i]
            if type(rec) is not Step:  # an undo takes back the last step held
                if before:
                    patching = before.pop()
                continue
            before.append(patching)
            if rec.state == w.s:
                if i and rec.action == w.a and not self._old_records:
                    patching = False
                if patching:
                    row = list(rec.q)
                    row[w.a] = w.value
                    held[i] = rec._replace(q=row)
        held[0] = held[0]._replace(delta=delta)
        self._emit(held)
        if not patching and self.sink is not None:  # the landed value is not in the last row shown
            changed = getattr(self.sink, "row_changed", None)
            if changed is not None:
                changed(w.s)

    def _emit(self, held: list) -> None:
        """Send held step records and undos to the sink, in their order."""
        sink = self.sink
        if sink is not None:
            for rec in held:
                if type(rec) is Step:
                    sink.step(rec)
                else:
                    sink.undo(*rec)

    def _end_episode(self, final_state: int, terminated: bool) -> None:
        tally = self._tally
        steps = self.env.t
        if not terminated:
            outcome = TIMEOUT
        elif final_state == self._goal:
            outcome = GOAL
        else:
            outcome = HAZARD
        agent = self.agent
        summary = Episode(len(self.episodes), steps, tally.env_reward, tally.human_reward, outcome,
                          agent.epsilon, tally.explored / steps if steps else 0.0, tally.feedback,
                          self.step_count - tally.first_step)
        self.episodes.append(summary)
        agent.end_episode()
        if self.sink is not None:
            self.sink.episode(summary)
        self._new_episode()

    def extend(self, episodes: int) -> None:
        """Raise the episode budget by ``episodes`` and continue (after the summary screen)."""
        if episodes < 1:
            raise SessionError("extend needs at least one more episode")
        if self.closed:
            raise SessionError("the session is closed")
        was_finished = self.finished
        self.episodes_target += episodes
        if was_finished:
            if self.stream is not None:
                self.stream.reserve(_RESERVE)
            self._new_episode()

    def resume(self, episodes: int) -> None:
        """Continue a closed session for ``episodes`` more (the app's "continue").

        The sink records a ``resume`` with the new budget, and the session goes on where it
        stopped.

        Raises:
            SessionError: if the session is not closed, or ``episodes`` is below 1.
        """
        if episodes < 1:
            raise SessionError("resume needs at least one more episode")
        if not self.closed:
            raise SessionError("the session is not closed: extend it instead")
        if self._busy:
            raise SessionError("the session stopped half-way through a step and cannot go on")
        if self.sink is not None:
            self.sink.resume(self, self.episodes_target + episodes)
        self.closed = False
        self.extend(episodes)

    # --- undo ---------------------------------------------------------------------------------
    def _snapshot(self) -> tuple:
        p = self._proposal
        assert p is not None  # only a decision on a proposal is snapshot
        rng_state = self.stream.get_state() if self.stream is not None else self.rng.bit_generator.state
        return (
            p, self.step_count, replace(self._tally), len(self.episodes), self.agent.epsilon,
            self.agent.q[p.state].copy(), self.env.s, self.env.t, self.env.lastaction,
            rng_state, self.teacher.get_state(), self.last_step, self.episodes_target, self._pending,
        )

    def undo(self) -> Proposal:
        """Take back the last step: Q-table, ε, robot, episode tallies and random state.

        Returns:
            The proposal that was waiting before that step (waiting again now).

        Raises:
            SessionError: if there is nothing to undo, or the session is closed.
        """
        if self.closed:
            raise SessionError("the session is closed")
        if not self._undo:
            raise SessionError("nothing to undo")
        (p, step_count, tally, n_episodes, epsilon, row, env_s, env_t, lastaction, rng_state,
         teacher_state, last_step, target, waiting) = self._undo.pop()
        undone, current = self.last_step, self._pending
        self.agent.q[p.state] = row
        self._pending = waiting
        if waiting is not None and waiting.done:
            # The undone decisions came after that update was made and logged: it stays.
            self._pending = None
            self.agent.q[waiting.s, waiting.a] = waiting.value
        self.agent.epsilon = epsilon
        self.env.set_state(env_s, env_t)
        self.env.lastaction = lastaction
        if self.stream is not None:
            self.stream.set_state(rng_state)
        else:
            self.rng.bit_generator.state = rng_state
        self.teacher.set_state(teacher_state)
        del self.episodes[n_episodes:]
        self._tally = tally
        self.step_count = step_count
        self.last_step = last_step
        # The episode budget is not taken back: a resume (or an extend) stays in the log, so an
        # undo across it keeps the larger budget (else the session would end as "completed"
        # short of the budget its log gives).
        self.episodes_target = max(target, self.episodes_target)
        self._proposal = p
        undo = (p.step, p.episode, p.t, p.state)
        if current is not None and any(rec is undone for rec in current.held):  # not logged yet
            if current is waiting:  # a veto while an update waits: the undo waits with it
                current.held.append(undo)
                return p
            # The undone step is the executed one that was waiting: its record (no update
            # made) and what was held after it go to the log now, then the undo.
            self._emit(current.held)
        if self.sink is not None:
            self.sink.undo(*undo)
        return p

    # --- closing ------------------------------------------------------------------------------
    def close(self, reason: str | None = None) -> None:
        """Finish the session: the sink gets the end (with the final Q-table). Idempotent.

        ``reason`` defaults to ``completed`` once the episode budget is used up, else ``quit``.

        If an exception stopped a step half-way (the Q-table updated, the step not yet recorded),
        no end record is written — its Q-table would not match the recorded steps — and the
        log ends as a crashed one does, valid up to its last complete step.
        """
        if self.closed:
            return
        if reason is None:
            reason = "completed" if self.finished else "quit"
        self.closed = True
        if self._pending is not None and not self._busy:  # a′: the action proposed next
            assert self._proposal is not None  # an update waits only within an episode
            self._resolve(self._proposal.action)
        if self.sink is None:
            return
        if self._busy:
            close = getattr(self.sink, "close", None)
            if close is not None:
                close()
        else:
            self.sink.end(self, reason)

    def __enter__(self) -> Session:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close("completed" if self.finished else "quit")
        elif issubclass(exc_type, KeyboardInterrupt):
            self.close("interrupted")
        else:
            self.close("error")
