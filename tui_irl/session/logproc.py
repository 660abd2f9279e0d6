"""The session log's writer process: turns packed records into JSON lines and appends them.

Formatting a JSON line costs a few microseconds of Python, as much as the learning step itself,
so :class:`~tui_irl.session.log.LogWriter` packs each record into a few dozen bytes and sends it
down a pipe to this process, which formats and writes on the other core. It runs as a plain
script (``python -I -S logproc.py FD N_ACTIONS``), importing the standard library only, and
exits when the pipe closes, after writing and syncing everything it received — so the log keeps
every record the session sent even if the session's process dies.

Frames on stdin (little-endian), each a tag byte and a payload:

``S`` step, :data:`STEP_HEAD` + ``N_ACTIONS`` doubles (the Q row) + :data:`STEP_TAIL`
``E`` episode, :data:`EPISODE`
``U`` undo, :data:`UNDO` (the undone step, its episode, t and state)
``W`` a decider name: ``<H`` id, ``<H`` length, UTF-8
``J`` a ready line: ``<I`` length, UTF-8 (the end record)
``F`` sync: ``<I`` token; written back on stdout once everything before it is on disk

On a write error the process prints one line to stderr and exits with status 3.
"""

from __future__ import annotations

import json
import os
import struct
import sys

STEP_HEAD = struct.Struct("<qqiiB?d?H?ddd?i??")
"""step, episode, t, state, action, explored, epsilon, rejected, who id, feedback,
human reward, env reward, reward, executed, next state, terminated, truncated."""
STEP_TAIL = struct.Struct("<?d")
"""has response time, response time in ms."""
EPISODE = struct.Struct("<qqddBddqq")
"""episode, steps, env reward, human reward, outcome id, epsilon, explored share, feedback, decisions."""
UNDO = struct.Struct("<qqii")
SHORT = struct.Struct("<H")
LONG = struct.Struct("<I")
OUTCOMES = ("goal", "hazard", "timeout")
_BOOL = ("false", "true")
_DECISION = ("accept", "reject")


def step_struct(n_actions: int) -> struct.Struct:
    """The whole packed layout of a step record with ``n_actions`` Q values."""
    return struct.Struct(STEP_HEAD.format + f"{n_actions}d" + STEP_TAIL.format[1:])


