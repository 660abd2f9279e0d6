"""What the grid draws, as the characters a person reads (colour aside)."""

from __future__ import annotations

import pytest

from tui_irl.app.grid import GridState, cell_size, render_grid
from tui_irl.app.lines import changed_span, merge
from tui_irl.app.panels import ProposalState, TableState, proposal_lines, table_lines
from tui_irl.core.layout import Layout
from tui_irl.session import Session, SessionConfig

LAYOUT = Layout()  # 4x4, goal (2,2), hazards (1,2) and (3,2)


def text(lines) -> list[str]:
    return ["".join(t for t, _ in line) for line in lines]


def at(lines, y, x) -> str:
    return text(lines)[y][x]


# 33x13 gives cells of 7x2: cell (r, c) spans rows 3r+1..3r+2 and columns 8c+1..8c+7;
# the robot sits on row 3r+2, column 8c+4.
@pytest.mark.parametrize(
    ("action", "head_yx", "head"),
    [(0, (3, 12), "▲"), (1, (6, 12), "▼"), (2, (5, 8), "◀"), (3, (5, 16), "▶")],
    ids=["up", "down", "left", "right"],
)
def test_the_proposal_arrow_points_from_the_robot_to_the_next_cell(action, head_yx, head):
    lines = render_grid(GridState(LAYOUT, (1, 1), action, False), 33, 13)
    assert at(lines, 5, 12) == "●"
    assert at(lines, *head_yx) == head


def test_exploring_and_greedy_proposals_differ_in_shape_not_only_colour():
    greedy = text(render_grid(GridState(LAYOUT, (1, 1), 3, False), 33, 13))
    explore = text(render_grid(GridState(LAYOUT, (1, 1), 3, True), 33, 13))
    assert "━" in greedy[5] and "┄" not in greedy[5]
    assert "┄" in explore[5] and "━" not in explore[5]


def test_goal_hazards_shelves_and_borders():
    layout = Layout(shelves=((0, 0),))
    lines = text(render_grid(GridState(layout, (3, 3)), 33, 13))
    assert lines[0] == "┌" + "┬".join(["───────"] * 4) + "┐"
    assert lines[7][17:24].strip() == "G"  # goal (2,2): row 3*2+1, columns 8*2+1 .. 8*2+7
    assert lines[4][17:24].strip() == "H" and lines[10][17:24].strip() == "H"
    assert lines[1][1:8] == "▒" * 7 and lines[2][1:8] == "▒" * 7
    assert lines[11][28] == "●"


@pytest.mark.parametrize("room", [(33, 13), (41, 17), (17, 5), (33, 9)], ids=["7x2", "9x3", "3x1", "7x1"])
@pytest.mark.parametrize(("cell", "words"), [((2, 2), ("G", "goal")), ((1, 2), ("H", "hazard"))],
                         ids=["goal", "hazard"])
def test_the_robot_on_the_goal_or_a_hazard_covers_none_of_its_letters(room, cell, words):
    cw, ch = cell_size(LAYOUT, *room)
    top, left = cell[0] * (ch + 1) + 1, cell[1] * (cw + 1) + 1
    rows = lambda robot: [line[left:left + cw] for line in  # noqa: E731
                          text(render_grid(GridState(LAYOUT, robot), *room))[top:top + ch]]
    without, with_robot = rows(None), rows(cell)
    assert "".join(with_robot).count("●") == 1
    for shown, alone in zip(with_robot, without, strict=True):
        assert shown.replace("●", "").split() == alone.split()  # every word there, whole
    assert words[0] in "".join(with_robot)


def test_heat_map_shows_values_and_greedy_arrows():
    values = tuple(float(s) for s in range(16))
    policy = tuple([(3,)] * 16)
    lines = text(render_grid(GridState(LAYOUT, (0, 0), None, False, values, policy), 33, 13))
    assert lines[1][9:16].strip() == "+1.000"  # state 1 = (0,1)
    assert lines[2][12] == "→"  # its greedy arrow
    assert lines[1][1:8].strip() == "0"  # exactly zero: never learned, not a tiny value
    assert lines[2][4] == "●"  # the robot, not an arrow, on its own cell


def test_cells_shrink_to_fit_and_stay_odd():
    assert cell_size(LAYOUT, 33, 13) == (7, 2)
    assert cell_size(LAYOUT, 17, 5) == (3, 1)
    big = Layout(rows=8, cols=8, goal=(7, 7), hazards=())
    cw, ch = cell_size(big, 40, 20)
    assert cw % 2 == 1 and 8 * (cw + 1) + 1 <= 40 and 8 * (ch + 1) + 1 <= 20


def test_panels_mark_the_proposal_and_the_changed_entry():
    session = Session(SessionConfig(seed=2))
    p = session.propose()
    lines = text(proposal_lines(ProposalState(LAYOUT, p)))
    assert lines[0].startswith(f"({p.state // 4},{p.state % 4}) episode 1 · t 0")
    assert ("exploring (random)" if p.explored else "greedy (tie of 4: random)") in lines[1]
    arrow = "↑↓←→"[p.action]
    assert f"▶{arrow}" in lines[2] + lines[3] and (lines[2] + lines[3]).count("▶") == 1
    table = table_lines(TableState(LAYOUT, tuple(map(tuple, session.q.tolist())), 5, (5, 2)))
    assert len(table) == 18 and text(table)[7].startswith("▶1,1")
    changed = [run for run in table[7] if run[1].reverse]
    assert len(changed) == 1 and changed[0][0].strip() == "0"


def test_line_diffs_cover_exactly_what_changed():
    from rich.style import Style

    a, b = Style(), Style(bold=True)
    old = merge([("abcdef", a)])
    assert changed_span(old, merge([("abXdef", a)])) == (2, 3)
    assert changed_span(old, merge([("ab", a), ("cd", b), ("ef", a)])) == (2, 4)  # style only
    assert changed_span(old, merge([("abcdefgh", a)])) == (6, 8)
