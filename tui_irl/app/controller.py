"""What the app does with a session, free of Textual: decisions, reward sizes, auto-run, the end.

The app turns keys into calls on a :class:`Controller` and renders what it reports; the
controller turns them into calls on the :class:`~tui_irl.session.loop.Session`. Keeping this
layer free of widgets keeps learning logic out of the UI and lets tests drive it directly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from tui_irl.session.config import SessionConfig
from tui_irl.session.loop import Proposal, Session, Step
from tui_irl.session.writer import LogWriter, open_log

if TYPE_CHECKING:
    from tui_irl.analysis.metrics import SessionMetrics

# The log reader and the metrics are imported when a session finishes (and the memory log when
# a session is not written): the first screen needs neither.

REWARD_SIZES = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0)
"""The sizes ``[`` and ``]`` step through."""
SPEEDS = (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 5000)
"""Auto-run speeds in decisions per second, as ``<`` and ``>`` step through them."""
DEFAULT_SPEED = 10


@dataclass(frozen=True)
class Effect:
    """What the last decision did, for the status line."""

    step: Step
    delta: float
    """ΔQ(state, action)."""
    ended: str | None
    """The outcome if the decision ended an episode (goal, hazard, timeout), else None."""


def _nearest(values: tuple, x: float) -> int:
    return min(range(len(values)), key=lambda i: abs(values[i] - x))


class Controller:
    """One app session: the :class:`Session`, its log, and the person's settings.

    Args:
        config: the session's configuration.
        sessions_dir: where the log goes (None: the default sessions folder).
        log: False keeps the records in memory only.
        study: the header's ``study`` object for a session of a study (see
            :mod:`tui_irl.session.study`).
    """

    def __init__(self, config: SessionConfig, *, sessions_dir: str | Path | None = None,
                 log: bool = True, study: dict | None = None) -> None:
        self.config = config
        self.writer: LogWriter | None = open_log(config, sessions_dir, study=study) if log else None
        if log:
            self.memory = None
        else:
            from tui_irl.session.log import (
                MemoryLog,  # start-up time: the log reader and the metrics load after the first screen
            )

            self.memory = MemoryLog(config)
        self._start(Session(config, sink=self.writer or self.memory))

    @classmethod
    def from_session(cls, session: Session, writer: LogWriter) -> Controller:
        """A controller for a session that exists already (a branch rebuilt from a log)."""
        self = cls.__new__(cls)
        self.config = session.config
        self.writer = writer
        self.memory = None
        self._start(session)
        return self

    def _start(self, session: Session) -> None:
        config = self.config
        self.session = session
        self.size_index = _nearest(REWARD_SIZES, config.reward_size)
        self.pending: float | None = None
        """A human reward set with ``+`` or ``-`` for the next decision, or None."""
        self.speed_index = SPEEDS.index(DEFAULT_SPEED)
        self.effect: Effect | None = None
        self.shown_at = time.monotonic()
        self.metrics: SessionMetrics | None = None
        """The summary, once the episode budget is used up and the log closed."""
        self.failure: str | None = None
        """Why the log stopped being written, if it did."""

    # --- state ----------------------------------------------------------------------------------
    @property
    def proposal(self) -> Proposal | None:
        """The proposal waiting for a decision, or None once the session is finished or closed."""
        s = self.session
        return None if s.finished or s.closed or self.failure else s.propose()

    @property
    def reward_size(self) -> float:
        """The size h of the person's rewards: accept +h, reject −h."""
        return REWARD_SIZES[self.size_index]

    @property
    def speed(self) -> int:
        """Auto-run speed in decisions per second."""
        return SPEEDS[self.speed_index]

    @property
    def log_path(self) -> Path | None:
        return self.writer.path if self.writer is not None else None

    # --- a person's decisions -------------------------------------------------------------------
    def decide(self, decision: str) -> Effect:
        """The person accepts or rejects the waiting proposal.

        The human reward is the one set with ``+``/``-``, else +h for an accept and −h for a
        reject; the response time is measured from when the proposal was shown.
        """
        h = self.reward_size
        reward = self.pending if self.pending is not None else (h if decision == "accept" else -h)
        elapsed = (time.monotonic() - self.shown_at) * 1000.0
        step = self.session.feedback(decision, reward, who="human", response_ms=round(elapsed, 1))
        self.pending = None
        return self._after(step)

    def teacher_step(self) -> Effect:
        """One decision by the session's teacher."""
        return self._after(self.session.teacher_step())

    def run(self, count: int, budget_s: float = 0.004) -> int:
        """Up to ``count`` teacher decisions, for at most ``budget_s`` seconds (auto-run).

        Returns:
            How many were made (fewer if the session finished or the time ran out).
        """
        session = self.session
        deadline = time.perf_counter() + budget_s
        done = 0
        step = None
        while done < count and not session.finished:
            step = session.teacher_step()
            done += 1
            if done % 16 == 0 and time.perf_counter() > deadline:
                break
        if step is not None:
            self._after(step)
        self.flush()  # what this frame decided is in the file before the screen shows it
        return done

    def _after(self, step: Step) -> Effect:
        ended = None
        if step.terminated or step.truncated:
            ended = self.session.episodes[-1].outcome if self.session.episodes else None
        self.effect = Effect(step, step.delta, ended)
        self.shown_at = time.monotonic()
        return self.effect

    def undo(self) -> Proposal:
        """Take the last step back."""
        p = self.session.undo()
        last = self.session.last_step
        self.effect = Effect(last, last.delta, None) if last is not None else None
        self.shown_at = time.monotonic()
        return p

    # --- settings ---------------------------------------------------------------------------------
    def set_pending(self, sign: int) -> None:
        """``+`` / ``-``: the next decision carries +h or −h; the same key again clears it."""
        value = sign * self.reward_size
        self.pending = None if self.pending == value else value

    def resize_reward(self, step: int) -> None:
        """``]`` / ``[``: a larger or smaller reward size (a pending reward follows)."""
        self.size_index = max(0, min(len(REWARD_SIZES) - 1, self.size_index + step))
        if self.pending is not None:
            self.pending = self.reward_size if self.pending > 0 else -self.reward_size

    def change_speed(self, step: int) -> None:
        """``>`` / ``<``: a faster or slower auto-run."""
        self.speed_index = max(0, min(len(SPEEDS) - 1, self.speed_index + step))

    # --- the end ----------------------------------------------------------------------------------
    def finish(self) -> SessionMetrics:
        """The budget is used up: close the log and compute the summary from it."""
        self.session.close("completed")
        from tui_irl.analysis.metrics import (
            session_metrics,  # start-up time: the log reader and the metrics load after the first screen
        )
        from tui_irl.session.log import (
            read_log,  # start-up time: the log reader and the metrics load after the first screen
        )

        if self.writer is not None:
            log = read_log(self.writer.path)
        else:
            assert self.memory is not None  # without a log file the records are kept in memory
            log = self.memory.log()
        self.metrics = session_metrics(log)
        return self.metrics

    def resume(self, episodes: int) -> None:
        """Go on for ``episodes`` more after the summary (the log records a resume)."""
        self.session.resume(episodes)
        self.metrics = None
        self.shown_at = time.monotonic()

    def close(self, reason: str = "quit") -> None:
        """Close the session and its log (idempotent)."""
        self.session.close(reason)

    def flush(self) -> None:
        """Hand the log's queued records to the writer (when auto-run pauses, and on a timer)."""
        if self.writer is not None and not self.writer.closed and self.failure is None:
            self.writer.flush()

    # --- derived views ----------------------------------------------------------------------------
    def curves(self) -> tuple[list[int], list[float], list[float]]:
        """Steps per episode, total reward per episode and its running mean (Figs. 5 and 6)."""
        episodes = self.session.episodes
        steps = [e.steps for e in episodes]
        rewards = [e.env_reward for e in episodes]
        if not rewards:
            return steps, rewards, []
        from tui_irl.analysis.metrics import (
            running_mean,  # start-up time: the log reader and the metrics load after the first screen
        )

        return steps, rewards, running_mean(rewards).tolist()

    def mean_q(self) -> list[float]:
        """Mean Q-value of each action over all states (Fig. 7)."""
        return self.session.q.mean(axis=0).tolist()