class Formatter:
    """Formats unpacked records as JSON lines, reusing text that did not change.

    Floats are written with ``repr``, which round-trips exactly. A step changes one Q entry,
    ``Q(state, action)``, so the text of the row's other entries is kept between steps; an undo
    restores a whole row, so its text is made afresh.
    """

    def __init__(self, n_states: int, n_actions: int) -> None:
        self.n_actions = n_actions
        self.step = step_struct(n_actions)
        self.q_row = struct.Struct(f"<{n_actions}d")
        self.who: dict[int, str] = {}
        self._rows: list[list[str] | None] = [None] * n_states
        self._floats: dict[float, str] = {}
        self._middles: dict[tuple, str] = {}
        self._eps_value: float | None = None
        self._eps_text = ""

    def _float(self, x: float) -> str:
        text = self._floats.get(x)
        if text is None:
            text = repr(x)
            if len(self._floats) < 4096:
                self._floats[x] = text
        return text

    def step_line(self, head: tuple, q: tuple, tail: tuple) -> str:
        """The line of an ``S`` frame unpacked as :data:`STEP_HEAD`, the Q row, :data:`STEP_TAIL`."""
        step, episode, t, state, action, explored, epsilon = head[:7]
        if epsilon != self._eps_value:
            self._eps_value = epsilon
            self._eps_text = repr(epsilon)
        # decision … next_state … truncated repeat a lot: their text is made once per combination.
        key = head[7:]
        middle = self._middles.get(key)
        if middle is None:
            middle = self._middle(key)
        texts = self._rows[state]
        if texts is None:
            texts = self._rows[state] = [repr(v) for v in q]
        else:
            texts[action] = repr(q[action])
        return (
            f'{{"type":"step","step":{step},"episode":{episode},"t":{t},"state":{state},'
            f'"action":{action},"explored":{_BOOL[explored]},"epsilon":{self._eps_text},{middle}'
            f'"q":[{",".join(texts)}],"response_ms":{repr(tail[1]) if tail[0] else "null"}}}\n'
        )

    def _middle(self, key: tuple) -> str:
        rejected, who, feedback, human, env, reward, executed, nxt, term, trunc = key
        b = _BOOL
        text = (
            f'"decision":"{_DECISION[rejected]}","who":{self.who[who]},"feedback":{b[feedback]},'
            f'"human_reward":{self._float(human)},"env_reward":{self._float(env)},'
            f'"reward":{self._float(reward)},"executed":{b[executed]},'
            f'"next_state":{nxt},"terminated":{b[term]},"truncated":{b[trunc]},'
        )
        if len(self._middles) >= 8192:
            self._middles.clear()
        self._middles[key] = text
        return text

    def episode_line(self, fields: tuple) -> str:
        """The line of an unpacked ``E`` frame."""
        episode, steps, env, human, outcome, epsilon, explored, feedback, decisions = fields
        fl = self._floats
        return (
            f'{{"type":"episode","episode":{episode},"steps":{steps},'
            f'"env_reward":{fl.get(env) or self._float(env)},'
            f'"human_reward":{fl.get(human) or self._float(human)},"outcome":"{OUTCOMES[outcome]}",'
            f'"epsilon":{self._eps_text if epsilon == self._eps_value else repr(epsilon)},'
            f'"explored":{fl.get(explored) or self._float(explored)},"feedback":{feedback},'
            f'"decisions":{decisions}}}\n'
        )

    def undo_line(self, fields: tuple) -> str:
        """The line of an unpacked ``U`` frame."""
        step, episode, t, state = fields
        self._rows[state] = None
        return f'{{"type":"undo","step":{step},"episode":{episode},"t":{t}}}\n'

    def feed(self, data: bytearray | bytes, out: list[str]) -> tuple[int, list[int]]:
        """Format the complete frames at the start of ``data`` into ``out``.

        Returns:
            How many bytes were consumed, and the sync tokens met (in order).
        """
        pos = 0
        end = len(data)
        tokens: list[int] = []
        step_size = self.step.size
        head, q_row, tail = STEP_HEAD.unpack_from, self.q_row.unpack_from, STEP_TAIL.unpack_from
        q_at = STEP_HEAD.size
        tail_at = q_at + self.q_row.size
        step_line = self.step_line
        emit = out.append
        while pos < end:
            tag = data[pos]
            body = pos + 1
            if tag == 83:  # S
                if body + step_size > end:
                    break
                emit(step_line(head(data, body), q_row(data, body + q_at), tail(data, body + tail_at)))
                pos = body + step_size
            elif tag == 69:  # E
                if body + EPISODE.size > end:
                    break
                out.append(self.episode_line(EPISODE.unpack_from(data, body)))
                pos = body + EPISODE.size
            elif tag == 85:  # U
                if body + UNDO.size > end:
                    break
                out.append(self.undo_line(UNDO.unpack_from(data, body)))
                pos = body + UNDO.size
            elif tag == 87:  # W
                if body + 4 > end:
                    break
                (ident,) = SHORT.unpack_from(data, body)
                (length,) = SHORT.unpack_from(data, body + 2)
                if body + 4 + length > end:
                    break
                name = bytes(data[body + 4 : body + 4 + length]).decode()
                self.who[ident] = json.dumps(name)
                pos = body + 4 + length
            elif tag == 74:  # J
                if body + 4 > end:
                    break
                (length,) = LONG.unpack_from(data, body)
                if body + 4 + length > end:
                    break
                out.append(bytes(data[body + 4 : body + 4 + length]).decode())
                pos = body + 4 + length
            elif tag == 70:  # F
                if body + 4 > end:
                    break
                tokens.append(LONG.unpack_from(data, body)[0])
                pos = body + 4
            else:
                raise ValueError(f"unknown frame tag {tag!r}")
        return pos, tokens


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def serve(log_fd: int, n_states: int, n_actions: int, source: int = 0, reply: int = 1) -> int:
    """Read frames from ``source`` until it closes, appending their lines to ``log_fd``.

    Returns:
        The exit status: 0, or 3 after a write error (reported on stderr).
    """
    fmt = Formatter(n_states, n_actions)
    pending = bytearray()
    try:
        while True:
            chunk = os.read(source, 1 << 20)
            if not chunk:
                break
            pending += chunk
            lines: list[str] = []
            used, tokens = fmt.feed(pending, lines)
            del pending[:used]
            if lines:
                _write_all(log_fd, "".join(lines).encode())
            for token in tokens:
                os.write(reply, LONG.pack(token))
        try:
            os.fsync(log_fd)
        except OSError:
            pass  # not every file system syncs; the data is with the operating system
    except OSError as exc:
        reason = "the disk is full" if exc.errno == 28 else (exc.strerror or str(exc))
        sys.stderr.write(f"{reason}\n")
        sys.stderr.flush()
        return 3
    finally:
        os.close(log_fd)
    return 0


if __name__ == "__main__":
    sys.exit(serve(int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])))
