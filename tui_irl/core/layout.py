"""Warehouse layouts: grid size, the task cell (goal), hazards, shelves and the start cell.

A layout is plain data, validated once when it is made. It reads and writes a small text
format, one grid row per line::

    # the reference study's warehouse
    . . . .
    . . H .
    . . G .
    . . H .

``.`` floor, ``G`` the goal (exactly one), ``H`` a hazard, ``X`` a shelf (blocks movement),
``S`` a fixed start cell (at most one; without it every episode starts on a random free cell).
Spaces between cells are optional. Lines starting with ``#`` are comments; blank lines are
ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tui_irl.base.errors import UserError
from tui_irl.base.files import UnreadableFile, read_regular
from tui_irl.base.limits import MAX_LAYOUT_BYTES, whole_number

Cell = tuple[int, int]

FLOOR, GOAL, HAZARD, SHELF, START = ".", "G", "H", "X", "S"
_CELL_CHARS = {FLOOR, GOAL, HAZARD, SHELF, START}
MAX_SIDE = 64
"""The largest number of rows or columns a layout may have."""


class LayoutError(UserError):
    """A layout that cannot be used: a cell outside the grid, overlapping cells, a bad file."""


def _fmt(cell: Cell) -> str:
    return f"({cell[0]},{cell[1]})"


@dataclass(frozen=True)
class Layout:
    """The geometry of one warehouse grid. Positions are ``(row, col)``, zero-based, row 0 on top.

    Raises:
        LayoutError: on construction, if the layout is unusable.
    """

    rows: int = 4
    """Number of grid rows."""
    cols: int = 4
    """Number of grid columns."""
    goal: Cell = (2, 2)
    """The task cell; reaching it ends the episode with the goal reward."""
    hazards: tuple[Cell, ...] = ((1, 2), (3, 2))
    """Cells that end the episode with the hazard reward."""
    shelves: tuple[Cell, ...] = ()
    """Cells that block movement: moving into one leaves the robot in place."""
    start: Cell | None = None
    """A fixed start cell, or None for a uniformly random free cell each episode."""

    def __post_init__(self) -> None:
        # Normalise lists (from JSON or options) into tuples so layouts hash and compare.
        object.__setattr__(self, "goal", _cell(self.goal, "goal"))
        # Cells are kept in row-major order, so that layouts with the same cells compare equal.
        hazards = [_cell(c, "hazard") for c in self.hazards]
        shelves = [_cell(c, "shelf") for c in self.shelves]
        object.__setattr__(self, "hazards", tuple(sorted(hazards)))
        object.__setattr__(self, "shelves", tuple(sorted(shelves)))
        if self.start is not None:
            object.__setattr__(self, "start", _cell(self.start, "start"))
        self._validate()

    def _validate(self) -> None:
        for name, value in (("rows", self.rows), ("cols", self.cols)):
            if isinstance(value, bool) or not isinstance(value, int):
                raise LayoutError(f"layout {name} must be a whole number, not {value!r}")
            if not 1 <= value <= MAX_SIDE:
                raise LayoutError(f"layout {name} must be between 1 and {MAX_SIDE}, not {value}")
        if self.rows * self.cols < 2:
            raise LayoutError("a layout needs at least 2 cells")
        size = f"{self.rows}x{self.cols}"
        named = [("goal", self.goal)]
        named += [("hazard", c) for c in self.hazards]
        named += [("shelf", c) for c in self.shelves]
        if self.start is not None:
            named.append(("start", self.start))
        seen: dict[Cell, str] = {}
        for what, cell in named:
            r, c = cell
            if not (0 <= r < self.rows and 0 <= c < self.cols):
                raise LayoutError(f"{what} {_fmt(cell)} is outside the {size} grid")
            if cell in seen:
                other = seen[cell]
                if other == what:
                    raise LayoutError(f"{what} {_fmt(cell)} is listed twice")
                raise LayoutError(f"{what} {_fmt(cell)} is on the {other}")
            seen[cell] = what
        if not self.free_cells:
            raise LayoutError("the layout has no free cell to start from")

    # --- derived geometry -------------------------------------------------------------------
    @property
    def n_cells(self) -> int:
        """Number of cells, which is also the number of environment states."""
        return self.rows * self.cols

    def index(self, cell: Cell) -> int:
        """The state index of ``cell``: ``row * cols + col``."""
        return cell[0] * self.cols + cell[1]

    def cell(self, index: int) -> Cell:
        """The ``(row, col)`` of state ``index``."""
        return divmod(index, self.cols)

    @property
    def terminal_cells(self) -> frozenset[Cell]:
        """The goal and the hazards: cells where an episode ends."""
        return frozenset((self.goal, *self.hazards))

    @property
    def free_cells(self) -> tuple[Cell, ...]:
        """Cells a robot can start on: neither terminal nor a shelf, in row-major order."""
        blocked = {self.goal, *self.hazards, *self.shelves}
        return tuple(
            (r, c) for r in range(self.rows) for c in range(self.cols) if (r, c) not in blocked
        )

    def unreachable_cells(self) -> tuple[Cell, ...]:
        """Free cells from which no path reaches the goal, in row-major order.

        A path moves up, down, left or right through free cells (shelves block, hazards end the
        episode). From such a cell the goal reward can never be earned: a layout with any is
        legal, but worth a warning.
        """
        blocked = {*self.hazards, *self.shelves}
        reached = {self.goal}
        frontier = [self.goal]
        while frontier:
            r, c = frontier.pop()
            for nxt in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if (nxt not in reached and nxt not in blocked
                        and 0 <= nxt[0] < self.rows and 0 <= nxt[1] < self.cols):
                    reached.add(nxt)
                    frontier.append(nxt)
        return tuple(cell for cell in self.free_cells if cell not in reached)

    def kind(self, cell: Cell) -> str:
        """The text-format character of ``cell`` (``.``, ``G``, ``H``, ``X`` or ``S``)."""
        if cell == self.goal:
            return GOAL
        if cell in self.hazards:
            return HAZARD
        if cell in self.shelves:
            return SHELF
        if cell == self.start:
            return START
        return FLOOR

    # --- text and dict forms ----------------------------------------------------------------
    def to_text(self) -> str:
        """The layout in the text format, one row per line, cells separated by spaces."""
        return "".join(
            " ".join(self.kind((r, c)) for c in range(self.cols)) + "\n" for r in range(self.rows)
        )

    def to_dict(self) -> dict:
        """A JSON-ready dict; :meth:`from_dict` reads it back."""
        return {
            "rows": self.rows,
            "cols": self.cols,
            "goal": list(self.goal),
            "hazards": [list(c) for c in self.hazards],
            "shelves": [list(c) for c in self.shelves],
            "start": None if self.start is None else list(self.start),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Layout:
        """Build a layout from :meth:`to_dict` output.

        Raises:
            LayoutError: if keys are missing or unknown, or the layout is unusable.
        """
        if not isinstance(data, dict):
            raise LayoutError(f"a layout must be an object, not {type(data).__name__}")
        known = {"rows", "cols", "goal", "hazards", "shelves", "start"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise LayoutError(f"unknown layout key {unknown[0]!r}")
        missing = sorted({"rows", "cols", "goal"} - set(data))
        if missing:
            raise LayoutError(f"layout is missing {missing[0]!r}")
        return cls(
            rows=data["rows"],
            cols=data["cols"],
            goal=data["goal"],
            hazards=tuple(data.get("hazards", ())),
            shelves=tuple(data.get("shelves", ())),
            start=data.get("start"),
        )

    @classmethod
    def from_text(cls, text: str, source: str = "<layout>") -> Layout:
        """Parse the text format (see the module docstring).

        Args:
            text: the layout text.
            source: a name for error messages, such as the file path.

        Raises:
            LayoutError: naming ``source:line`` for a bad character, ragged rows, no goal, …
        """
        grid: list[tuple[int, str]] = []
        for number, raw in enumerate(text.splitlines(), start=1):
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            cells = line.replace(" ", "").replace("\t", "")
            bad = sorted(set(cells) - _CELL_CHARS)
            if bad:
                raise LayoutError(
                    f"{source}:{number}: unknown cell {bad[0]!r} (use . G H X S)"
                )
            grid.append((number, cells))
        if not grid:
            raise LayoutError(f"{source}: no grid rows found")
        width = len(grid[0][1])
        for number, cells in grid:
            if len(cells) != width:
                raise LayoutError(
                    f"{source}:{number}: row has {len(cells)} cells, the first row has {width}"
                )
        found: dict[str, list[Cell]] = {k: [] for k in _CELL_CHARS}
        for r, (_, cells) in enumerate(grid):
            for c, ch in enumerate(cells):
                found[ch].append((r, c))
        if len(found[GOAL]) != 1:
            raise LayoutError(f"{source}: a layout needs exactly one goal G, found {len(found[GOAL])}")
        if len(found[START]) > 1:
            raise LayoutError(f"{source}: at most one start S, found {len(found[START])}")
        try:
            return cls(
                rows=len(grid),
                cols=width,
                goal=found[GOAL][0],
                hazards=tuple(found[HAZARD]),
                shelves=tuple(found[SHELF]),
                start=found[START][0] if found[START] else None,
            )
        except LayoutError as exc:
            raise LayoutError(f"{source}: {exc}") from None

    @classmethod
    def from_file(cls, path: str | Path) -> Layout:
        """Read a layout file (a regular file of at most :data:`~tui_irl.base.limits.MAX_LAYOUT_BYTES`).

        Raises:
            LayoutError: if the file cannot be read or parsed.
        """
        p = Path(path)
        try:
            text = read_regular(p, MAX_LAYOUT_BYTES).decode("utf-8")
        except (UnreadableFile, UnicodeDecodeError) as exc:
            raise LayoutError(f"cannot read layout file {p}: {exc}") from None
        return cls.from_text(text, source=str(p))


def _cell(value: object, what: str) -> Cell:
    """Coerce a 2-sequence of ints into a cell tuple, or raise a LayoutError naming ``what``."""
    if isinstance(value, (list, tuple)) and len(value) == 2:
        r, c = value
        if all(isinstance(v, int) and not isinstance(v, bool) for v in (r, c)):
            return (r, c)
    raise LayoutError(f"{what} must be a (row, col) pair of whole numbers, not {value!r}")


def parse_cell(text: str, what: str = "cell") -> Cell:
    """Parse ``"ROW,COL"`` (also ``"(ROW,COL)"``) into a cell, written with the digits 0-9.

    Raises:
        LayoutError: naming ``what`` and the text.
    """
    stripped = text.strip().strip("()")
    parts = stripped.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return (whole_number(parts[0]), whole_number(parts[1]))
    except ValueError:
        raise LayoutError(f"{what} must look like ROW,COL (for example 2,2), not {text!r}") from None


def parse_size(text: str) -> tuple[int, int]:
    """Parse a grid size: ``"4"`` (square) or ``"ROWSxCOLS"`` such as ``"5x7"``, in the digits 0-9.

    Raises:
        LayoutError: if it is not one or two whole numbers.
    """
    parts = text.lower().replace("×", "x").split("x")
    try:
        if len(parts) == 1:
            n = whole_number(parts[0])
            return (n, n)
        if len(parts) == 2:
            return (whole_number(parts[0]), whole_number(parts[1]))
    except ValueError:
        pass
    raise LayoutError(f"grid size must look like 4 or 5x7, not {text!r}")


BUILTIN_LAYOUTS_DIR = Path(__file__).resolve().parent.parent / "layouts"


def builtin_layouts() -> dict[str, Path]:
    """The layout files shipped with tui-irl, by name (file name without ``.txt``)."""
    return {p.stem: p for p in sorted(BUILTIN_LAYOUTS_DIR.glob("*.txt"))}


def load_layout(spec: str) -> Layout:
    """Load a layout by built-in name (``paper``, ``shelves-6x6``, …) or by file path.

    Raises:
        LayoutError: if neither a built-in name nor a readable file.
    """
    builtins = builtin_layouts()
    if spec in builtins:
        return Layout.from_file(builtins[spec])
    path = Path(spec)
    if not path.exists():
        names = ", ".join(builtins) or "none"
        raise LayoutError(f"no layout file {spec!r} (built-in layouts: {names})")
    return Layout.from_file(path)


__all__ = [
    "Cell",
    "Layout",
    "LayoutError",
    "builtin_layouts",
    "load_layout",
    "parse_cell",
    "parse_size",
]
