"""Layout: validation, the text and dict formats, parsing helpers and loading by name or path."""

from __future__ import annotations

import json
import os

import pytest

from tui_irl.base.errors import UserError
from tui_irl.core.layout import (
    Layout,
    LayoutError,
    builtin_layouts,
    load_layout,
    parse_cell,
    parse_size,
)

# --- validation ---------------------------------------------------------------------------------


def test_default_layout_is_the_reference_warehouse():
    lay = Layout()
    assert (lay.rows, lay.cols) == (4, 4)
    assert lay.goal == (2, 2)
    assert set(lay.hazards) == {(1, 2), (3, 2)}
    assert lay.shelves == ()
    assert lay.start is None


def test_layout_error_is_a_user_error():
    # Front ends turn UserError into a one-line message; LayoutError must be one.
    with pytest.raises(UserError):
        Layout(goal=(9, 9))


@pytest.mark.parametrize(
    "kwargs, cell",
    [
        (dict(goal=(5, 5)), "(5,5)"),
        (dict(goal=(4, 0)), "(4,0)"),
        (dict(goal=(0, -1)), "(0,-1)"),
        (dict(hazards=((1, 2), (0, 4))), "(0,4)"),
        (dict(hazards=((-1, 3),)), "(-1,3)"),
        (dict(shelves=((4, 4),)), "(4,4)"),
        (dict(start=(7, 1)), "(7,1)"),
    ],
)
def test_cell_outside_the_grid_names_cell_and_size(kwargs, cell):
    with pytest.raises(LayoutError) as info:
        Layout(**kwargs)
    message = str(info.value)
    assert cell in message
    assert "4x4" in message
    assert "outside" in message


def test_outside_message_uses_the_actual_grid_size():
    with pytest.raises(LayoutError, match=r"\(3,1\).*3x5"):
        Layout(rows=3, cols=5, goal=(0, 0), hazards=((3, 1),))


@pytest.mark.parametrize(
    "kwargs, cell, kinds",
    [
        # goal/hazard, goal/shelf, goal/start, hazard/shelf, hazard/start, shelf/start
        (dict(hazards=((2, 2),)), "(2,2)", ("hazard", "goal")),
        (dict(shelves=((2, 2),)), "(2,2)", ("shelf", "goal")),
        (dict(start=(2, 2)), "(2,2)", ("start", "goal")),
        (dict(shelves=((1, 2),)), "(1,2)", ("shelf", "hazard")),
        (dict(start=(3, 2)), "(3,2)", ("start", "hazard")),
        (dict(shelves=((0, 1),), start=(0, 1)), "(0,1)", ("start", "shelf")),
    ],
)
def test_overlap_of_any_two_kinds_names_the_cell(kwargs, cell, kinds):
    with pytest.raises(LayoutError) as info:
        Layout(**kwargs)
    message = str(info.value)
    assert cell in message
    for kind in kinds:
        assert kind in message


@pytest.mark.parametrize(
    "kwargs, cell, kind",
    [
        (dict(hazards=((1, 2), (1, 2))), "(1,2)", "hazard"),
        (dict(shelves=((0, 0), (0, 1), (0, 0))), "(0,0)", "shelf"),
    ],
)
def test_duplicates_are_rejected(kwargs, cell, kind):
    with pytest.raises(LayoutError) as info:
        Layout(**kwargs)
    message = str(info.value)
    assert cell in message
    assert kind in message
    assert "twice" in message


@pytest.mark.parametrize(
    "rows, cols, bad",
    [(0, 4, "rows"), (4, 0, "cols"), (65, 4, "rows"), (4, 65, "cols")],
)
def test_bad_sizes(rows, cols, bad):
    with pytest.raises(LayoutError) as info:
        Layout(rows=rows, cols=cols, goal=(0, 0), hazards=())
    message = str(info.value)
    assert bad in message
    assert "64" in message


@pytest.mark.parametrize("side", [1, 64])
def test_size_limits_are_inclusive(side):
    lay = Layout(rows=side, cols=2, goal=(0, 0), hazards=())
    assert lay.rows == side
    assert lay.n_cells == side * 2


@pytest.mark.parametrize("value", [True, 4.0, "4"])
def test_size_must_be_an_int(value):
    with pytest.raises(LayoutError, match="whole number"):
        Layout(rows=value, cols=4)


