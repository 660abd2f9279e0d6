"""The warehouse grid widget: robot, goal, hazards, shelves, the proposal, values and policy."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from rich.style import Style
from textual.reactive import reactive

from tui_irl.app.lines import DiffLines, Line, merge
from tui_irl.app.numbers import Scale, scale_for
from tui_irl.core.layout import Layout

LINE = Style(color="grey50")
GOAL = Style(color="black", bgcolor="green3", bold=True)
HAZARD = Style(color="white", bgcolor="red3", bold=True)
SHELF = Style(color="grey58", bgcolor="grey30")
ROBOT = Style(color="dodger_blue1", bold=True)
ROBOT_ON = Style(color="bright_white", bold=True)
GREEDY = Style(color="yellow1", bold=True)
EXPLORE = Style(color="magenta1", bold=True)
POLICY = Style(color="grey62")
PLAIN = Style()

Put = Callable[[int, int, str, Style], None]
"""Writes a text in a style at a line and column of the grid being drawn."""

HEADS = ("▲", "▼", "◀", "▶")
SHAFT_GREEDY = ("┃", "┃", "━", "━")
SHAFT_EXPLORE = ("┆", "┆", "┄", "┄")
POLICY_ARROWS = ("↑", "↓", "←", "→")


@dataclass(frozen=True, eq=False)
class GridState:
    """Everything the grid shows; the app replaces it whole after each change."""

    layout: Layout
    robot: tuple[int, int] | None
    action: int | None = None
    explored: bool = False
    values: tuple[float, ...] | None = None
    """V(s) per state, for the heat map; None hides it."""
    policy: tuple[tuple[int, ...], ...] | None = None
    """The greedy actions per state — all of them where several tie, none where all four do —
    for the policy arrows."""
    scale: Scale | None = None
    """How the heat map prints its values (the Q-table's scale); None: chosen from the values."""


def greedy_sets(q) -> tuple[tuple[int, ...], ...]:
    """Per state, every action with the largest Q-value; () where all actions tie."""
    out = []
    for row in q.tolist():
        best = max(row)
        tied = tuple(a for a, v in enumerate(row) if v == best)
        out.append(() if len(tied) == len(row) else tied)
    return tuple(out)


def heat(value: float, low: float, high: float) -> Style:
    """A background from orange (negative) through the default to blue (positive).

    Each sign is scaled to the largest value of that sign on show (``low`` < 0 < ``high``), so
    the colours follow the table's actual range. Blue and orange are told apart with most
    colour-vision deficiencies, and in 16 colours they stay clear of the goal's green and the
    hazards' red.
    """
    if value > 0 and high > 0:
        level = int(60 + 160 * min(1.0, value / high))
        return Style(color="white", bgcolor=f"rgb(0,{level // 2},{level})")
    if value < 0 and low < 0:
        level = int(60 + 160 * min(1.0, value / low))
        return Style(color="white", bgcolor=f"rgb({level},{level // 2},0)")
    return PLAIN


def cell_size(layout: Layout, width: int, height: int) -> tuple[int, int]:
    """The widest and tallest cell (inner characters) that fits ``width`` × ``height``."""
    cw = max(3, min(9, (width - 1) // layout.cols - 1))
    ch = max(1, min(3, (height - 1) // layout.rows - 1))
    if cw % 2 == 0:
        cw -= 1  # odd widths centre the robot
    return cw, ch


def wanted_size(layout: Layout, cw: int = 7, ch: int = 2) -> tuple[int, int]:
    """The widget size, borders included, for cells of ``cw`` × ``ch``."""
    return layout.cols * (cw + 1) + 1, layout.rows * (ch + 1) + 1


def render_grid(state: GridState, width: int, height: int) -> list[Line]:
    """Draw ``state`` into at most ``width`` × ``height`` characters, as lines of style runs.

    Empty floor shares the border's style, so a row without anything on it is one run.
    """
    lay = state.layout
    cw, ch = cell_size(lay, width, height)
    w, h = wanted_size(lay, cw, ch)
    chars = [[" "] * w for _ in range(h)]
    styles = [[LINE] * w for _ in range(h)]

    def put(y: int, x: int, text: str, style: Style) -> None:
        for i, c in enumerate(text):
            if 0 <= x + i < w:
                chars[y][x + i] = c
                styles[y][x + i] = style

    # Borders.
    for y in range(h):
        for x in range(w):
            on_row, on_col = y % (ch + 1) == 0, x % (cw + 1) == 0
            if on_row or on_col:
                if on_row and on_col:
                    at_top, at_bottom, at_left, at_right = y == 0, y == h - 1, x == 0, x == w - 1
                    joint = "┼"
                    if at_top:
                        joint = "┌" if at_left else "┐" if at_right else "┬"
                    elif at_bottom:
                        joint = "└" if at_left else "┘" if at_right else "┴"
                    elif at_left:
                        joint = "├"
                    elif at_right:
                        joint = "┤"
                else:
                    joint = "─" if on_row else "│"
                chars[y][x] = joint
    values = state.values or ()
    low, high = min(values, default=0.0), max(values, default=0.0)
    scale = state.scale or scale_for(values)
    mid = ch // 2
    for r in range(lay.rows):
        for c in range(lay.cols):
            top, left = r * (ch + 1) + 1, c * (cw + 1) + 1
            cell = (r, c)
            kind = lay.kind(cell)
            fill, label = PLAIN, ""
            word = ""
            if kind == "G":
                fill, label, word = GOAL, "G", "goal"
            elif kind == "H":
                fill, label, word = HAZARD, "H", "hazard"
            elif kind == "X":
                fill = SHELF
            elif state.values is not None:
                v = state.values[lay.index(cell)]
                fill = heat(v, low, high)
                label = scale.fit(v, cw) if ch > 1 else ""
            texts = ["", ""]
            if kind == "X":
                for y in range(top, top + ch):
                    put(y, left, "▒" * cw, SHELF)
            elif fill is not PLAIN or label:
                # Goal and hazards say what they are in words where there is room, so that the
                # map reads the same in 16 colours and without colour.
                texts = [label, word if ch > 1 and len(word) <= cw else ""]
                for i, y in enumerate(range(top, top + ch)):
                    put(y, left, (texts[i] if i < 2 else "").center(cw), fill)
            if cell == state.robot:
                # On a coloured cell the robot is white: blue on a blue heat cell would vanish.
                robot = ROBOT if fill is PLAIN else ROBOT_ON + Style(bgcolor=fill.bgcolor)
                _put_robot(put, top + mid, left, cw, texts[mid] if mid < 2 else "", fill, robot)
            elif state.policy is not None and kind in (".", "S"):
                best = state.policy[lay.index(cell)]
                if best and (ch > 1 or not label):  # a tie shows every tied arrow
                    style = fill + POLICY if fill is not PLAIN else POLICY
                    arrows = "".join(POLICY_ARROWS[a] for a in best)[:cw]
                    put(top + mid if ch > 1 else top, left + (cw - len(arrows)) // 2, arrows, style)
    if state.robot is not None and state.action is not None:
        _arrow(state.robot, state.action, state.explored, put, cw, ch)
    return [merge(list(zip(chars[y], styles[y], strict=True))) for y in range(h)]


def _put_robot(put: Put, y: int, left: int, cw: int, text: str, fill: Style, robot: Style) -> None:
    """The robot in the middle of its cell's line ``y``, or beside the line's text.

    On the goal or a hazard the line reads ``● goal`` (or ``●G`` where the cell is narrow): no
    letter of the word is covered.
    """
    for line in ((f"● {text}", f"●{text}") if text else ()):
        if len(line) <= cw:
            start = left + (cw - len(line)) // 2
            put(y, start, line, fill)
            put(y, start, "●", robot)
            return
    put(y, left + cw // 2, "●", robot)


def _arrow(robot: tuple[int, int], a: int, explored: bool, put: Put, cw: int, ch: int) -> None:
    """The proposal ``a`` from the cell ``robot``: a shaft to the cell border, and a head on the border."""
    r, c = robot
    style = EXPLORE if explored else GREEDY
    shaft = (SHAFT_EXPLORE if explored else SHAFT_GREEDY)[a]
    top, left = r * (ch + 1) + 1, c * (cw + 1) + 1
    y, x = top + ch // 2, left + cw // 2
    if a == 3:  # RIGHT
        put(y, x + 1, shaft * (cw - cw // 2 - 1), style)
        put(y, left + cw, HEADS[a], style)
    elif a == 2:  # LEFT
        put(y, left, shaft * (cw // 2), style)
        put(y, left - 1, HEADS[a], style)
    elif a == 0:  # UP
        for yy in range(top, y):
            put(yy, x, shaft, style)
        put(top - 1, x, HEADS[a], style)
    else:  # DOWN
        for yy in range(y + 1, top + ch):
            put(yy, x, shaft, style)
        put(top + ch, x, HEADS[a], style)


class GridView(DiffLines):
    """The warehouse; set :attr:`state` (and :attr:`room`) to redraw what changed."""

    state: reactive[GridState | None] = reactive(None, layout=False, repaint=False, always_update=True)
    room: reactive[tuple[int, int]] = reactive((34, 13), layout=False, repaint=False)
    """The characters the grid may take, width × height (the app sets it from the terminal)."""

    def watch_state(self) -> None:
        self._draw()

    def watch_room(self) -> None:
        self._draw()

    def _draw(self) -> None:
        if self.state is not None:
            self.set_lines(render_grid(self.state, *self.room))
