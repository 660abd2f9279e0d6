"""Text panels of the main screen: the proposal with its Q-values, the Q-table, the status line."""

from __future__ import annotations

from dataclasses import dataclass

from rich.style import Style
from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from tui_irl.core.env import ACTION_NAMES
from tui_irl.core.layout import Layout
from tui_irl.session.loop import Proposal
from tui_irl.ui.grid import EXPLORE, GREEDY, POLICY_ARROWS

DIM = Style(color="grey50")
BOLD = Style(bold=True)
CHANGED = Style(reverse=True, bold=True)
CURRENT = Style(bold=True)


def q_text(v: float) -> str:
    """A Q-value in a fixed width of 8."""
    return f"{v:+8.4f}" if abs(v) < 1000 else f"{v:+8.1e}"


@dataclass(frozen=True, eq=False)
class ProposalState:
    layout: Layout
    proposal: Proposal | None
    note: str = ""
    """What to say when no proposal waits."""


class ProposalPanel(Widget):
    """The waiting proposal: where, which action, greedy or exploring, and Q(s, ·)."""

    DEFAULT_CSS = "ProposalPanel { height: 6; }"
    state: reactive[ProposalState | None] = reactive(None, layout=False)

    def render(self) -> Text:
        st = self.state
        text = Text(no_wrap=True, overflow="ellipsis")
        if st is None:
            return text
        p = st.proposal
        if p is None:
            text.append(st.note or "no proposal", DIM)
            return text
        r, c = st.layout.cell(p.state)
        text.append(f"({r},{c}) ", BOLD)
        text.append(f"episode {p.episode + 1} · t {p.t} · ε {p.epsilon:.4f}\n", DIM)
        head = ("⇡", "⇣", "⇠", "⇢")[p.action] if p.explored else POLICY_ARROWS[p.action]
        text.append(f"{head} {ACTION_NAMES[p.action]} ", EXPLORE if p.explored else GREEDY)
        text.append("exploring (random)\n" if p.explored else "greedy\n", EXPLORE if p.explored else GREEDY)
        for a, v in enumerate(p.q):
            mark = "▶" if a == p.action else " "
            line = f"{mark} {POLICY_ARROWS[a]} {ACTION_NAMES[a]:<5} {q_text(v)}"
            text.append(line + ("\n" if a < len(p.q) - 1 else ""), BOLD if a == p.action else Style())
        return text


@dataclass(frozen=True, eq=False)
class TableState:
    layout: Layout
    q: tuple[tuple[float, ...], ...]
    current: int | None
    """The robot's state, marked."""
    changed: tuple[int, int] | None
    """The (state, action) entry the last update changed, highlighted."""


class QTable(Widget):
    """The whole Q-table, one row per cell; the current state marked, the last change highlighted."""

    DEFAULT_CSS = "QTable { height: auto; }"
    state: reactive[TableState | None] = reactive(None, layout=False)

    def get_content_height(self, container, viewport, width: int) -> int:
        return 1 + (self.state.layout.n_cells if self.state is not None else 0)

    def render(self) -> Text:
        st = self.state
        text = Text(no_wrap=True, overflow="crop")
        if st is None:
            return text
        text.append("cell   " + "".join(f"{POLICY_ARROWS[a]} {ACTION_NAMES[a]:<6} " for a in range(4)) + "\n", BOLD)
        lay = st.layout
        for s, row in enumerate(st.q):
            cell = lay.cell(s)
            kind = lay.kind(cell)
            style = DIM if kind in ("G", "H", "X") else (CURRENT if s == st.current else Style())
            text.append(("▶" if s == st.current else " ") + f"{cell[0]},{cell[1]}".ljust(5) + " ", style)
            for a, v in enumerate(row):
                cell_style = CHANGED if st.changed == (s, a) else style
                text.append(q_text(v), cell_style)
                text.append(" ")
            if s < len(st.q) - 1:
                text.append("\n")
        return text


@dataclass(frozen=True, eq=False)
class StatusState:
    line1: str
    line2: str


class StatusBar(Widget):
    """Two lines: the session, then the last decision's effect.

    Line 1: algorithm, mode, teacher, episode, step, ε, auto-run; line 2: the reward size, what
    the last decision did (reward used, ΔQ) and the log file.
    """

    DEFAULT_CSS = "StatusBar { height: 2; text-wrap: nowrap; text-overflow: ellipsis; }"
    state: reactive[StatusState | None] = reactive(None, layout=False)

    def render(self) -> Text:
        st = self.state
        if st is None:
            return Text("")
        return Text(f"{st.line1}\n{st.line2}", no_wrap=True, overflow="ellipsis")