@pytest.mark.parametrize("goal", [(1,), (1, 2, 3), (1.0, 2), "22", None, (True, 0)])
def test_cell_must_be_a_pair_of_ints(goal):
    with pytest.raises(LayoutError, match="goal"):
        Layout(goal=goal)


def test_lists_are_normalised_to_tuples():
    lay = Layout(goal=[2, 2], hazards=[[1, 2], [3, 2]], shelves=[[0, 0]], start=[0, 3])
    assert lay.goal == (2, 2)
    assert lay.hazards == ((1, 2), (3, 2))
    assert lay.shelves == ((0, 0),)
    assert lay.start == (0, 3)
    assert lay == Layout(shelves=((0, 0),), start=(0, 3))
    hash(lay)  # a frozen dataclass of tuples must hash; raises TypeError otherwise


def test_one_cell_grid_is_rejected():
    with pytest.raises(LayoutError, match="at least 2 cells"):
        Layout(rows=1, cols=1, goal=(0, 0), hazards=())


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(rows=1, cols=2, goal=(0, 0), hazards=((0, 1),)),
        dict(rows=1, cols=3, goal=(0, 0), hazards=((0, 1),), shelves=((0, 2),)),
        dict(rows=2, cols=2, goal=(0, 0), hazards=((1, 1),), shelves=((0, 1), (1, 0))),
    ],
)
def test_no_free_cell(kwargs):
    with pytest.raises(LayoutError, match="no free cell"):
        Layout(**kwargs)


# --- derived geometry ---------------------------------------------------------------------------


def test_free_and_terminal_cells_of_default():
    lay = Layout()
    # 16 cells minus the goal and the two hazards, in row-major order.
    expected = tuple(
        (r, c) for r in range(4) for c in range(4) if (r, c) not in {(2, 2), (1, 2), (3, 2)}
    )
    assert len(expected) == 13
    assert lay.free_cells == expected
    assert lay.terminal_cells == frozenset({(2, 2), (1, 2), (3, 2)})


def test_free_cells_exclude_shelves_but_include_start():
    lay = Layout(rows=2, cols=3, goal=(0, 2), hazards=((1, 2),), shelves=((0, 1),), start=(1, 1))
    assert lay.free_cells == ((0, 0), (1, 0), (1, 1))
    assert lay.terminal_cells == frozenset({(0, 2), (1, 2)})


@pytest.mark.parametrize("cell, index", [((0, 0), 0), ((0, 7), 7), ((2, 3), 19), ((4, 7), 39)])
def test_index_and_cell_are_row_major(cell, index):
    lay = Layout(rows=5, cols=8, goal=(2, 7), hazards=())
    assert lay.index(cell) == index  # row * 8 + col
    assert lay.cell(index) == cell


def test_kind():
    lay = Layout(shelves=((0, 0),), start=(0, 1))
    assert [lay.kind(c) for c in [(2, 2), (1, 2), (0, 0), (0, 1), (3, 3)]] == [
        "G", "H", "X", "S", ".",
    ]


# --- the text format ----------------------------------------------------------------------------


def test_from_text_with_spaces_comments_and_blank_lines():
    text = """
    # a comment line
    . . . .

    . . H .
      # an indented comment
    . . G .
    . . H .
    """
    assert Layout.from_text(text) == Layout()


def test_from_text_spaces_are_optional():
    with_spaces = Layout.from_text(". . . .\n. . H .\n. . G .\n. . H .\n")
    without = Layout.from_text("....\n..H.\n..G.\n..H.\n")
    mixed = Layout.from_text(". ...\n..\tH.\n. .G .\n..H .\n")
    assert with_spaces == without == mixed == Layout()


def test_from_text_shelves_and_start():
    lay = Layout.from_text("S X .\n. X G\n. . H\n")
    assert (lay.rows, lay.cols) == (3, 3)
    assert lay.start == (0, 0)
    assert lay.shelves == ((0, 1), (1, 1))
    assert lay.goal == (1, 2)
    assert lay.hazards == ((2, 2),)


def test_from_text_without_start_has_random_start():
    assert Layout.from_text("G .\n").start is None


