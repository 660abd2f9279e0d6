"""Text panels of the main screen: the proposal with its Q-values, the Q-table, the status line.

Each is a :class:`~tui_irl.app.lines.DiffLines`: the app sets its ``state``, the watcher turns it
into lines, and only the lines that changed are repainted.
"""

from __future__ import annotations

from dataclasses import dataclass

from rich.style import Style
from textual.reactive import reactive

from tui_irl.app.grid import EXPLORE, GREEDY, POLICY_ARROWS
from tui_irl.app.lines import DiffLines, Line, fit, merge
from tui_irl.app.numbers import Scale
from tui_irl.app.text import printable
from tui_irl.core.env import ACTION_NAMES
from tui_irl.core.layout import Layout
from tui_irl.session.loop import Proposal

NORMAL = Style()
DIM = Style(color="grey50")
BOLD = Style(bold=True)
CHANGED = Style(reverse=True, bold=True)
EXPLORE_HEADS = ("⇡", "⇣", "⇠", "⇢")


def tie_count(q) -> int:
    """How many actions share the largest of the Q-values ``q``."""
    best = max(q)
    return sum(1 for v in q if v == best)


@dataclass(frozen=True, eq=False)
class ProposalState:
    layout: Layout
    proposal: Proposal | None
    note: str = ""
    """What to say when no proposal waits."""
    scale: Scale = Scale()
    """The Q-table's scale, so that the proposal's values read as the table's."""
    decisions: tuple[str, ...] = ()
    """What accept and reject will do (one line each), under the values."""


def proposal_lines(st: ProposalState) -> list[Line]:
    """Where, which action, greedy (or a tie) or exploring, Q(s, ·), and what a decision does."""
    p = st.proposal
    if p is None:
        return [(((st.note or "no proposal"), DIM),)] + [()] * 5
    r, c = st.layout.cell(p.state)
    style = EXPLORE if p.explored else GREEDY
    head = EXPLORE_HEADS[p.action] if p.explored else POLICY_ARROWS[p.action]
    ties = tie_count(p.q)
    if p.explored:
        why = "exploring (random)"
    elif ties > 1:
        why = f"greedy (tie of {ties}: random)"
    else:
        why = "greedy (best known)"
    lines = [
        merge([(f"({r},{c}) ", BOLD), (f"episode {p.episode + 1} · t {p.t}", DIM)]),
        merge([(f"{head} {ACTION_NAMES[p.action]} ", style), (why, style)]),
    ]
    for first in (0, 2):
        runs = [("Q " if first == 0 else "  ", DIM)]
        for a in (first, first + 1):
            marked = a == p.action
            runs.append((f"{'▶' if marked else ' '}{POLICY_ARROWS[a]}{st.scale.text(p.q[a])} ",
                         BOLD if marked else NORMAL))
        if first == 0 and st.scale.note:
            runs.append((st.scale.note, DIM))
        lines.append(merge(runs))
    lines.extend(merge([(text, NORMAL)]) for text in st.decisions[:2])
    return lines + [()] * (6 - len(lines))


class ProposalPanel(DiffLines):
    """The waiting proposal."""

    state: reactive[ProposalState | None] = reactive(None, layout=False, repaint=False, always_update=True)

    def watch_state(self, st: ProposalState | None) -> None:
        if st is not None:
            self.set_lines(proposal_lines(st))


@dataclass(frozen=True, eq=False)
class TableState:
    layout: Layout
    q: tuple[tuple[float, ...], ...]
    current: int | None
    """The robot's state, marked."""
    changed: tuple[int, int] | None
    """The (state, action) entry the last update changed, highlighted."""
    scale: Scale = Scale()
    """How the values are printed; its factor is written once, in the title."""


def table_lines(st: TableState) -> list[Line]:
    """A title with the values' scale, a header, then one row per cell: its label and four Q-values."""
    title = "Q(s, a)" + (f", in units of {st.scale.note.removeprefix('×')}" if st.scale.note else "")
    header = "cell   " + "".join(f"{POLICY_ARROWS[a]} {ACTION_NAMES[a]:<6} " for a in range(4))
    lines: list[Line] = [((title, DIM),), ((header, BOLD),)]
    lay = st.layout
    for s, row in enumerate(st.q):
        cell = lay.cell(s)
        kind = lay.kind(cell)
        style = DIM if kind in ("G", "H", "X") else (BOLD if s == st.current else NORMAL)
        runs = [(("▶" if s == st.current else " ") + f"{cell[0]},{cell[1]}".ljust(5) + " ", style)]
        for a, v in enumerate(row):
            runs.append((st.scale.text(v), CHANGED if st.changed == (s, a) else style))
            runs.append((" ", style))
        lines.append(merge(runs))
    return lines


class QTable(DiffLines):
    """The whole Q-table; the current state marked, the last change highlighted."""

    state: reactive[TableState | None] = reactive(None, layout=False, repaint=False, always_update=True)

    def watch_state(self, st: TableState | None) -> None:
        if st is not None:
            self.set_lines(table_lines(st))


@dataclass(frozen=True)
class StatusState:
    line1: str
    line2: str


class StatusBar(DiffLines):
    """Two lines: the session, then the last decision's effect.

    Line 1: algorithm, mode, teacher, episode, step, ε, auto-run; line 2: the reward size, what
    the last decision did (reward used, ΔQ) and the log file. Cut to the terminal's width.
    """

    state: reactive[StatusState | None] = reactive(None, layout=False, repaint=False, always_update=True)
    """Set again after a resize: the lines are cut to the terminal's width each time."""

    def watch_state(self, st: StatusState | None) -> None:
        if st is not None:
            room = max(10, self.app.size.width - 2)
            # A log's strings are text; a line too long for the terminal ends with "…".
            self.set_lines([((fit(printable(t), room), NORMAL),) for t in (st.line1, st.line2)])
