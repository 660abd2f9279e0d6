"""The warehouse grid widget: robot, goal, hazards, shelves, the proposal, values and policy."""

from __future__ import annotations

from dataclasses import dataclass

from rich.style import Style
from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from tui_irl.core.layout import Layout

LINE = Style(color="grey50")
GOAL = Style(color="black", bgcolor="green3", bold=True)
HAZARD = Style(color="white", bgcolor="red3", bold=True)
SHELF = Style(color="grey58", bgcolor="grey30")
ROBOT = Style(color="dodger_blue1", bold=True)
GREEDY = Style(color="yellow1", bold=True)
EXPLORE = Style(color="magenta1", bold=True)
POLICY = Style(color="grey62")
PLAIN = Style()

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
    policy: tuple[int | None, ...] | None = None
    """The greedy action per state (None where all tie), for the policy arrows."""


def heat(value: float, scale: float) -> Style:
    """A background from red (negative) through the default to green (positive)."""
    x = 0.0 if scale <= 0 else max(-1.0, min(1.0, value / scale))
    level = int(40 + 140 * abs(x))
    if x > 0:
        return Style(color="white", bgcolor=f"rgb(0,{level},0)")
    if x < 0:
        return Style(color="white", bgcolor=f"rgb({level},0,0)")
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


def render_grid(state: GridState, width: int, height: int) -> Text:
    """Draw ``state`` into at most ``width`` × ``height`` characters."""
    lay = state.layout
    cw, ch = cell_size(lay, width, height)
    w, h = wanted_size(lay, cw, ch)
    chars = [[" "] * w for _ in range(h)]
    styles = [[PLAIN] * w for _ in range(h)]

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
                    top, bottom, left, right = y == 0, y == h - 1, x == 0, x == w - 1
                    c = "┼"
                    if top:
                        c = "┌" if left else "┐" if right else "┬"
                    elif bottom:
                        c = "└" if left else "┘" if right else "┴"
                    elif left:
                        c = "├"
                    elif right:
                        c = "┤"
                else:
                    c = "─" if on_row else "│"
                chars[y][x] = c
                styles[y][x] = LINE
    scale = max((abs(v) for v in state.values), default=0.0) if state.values else 0.0
    mid = ch // 2
    centre = cw // 2
    for r in range(lay.rows):
        for c in range(lay.cols):
            top, left = r * (ch + 1) + 1, c * (cw + 1) + 1
            cell = (r, c)
            kind = lay.kind(cell)
            fill, label = PLAIN, ""
            if kind == "G":
                fill, label = GOAL, "G"
            elif kind == "H":
                fill, label = HAZARD, "H"
            elif kind == "X":
                fill = SHELF
            elif state.values is not None:
                v = state.values[lay.index(cell)]
                fill = heat(v, scale)
                label = f"{v:+.2f}" if cw >= 5 and ch > 1 else ""
            if kind == "X":
                for y in range(top, top + ch):
                    put(y, left, "▒" * cw, SHELF)
            elif fill is not PLAIN or label:
                for y in range(top, top + ch):
                    put(y, left, (label if y == top else "").center(cw), fill)
            if cell == state.robot:
                put(top + mid, left + centre, "●", ROBOT if fill is PLAIN else ROBOT + Style(bgcolor=fill.bgcolor))
            elif state.policy is not None and kind in (".", "S"):
                a = state.policy[lay.index(cell)]
                if a is not None and (ch > 1 or not label):
                    style = fill + POLICY if fill is not PLAIN else POLICY
                    put(top + mid if ch > 1 else top, left + centre, POLICY_ARROWS[a], style)
    if state.robot is not None and state.action is not None:
        _arrow(state, put, cw, ch)
    text = Text(no_wrap=True, overflow="crop")
    for y in range(h):
        run_style, run = styles[y][0], []
        for x in range(w):
            if styles[y][x] is not run_style:
                text.append("".join(run), run_style)
                run_style, run = styles[y][x], []
            run.append(chars[y][x])
        text.append("".join(run), run_style)
        if y < h - 1:
            text.append("\n")
    return text


def _arrow(state: GridState, put, cw: int, ch: int) -> None:
    """The proposal: a shaft from the robot to the cell border, and a head on the border."""
    r, c = state.robot
    a = state.action
    style = EXPLORE if state.explored else GREEDY
    shaft = (SHAFT_EXPLORE if state.explored else SHAFT_GREEDY)[a]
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


class GridView(Widget):
    """The warehouse; set :attr:`state` to redraw it."""

    DEFAULT_CSS = "GridView { height: auto; width: auto; }"

    state: reactive[GridState | None] = reactive(None, layout=False)

    def get_content_width(self, container, viewport) -> int:
        if self.state is None:
            return 1
        return min(wanted_size(self.state.layout)[0], container.width)

    def get_content_height(self, container, viewport, width: int) -> int:
        if self.state is None:
            return 1
        lay = self.state.layout
        cw, ch = cell_size(lay, width, viewport.height)
        return wanted_size(lay, cw, min(ch, 2))[1]

    def render(self) -> Text:
        if self.state is None:
            return Text("")
        size = self.content_region.size if self.size.width else self.size
        return render_grid(self.state, size.width, size.height)
