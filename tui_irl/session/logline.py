"""The text of log lines, and the hash chain that links them (schemas 2 and 3).

Every line of a schema 2 or 3 log ends with ``,"hash":"<32 hex digits>"}``. The digest is the first
128 bits of SHA-256 over the previous line's digest (its 32 hex digits as ASCII; nothing for the
header) followed by the line's own text up to the comma before ``"hash"``::

    h[0] = sha256(body[0])[:16]          h[i] = sha256(h[i-1] + body[i])[:16]

So a change to any byte of any line, a removed, repeated or reordered line changes a digest
that later lines depend on, and :func:`check_chain` finds the first line that does not fit. It
proves that the lines are the ones written, in that order, by a writer that computed the chain;
it does not prove *who* wrote them: anybody who edits a log and computes the chain again makes a
log that passes (there is no secret key), and removing whole lines from the end of a log leaves
a chain that holds (such a log has no ``end`` record, which verify reports).

Floats are written with ``repr``, which reads back as the same double.
"""

from __future__ import annotations

import hashlib
import json

SCHEMA = 3
"""The log schema this version writes (see :mod:`.log` for what each schema holds)."""
CHAINED = 2
"""The first schema with a hash chain."""
SELF_CONTAINED = 3
"""The first schema whose records hold only the human reward that entered the update and
whose header holds a fitted teacher's rates (``teacher_model``): a log that replays on its own."""
TOOL = "tui-irl"
"""The ``tool`` of every header this program writes."""
HASH_KEY = ',"hash":"'
HASH_DIGITS = 32
_TAIL = len(HASH_KEY) + HASH_DIGITS + 2  # ,"hash":"…"}
_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False)
_BOOL = ("false", "true")
_sha256 = hashlib.sha256


def json_line(record: dict) -> str:
    """A record as one compact JSON line (no hash)."""
    return _ENCODER.encode(record) + "\n"


def digest(previous: bytes, body: bytes) -> str:
    """The chain digest of a line whose text before ``,"hash"`` is ``body``."""
    return _sha256(previous + body).hexdigest()[:HASH_DIGITS]


def split_hash(raw: bytes) -> tuple[bytes, str] | None:
    """A chained line's body and the digest it carries, or None if it does not end with one."""
    line = raw
    if len(line) < _TAIL or not line.endswith(b'"}'):
        return None
    at = len(line) - _TAIL
    if line[at : at + len(HASH_KEY)] != HASH_KEY.encode():
        return None
    carried = line[at + len(HASH_KEY) : -2]
    try:
        text = carried.decode("ascii")
    except UnicodeDecodeError:
        return None
    return line[:at], text


