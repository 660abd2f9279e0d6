"""Pictures of the warehouse as numpy RGB arrays — numpy only, no pygame.

The environment's ``rgb_array`` render mode, the pygame window and PNG snapshots all draw with
:func:`draw_frame`, so every picture of a state has the same pixels. The look follows the
reference study: a white floor, a blue circle robot, a green goal square, black hazard squares,
100-pixel cells; shelves are brown, the proposed action is an arrow from the robot (orange when
greedy, magenta when exploratory).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tui_irl.core.layout import Cell, Layout

WHITE = (255, 255, 255)
GRID = (190, 190, 190)
BLUE = (0, 0, 255)
GREEN = (0, 200, 0)
BLACK = (0, 0, 0)
BROWN = (140, 90, 40)
ORANGE = (255, 140, 0)
MAGENTA = (200, 0, 200)
POLICY = (90, 90, 90)

# Unit direction (drow, dcol) of each action: 0 UP, 1 DOWN, 2 LEFT, 3 RIGHT.
DIRECTIONS = ((-1, 0), (1, 0), (0, -1), (0, 1))


def _heat(value: float, scale: float) -> tuple[int, int, int]:
    """White for 0, towards green for positive and towards red for negative values."""
    x = 0.0 if scale <= 0 else max(-1.0, min(1.0, value / scale))
    if x >= 0:
        return (int(255 - 135 * x), 255, int(255 - 135 * x))
    return (255, int(255 + 135 * x), int(255 + 135 * x))


def _arrow(img: np.ndarray, top: int, left: int, size: int, action: int, colour, width: float,
           start: float = 0.0, length: float = 0.45) -> None:
    """Draw an arrow from the centre of the cell at (top, left) along ``action``.

    ``start`` and ``length`` are in cell sizes from the centre; an arrow longer than half a cell
    reaches into the next cell (clipped at the picture's edge).
    """
    dr, dc = DIRECTIONS[action]
    reach = int(np.ceil(length * size)) + 1
    cy, cx = top + (size - 1) / 2, left + (size - 1) / 2
    y0, y1 = max(0, int(cy) - reach), min(img.shape[0], int(cy) + reach + 1)
    x0, x1 = max(0, int(cx) - reach), min(img.shape[1], int(cx) + reach + 1)
    ys, xs = np.mgrid[y0:y1, x0:x1]
    # Coordinates relative to the cell centre, rotated so the arrow points along +u.
    u = (ys - cy) * dr + (xs - cx) * dc
    v = (ys - cy) * dc - (xs - cx) * dr
    end, head = length * size, 0.18 * size
    shaft = (u >= start * size) & (u <= end - head) & (np.abs(v) <= width * size / 2)
    tip = (u > end - head) & (u <= end) & (np.abs(v) <= (end - u) * 0.75)
    img[y0:y1, x0:x1][shaft | tip] = colour


def draw_frame(
    layout: Layout,
    robot: Cell | None,
    *,
    cell_size: int = 100,
    action: int | None = None,
    explored: bool = False,
    values: np.ndarray | None = None,
    policy: Sequence[int | None] | None = None,
) -> np.ndarray:
    """Draw one state of the warehouse.

    Args:
        layout: the grid to draw.
        robot: the robot's cell, or None to draw no robot.
        cell_size: pixels per cell side.
        action: the proposed action, drawn as an arrow from the robot; None for no arrow.
        explored: whether the proposal was exploratory (magenta arrow) or greedy (orange).
        values: optional V(s) per state (length ``rows * cols``), drawn as a heat map.
        policy: optional greedy action per state (None where all actions tie), drawn as small grey
            arrows.

    Returns:
        A ``(rows * cell_size, cols * cell_size, 3)`` uint8 array.
    """
    size = int(cell_size)
    img = np.empty((layout.rows * size, layout.cols * size, 3), dtype=np.uint8)
    img[:] = WHITE
    scale = float(np.max(np.abs(values))) if values is not None and len(values) else 0.0
    terminal = layout.terminal_cells
    pad = max(1, size // 10)
    for r in range(layout.rows):
        for c in range(layout.cols):
            top, left = r * size, c * size
            cell = img[top : top + size, left : left + size]
            if values is not None and (r, c) not in terminal and (r, c) not in layout.shelves:
                cell[:] = _heat(float(values[layout.index((r, c))]), scale)
            if (r, c) == layout.goal:
                cell[pad : size - pad, pad : size - pad] = GREEN
            elif (r, c) in layout.hazards:
                cell[pad : size - pad, pad : size - pad] = BLACK
            elif (r, c) in layout.shelves:
                cell[:] = BROWN
            elif policy is not None and (r, c) != robot:
                greedy = policy[layout.index((r, c))]
                if greedy is not None:
                    _arrow(img, top, left, size, int(greedy), POLICY, 0.06)
    # Grid lines on top of the cell fills.
    line = max(1, size // 50)
    for r in range(layout.rows + 1):
        y = min(r * size, img.shape[0] - line)
        img[y : y + line, :] = GRID
    for c in range(layout.cols + 1):
        x = min(c * size, img.shape[1] - line)
        img[:, x : x + line] = GRID
    if robot is not None:
        top, left = robot[0] * size, robot[1] * size
        ys, xs = np.mgrid[0:size, 0:size]
        centre = (size - 1) / 2
        disc = (ys - centre) ** 2 + (xs - centre) ** 2 <= (0.3 * size) ** 2
        img[top : top + size, left : left + size][disc] = BLUE
        if action is not None:
            # From the edge of the robot into the next cell: where the action would take it.
            _arrow(img, top, left, size, int(action), MAGENTA if explored else ORANGE, 0.12,
                   start=0.3, length=0.8)
    return img
