"""A recorded session as a timeline that can be walked both ways, for the replay screen.

The timeline is the log's step and undo records in order — *frames* — and a *position* is how
many frames have happened (0 to ``len(timeline)``). At a position the timeline gives the Q-table,
the proposal then waiting, the last frame's effect and the finished episodes, all from the log
alone: each step record carries the Q row it left, so a frame knows the row before and after it,
and the table at any position is a checkpoint (one every :data:`CHECKPOINT_EVERY` frames) plus
at most that many row writes. Stepping back is as cheap as stepping forward.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeAlias

import numpy as np

from tui_irl.session.log import SessionLog

CHECKPOINT_EVERY = 256

Episodes: TypeAlias = tuple[dict, "Episodes"] | None
"""Finished episodes as a linked list, the last first: ``None`` or ``(record, rest)``."""


@dataclass(frozen=True)
class Frame:
    """One step or undo of the session."""

    kind: str
    """``step`` or ``undo``."""
    rec: dict
    """The step record (for an undo, the record of the step it took back)."""
    before: tuple[float, ...]
    """Q(state, ·) before the frame."""
    after: tuple[float, ...]
    """Q(state, ·) after the frame."""
    episodes: Episodes
    """The finished episodes after the frame, as a linked list: ``None`` or ``(record, rest)``."""
    n_episodes: int


def _episode_list(node: Episodes) -> list[dict]:
    out = []
    while node is not None:
        out.append(node[0])
        node = node[1]
    return out[::-1]


class Timeline:
    """The frames of a log, and the session's state at any position."""

    def __init__(self, log: SessionLog) -> None:
        self.log = log
        self.n_states = log.config.layout.n_cells
        frames: list[Frame] = []
        rows = np.zeros((self.n_states, 4))
        stack: list[Frame] = []  # frames of the steps in force (undo pops them)
        episodes: Episodes = None
        n_episodes = 0
        last_step: Frame | None = None
        for rec in log.records:
            kind = rec["type"]
            if kind == "step":
                s = rec["state"]
                before = tuple(rows[s])
                rows[s] = rec["q"]
                last_step = Frame("step", rec, before, tuple(rec["q"]), episodes, n_episodes)
                frames.append(last_step)
                stack.append(last_step)
            elif kind == "episode" and frames and frames[-1] is last_step:
                episodes, n_episodes = (rec, episodes), n_episodes + 1
                last_step = Frame("step", last_step.rec, last_step.before, last_step.after, episodes, n_episodes)
                frames[-1] = stack[-1] = last_step
            elif kind == "undo" and stack:
                undone = stack.pop()
                s = undone.rec["state"]
                rows[s] = undone.before
                ended = undone.rec["terminated"] or undone.rec["truncated"]
                if ended and episodes is not None and undone.episodes is episodes:
                    episodes, n_episodes = episodes[1], n_episodes - 1  # its episode goes too
                frames.append(Frame("undo", undone.rec, undone.after, undone.before, episodes, n_episodes))
                last_step = None
        self.frames = frames
        self._checkpoints: list[np.ndarray] = []
        table = np.zeros((self.n_states, 4))
        for i, frame in enumerate(frames):
            if i % CHECKPOINT_EVERY == 0:
                self._checkpoints.append(table.copy())
            table[frame.rec["state"]] = frame.after
        self._table = table  # the table at self._at
        self._at = len(frames)

    def __len__(self) -> int:
        return len(self.frames)

    def q_at(self, position: int) -> np.ndarray:
        """The Q-table after ``position`` frames (a view that the next call changes)."""
        position = max(0, min(len(self.frames), position))
        if abs(position - self._at) > CHECKPOINT_EVERY:
            base = min(position // CHECKPOINT_EVERY, len(self._checkpoints) - 1) if self._checkpoints else 0
            if self._checkpoints:
                self._table[:] = self._checkpoints[base]
                self._at = base * CHECKPOINT_EVERY
        table, frames = self._table, self.frames
        while self._at < position:
            frame = frames[self._at]
            table[frame.rec["state"]] = frame.after
            self._at += 1
        while self._at > position:
            self._at -= 1
            frame = frames[self._at]
            table[frame.rec["state"]] = frame.before
        return table

    def last(self, position: int) -> Frame | None:
        """The frame that brought the session to ``position`` (None at the start)."""
        return self.frames[position - 1] if position > 0 else None

    def waiting(self, position: int) -> dict | None:
        """The step record decided next at ``position``: the proposal then waiting.

        None if the next frame is an undo or the log ends.
        """
        if position < len(self.frames) and self.frames[position].kind == "step":
            return self.frames[position].rec
        return None

    def robot(self, position: int) -> int:
        """The robot's state at ``position``."""
        rec = self.waiting(position)
        if rec is not None:
            return rec["state"]
        last = self.last(position)
        if last is None:
            return 0
        return last.rec["state"] if last.kind == "undo" else last.rec["next_state"]

    def episodes(self, position: int) -> list[dict]:
        """The episode records finished at ``position``, oldest first."""
        last = self.last(position)
        return [] if last is None else _episode_list(last.episodes)

    def n_episodes(self, position: int) -> int:
        last = self.last(position)
        return 0 if last is None else last.n_episodes

    def episode(self, position: int) -> int | None:
        """The episode (0-based) at ``position``: the one of the decision waiting, else of the last.

        What the replay's timeline and status line both name; None before any record.
        """
        rec = self.waiting(position)
        if rec is None:
            last = self.last(position)
            rec = last.rec if last is not None else None
        return None if rec is None else rec["episode"]

    def episode_start(self, episode: int) -> int:
        """The position at which episode ``episode`` (0-based) begins, or the end if it never does."""
        for i, frame in enumerate(self.frames):
            if frame.kind == "step" and frame.rec["episode"] >= episode:
                return i
        return len(self.frames)