class LineFormatter:
    """Formats one session's records as chained JSON lines, reusing text that did not change.

    A step changes one Q entry, ``Q(state, action)``, so the text of the row's other entries is
    kept between steps (an undo restores a whole row, and a SARSA update that lands after a veto
    of its entry changes a second one: :meth:`forget` has such a row made afresh). The text from
    ``decision`` to ``truncated`` repeats a lot and is made once per combination of values —
    unless the session can produce a negative zero (a reward size of 0, or a ``-0.0`` reward in
    the configuration): ``-0.0 == 0.0`` as a key, but not as text, so then each is written afresh.

    Args:
        n_states: the number of states (rows of the Q-table, of 4 actions each).
        exact_zeros: write every reward afresh (the session may produce ``-0.0``).
    """

    def __init__(self, n_states: int, *, exact_zeros: bool = True) -> None:
        self.last = ""
        """The digest of the last line formatted (32 hex digits), which the next line's digest covers."""
        self._rows: list[list[str] | None] = [None] * n_states
        self._floats: dict[float, str] = {}
        self._totals: dict[float, str] = {}
        self._who: dict[str, str] = {}
        self._middles: dict[tuple, str] | None = None if exact_zeros else {}
        self._eps_value: float | None = None
        self._eps_text = ""

    def _chain(self, body: str) -> str:
        self.last = h = _sha256((self.last + body).encode()).hexdigest()[:HASH_DIGITS]
        return f'{body},"hash":"{h}"}}\n'

    def record(self, record: dict) -> str:
        """Any record (the header, an end, a resume) as a chained line."""
        return self._chain(_ENCODER.encode(record)[:-1])

    def _float(self, x: float) -> str:
        text = self._floats.get(x)
        if text is None:
            text = repr(float(x))
            # 0.0 and -0.0 are equal keys with different texts: zeros are never kept.
            if x and len(self._floats) < 4096:
                self._floats[x] = text
        return text

    def _middle(self, key: tuple) -> str:
        """The text from ``decision`` to ``truncated`` of a step."""
        decision, who, feedback, human, env, reward, executed, nxt, term, trunc = key
        who_text = self._who.get(who)
        if who_text is None:
            who_text = self._who[who] = json.dumps(who)
        b = _BOOL
        text = (f'"decision":"{decision}","who":{who_text},"feedback":{b[feedback]},'
                f'"human_reward":{self._float(human)},"env_reward":{self._float(env)},'
                f'"reward":{self._float(reward)},"executed":{b[executed]},'
                f'"next_state":{nxt},"terminated":{b[term]},"truncated":{b[trunc]},')
        middles = self._middles
        if middles is not None:
            if len(middles) >= 8192:
                middles.clear()
            middles[key] = text
        return text

    def step(self, st) -> str:
        """The line of a :class:`~tui_irl.session.loop.Step`."""
        # The hot path of a logged session: one unpacking, cached texts, one hash call.
        number, episode, t, state, action, explored, epsilon, _, _, _, _, _, _, _, _, _, _, q, rt, _ = st
        if epsilon != self._eps_value or not epsilon:  # (a zero's sign counts)
            self._eps_value = epsilon
            self._eps_text = repr(float(epsilon))
        r = self._rows[state]
        if r is None:
            r = self._rows[state] = [repr(float(v)) for v in q]
        else:
            r[action] = repr(q[action])
        key = st[7:17]
        middles = self._middles
        middle = middles.get(key) if middles is not None else None
        if middle is None:
            middle = self._middle(key)
        body = (
            f'{{"type":"step","step":{number},"episode":{episode},"t":{t},"state":{state},'
            f'"action":{action},"explored":{_BOOL[explored]},"epsilon":{self._eps_text},{middle}'
            f'"q":[{r[0]},{r[1]},{r[2]},{r[3]}],"response_ms":{"null" if rt is None else repr(float(rt))}'
        )
        self.last = h = _sha256((self.last + body).encode()).hexdigest()[:HASH_DIGITS]  # _chain, inlined
        return f'{body},"hash":"{h}"}}\n'

    def _total(self, x: float) -> str:
        text = self._totals.get(x)
        if text is None:
            text = repr(float(x))
            if len(self._totals) < 4096:
                self._totals[x] = text
        return text

    def episode(self, ep) -> str:
        """The line of an :class:`~tui_irl.session.loop.Episode`.

        Its totals and share start from ``0.0`` and only add to it, so they are never ``-0.0``:
        their texts are kept by value, zeros included.
        """
        episode, steps, env, human, outcome, epsilon, explored, feedback, decisions = ep
        eps = self._eps_text if epsilon == self._eps_value and epsilon else repr(float(epsilon))
        t = self._totals
        body = (
            f'{{"type":"episode","episode":{episode},"steps":{steps},'
            f'"env_reward":{t.get(env) or self._total(env)},"human_reward":{t.get(human) or self._total(human)},'
            f'"outcome":"{outcome}","epsilon":{eps},"explored":{t.get(explored) or self._total(explored)},'
            f'"feedback":{feedback},"decisions":{decisions}'
        )
        self.last = h = _sha256((self.last + body).encode()).hexdigest()[:HASH_DIGITS]  # _chain, inlined
        return f'{body},"hash":"{h}"}}\n'

    def forget(self, state: int) -> None:
        """The next record of ``state`` may change more than its own entry: write its row afresh."""
        self._rows[state] = None

    def undo(self, step: int, episode: int, t: int, state: int) -> str:
        """The line of an undo of step ``step`` (whose Q row, of ``state``, is restored)."""
        self.forget(state)
        return self._chain(f'{{"type":"undo","step":{step},"episode":{episode},"t":{t}')