@pytest.mark.parametrize("text, count", [(". . .\n. . H\n", 0), ("G . G\n. . .\n", 2)])
def test_from_text_needs_exactly_one_goal(text, count):
    with pytest.raises(LayoutError) as info:
        Layout.from_text(text, source="w.txt")
    message = str(info.value)
    assert "goal" in message
    assert f"found {count}" in message
    assert "w.txt" in message


def test_from_text_at_most_one_start():
    with pytest.raises(LayoutError, match="start"):
        Layout.from_text("S . S\n. G .\n")


def test_from_text_ragged_rows_name_source_and_line():
    # Line numbers count every line of the text: line 1 comment, 2 and 3 rows, 4 blank, 5 ragged.
    text = "# header\n. . .\n. G .\n\n. .\n"
    with pytest.raises(LayoutError) as info:
        Layout.from_text(text, source="ware.txt")
    message = str(info.value)
    assert "ware.txt:5" in message
    assert "row has 2 cells" in message
    assert "first row has 3" in message


@pytest.mark.parametrize("char, line", [("Q", 2), ("g", 1), ("*", 3)])
def test_from_text_unknown_character(char, line):
    rows = [". . .", ". G .", ". . ."]
    r = line - 1
    rows[r] = rows[r][:-1] + char
    with pytest.raises(LayoutError) as info:
        Layout.from_text("\n".join(rows), source="bad.txt")
    message = str(info.value)
    assert f"bad.txt:{line}" in message
    assert repr(char) in message


def test_from_text_empty():
    with pytest.raises(LayoutError, match="no grid rows"):
        Layout.from_text("# only a comment\n\n", source="e.txt")


def test_from_text_invalid_layout_names_source():
    # Parses fine, but a 1x2 grid with a goal and a hazard has no free cell.
    with pytest.raises(LayoutError) as info:
        Layout.from_text("G H\n", source="tiny.txt")
    assert str(info.value).startswith("tiny.txt:")
    assert "no free cell" in str(info.value)


def test_to_text_of_default():
    assert Layout().to_text() == ". . . .\n. . H .\n. . G .\n. . H .\n"


def test_to_text_shows_shelves_and_start():
    lay = Layout(rows=2, cols=3, goal=(0, 2), hazards=((1, 2),), shelves=((0, 1),), start=(1, 0))
    assert lay.to_text() == ". X G\nS . H\n"


ROUND_TRIP = [
    Layout(),
    Layout(rows=2, cols=3, goal=(0, 2), hazards=((1, 2),), shelves=((0, 1),), start=(1, 0)),
    Layout(rows=1, cols=2, goal=(0, 1), hazards=()),
    Layout(rows=5, cols=8, goal=(2, 7), hazards=((2, 3),), shelves=((1, 1), (3, 6)), start=(2, 0)),
]


@pytest.mark.parametrize("lay", ROUND_TRIP)
def test_text_round_trip(lay):
    assert Layout.from_text(lay.to_text()) == lay


@pytest.mark.parametrize("lay", ROUND_TRIP)
def test_dict_round_trip_through_json(lay):
    data = json.loads(json.dumps(lay.to_dict()))
    assert Layout.from_dict(data) == lay


def test_to_dict_of_default():
    assert Layout().to_dict() == {
        "rows": 4,
        "cols": 4,
        "goal": [2, 2],
        "hazards": [[1, 2], [3, 2]],
        "shelves": [],
        "start": None,
    }


def test_from_dict_optional_keys_default():
    lay = Layout.from_dict({"rows": 3, "cols": 3, "goal": [1, 1]})
    assert lay.hazards == () and lay.shelves == () and lay.start is None


@pytest.mark.parametrize(
    "data, pattern",
    [
        ({"rows": 4, "cols": 4, "goal": [2, 2], "walls": []}, "walls"),
        ({"rows": 4, "goal": [2, 2]}, "cols"),
        ({"rows": 4, "cols": 4}, "goal"),
        ([4, 4], "list"),
        ({"rows": 4, "cols": 4, "goal": [4, 4]}, r"\(4,4\)"),
    ],
)
def test_from_dict_errors(data, pattern):
    with pytest.raises(LayoutError, match=pattern):
        Layout.from_dict(data)


# --- parse_cell and parse_size ------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, cell",
    [("2,2", (2, 2)), ("(0,3)", (0, 3)), (" 1 , 4 ", (1, 4)), ("(10,0)", (10, 0)), ("-1,2", (-1, 2))],
)
def test_parse_cell_good(text, cell):
    assert parse_cell(text) == cell


@pytest.mark.parametrize("text", ["2", "2,2,2", "a,b", "", "2;2", "1.5,2", "(,)"])
def test_parse_cell_bad(text):
    with pytest.raises(LayoutError) as info:
        parse_cell(text, what="start")
    message = str(info.value)
    assert "start" in message
    assert repr(text) in message


@pytest.mark.parametrize(
    "text, size", [("4", (4, 4)), ("5x7", (5, 7)), ("5X7", (5, 7)), ("6×3", (6, 3)), ("12x1", (12, 1))]
)
def test_parse_size_good(text, size):
    assert parse_size(text) == size


@pytest.mark.parametrize("text", ["", "x", "5x", "x7", "5x7x2", "four", "4.5", "5,7"])
def test_parse_size_bad(text):
    with pytest.raises(LayoutError) as info:
        parse_size(text)
    assert repr(text) in str(info.value)


# --- loading ------------------------------------------------------------------------------------


def test_builtin_layouts_are_listed():
    assert {"paper", "shelves-6x6", "aisle-5x8"} <= set(builtin_layouts())


def test_load_paper():
    assert load_layout("paper") == Layout()


def test_load_shelves_6x6():
    # From the file: goal at row 4 col 4, hazards (2,3) and (4,2), shelves on rows 1 and 3.
    lay = load_layout("shelves-6x6")
    assert (lay.rows, lay.cols) == (6, 6)
    assert lay.goal == (4, 4)
    assert set(lay.hazards) == {(2, 3), (4, 2)}
    assert set(lay.shelves) == {(1, 1), (1, 2), (1, 4), (3, 1), (3, 2), (3, 4)}
    assert lay.start is None
    assert len(lay.free_cells) == 36 - 1 - 2 - 6


def test_load_aisle_5x8():
    lay = load_layout("aisle-5x8")
    assert (lay.rows, lay.cols) == (5, 8)
    assert lay.start == (2, 0)
    assert lay.goal == (2, 7)
    assert lay.hazards == ((2, 3),)
    assert set(lay.shelves) == {(r, c) for r in (1, 3) for c in range(1, 7)}


def test_load_by_path(tmp_path):
    path = tmp_path / "mine.txt"
    path.write_text("# mine\nS . .\n. X G\n", encoding="utf-8")
    lay = load_layout(str(path))
    assert lay == Layout(rows=2, cols=3, goal=(1, 2), hazards=(), shelves=((1, 1),), start=(0, 0))


def test_load_by_path_error_names_the_file(tmp_path):
    path = tmp_path / "broken.txt"
    path.write_text(". . .\n. G\n", encoding="utf-8")
    with pytest.raises(LayoutError, match=r"broken\.txt:2"):
        load_layout(str(path))


def test_load_unreadable_path(tmp_path):
    # A directory exists but cannot be read as a layout file.
    with pytest.raises(LayoutError, match="cannot read layout file"):
        load_layout(str(tmp_path))


def test_missing_name_lists_builtins():
    with pytest.raises(LayoutError) as info:
        load_layout("no-such-layout")
    message = str(info.value)
    assert "no-such-layout" in message
    for name in ("paper", "shelves-6x6", "aisle-5x8"):
        assert name in message


def test_layout_files_must_be_regular_and_small(tmp_path):
    """Read without blocking or filling memory: a FIFO, a device and a big file are refused."""
    fifo = tmp_path / "pipe.txt"
    os.mkfifo(fifo)
    with pytest.raises(LayoutError, match=r"pipe\.txt: it is a FIFO \(named pipe\), not a regular file"):
        Layout.from_file(fifo)
    with pytest.raises(LayoutError, match="/dev/zero: it is a device, not a regular file"):
        load_layout("/dev/zero")
    big = tmp_path / "big.txt"
    big.write_bytes(b"G .\n" + b"#" * (1 << 20))
    with pytest.raises(LayoutError, match="larger than the 1 MiB limit"):
        Layout.from_file(big)
    big.write_bytes(b"G .\n" + b"#" * ((1 << 20) - 5) + b"\n")  # exactly the limit: read
    assert Layout.from_file(big).goal == (0, 0)
