"""The grid-world warehouse: its model, :class:`Warehouse`, and its Gymnasium environment.

:class:`Warehouse` is the whole environment — transitions, starts, rewards, episode ends,
pictures — without Gymnasium, so the session loop, the sweep engine and the metrics run (and the
app's first screen draws) without importing it. ``WarehouseEnv``, the Gymnasium environment, is
:class:`Warehouse` plus ``gymnasium.Env`` and the two ``Discrete`` spaces; it lives in
:mod:`tui_irl.core.gym_env` (``tui_irl.core.WarehouseEnv`` loads it on first use).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import numpy as np

from tui_irl.core.draw import draw_frame
from tui_irl.core.layout import Cell, Layout, LayoutError, load_layout
from tui_irl.core.registration import ENV_ID, MAX_EPISODE_STEPS, register_envs  # noqa: F401 (re-exported)

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
ACTION_NAMES = ("UP", "DOWN", "LEFT", "RIGHT")
_MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))


def as_layout(layout: Layout | str | Path | dict | None) -> Layout:
    """The layout named by any of the forms a user passes.

    Accepts a Layout, a built-in layout name or file path, a :meth:`Layout.to_dict` dict, or
    None (the reference study's 4×4 layout).
    """
    if layout is None:
        return Layout()
    if isinstance(layout, Layout):
        return layout
    if isinstance(layout, dict):
        return Layout.from_dict(layout)
    if isinstance(layout, (str, Path)):
        return load_layout(str(layout))
    raise LayoutError(f"a layout must be a Layout, a name, a path or a dict, not {layout!r}")


def _contains(n: int, x: object) -> bool:
    """Whether ``x`` is in ``Discrete(n)``, by the rule of Gymnasium's ``Discrete.contains``."""
    if type(x) is int:  # the common case, first
        return 0 <= x < n
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return bool(0 <= x < n)
    if isinstance(x, np.ndarray) and x.shape == () and np.issubdtype(x.dtype, np.integer):
        return 0 <= int(x) < n
    return False


def _bad_action(action: object) -> str:
    return (f"action {action!r} is not in the action space Discrete(4): "
            "0 UP, 1 DOWN, 2 LEFT or 3 RIGHT")


def _bad_state(state: object, n_states: int) -> str:
    return f"state {state!r} is not in the observation space Discrete({n_states}): 0 to {n_states - 1}"


class Warehouse:
    """A robot learns to reach its task cell in a grid-world warehouse.

    (:class:`Warehouse` is the model without Gymnasium; ``WarehouseEnv`` adds ``gymnasium.Env``
    and the ``Discrete`` spaces below.)

    ## Description
    The robot moves on a ``rows × cols`` grid (default: the reference study's 4×4 warehouse,
    goal (2,2), hazards (1,2) and (3,2)). Reaching the goal ends the episode with a reward,
    stepping onto a hazard ends it with a penalty. Shelves block movement. Moves are
    deterministic; all transitions are precomputed in :attr:`P` (``P[s][a] == [(1.0, s', r,
    terminated)]``, the Gymnasium toy-text convention) so planners can read the model.

    ## Action Space
    ``Discrete(4)``: ``0`` UP, ``1`` DOWN, ``2`` LEFT, ``3`` RIGHT. Moving into the border or a
    shelf leaves the robot in place.

    ## Observation Space
    ``Discrete(rows * cols)``: the robot's cell as ``row * cols + col``, row 0 on top.

    ## Starting State
    A uniformly random free cell (neither goal, hazard nor shelf) each episode, or the layout's
    fixed start cell; ``reset(options={"start": (row, col)})`` overrides both for one episode.

    ## Rewards
    ``goal_reward`` (+10) on entering the goal, ``hazard_reward`` (−10) on entering a hazard,
    ``step_reward`` (0) for any other move.

    ## Episode End
    Terminated on the goal or a hazard. ``gym.make`` wraps the environment in Gymnasium's
    ``TimeLimit`` with the registered ``max_episode_steps=120`` (the reference study's limit;
    ``gym.make(ENV_ID, max_episode_steps=N)`` or ``TimeLimit(WarehouseEnv(), N)`` for another),
    which truncates the episode. ``max_steps`` is the environment's own cut, off by default; the
    session loop sets it to its ``--max-steps``. ``info`` is empty.

    ## Arguments
    ``render_mode`` (``"ansi"`` or ``"rgb_array"``), ``layout`` (a :class:`Layout`, built-in name,
    file path or dict), ``start`` (a ``(row, col)`` free cell every episode starts from instead of
    the layout's), ``max_steps`` (truncate after that many steps; None: never), ``goal_reward``,
    ``hazard_reward``, ``step_reward``,
    ``cell_size`` (pixels per cell in ``rgb_array`` frames) and ``rng``: a
    ``numpy.random.Generator`` to draw start cells from, so that one generator can drive the
    environment, the agent and the teacher of a session (``reset(seed=...)`` replaces it, as in
    every Gymnasium environment).
    """

    metadata: dict[str, Any] = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        layout: Layout | str | Path | dict | None = None,
        start: tuple[int, int] | None = None,
        max_steps: int | None = None,
        goal_reward: float = 10.0,
        hazard_reward: float = -10.0,
        step_reward: float = 0.0,
        cell_size: int = 100,
        rng: np.random.Generator | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1):
            raise LayoutError(f"max_steps must be a whole number of at least 1 or None, not {max_steps!r}")
        self.layout = as_layout(layout)
        self.render_mode = render_mode
        self.max_steps = max_steps
        self._cut = max_steps if max_steps is not None else sys.maxsize
        self.goal_reward = float(goal_reward)
        self.hazard_reward = float(hazard_reward)
        self.step_reward = float(step_reward)
        self.cell_size = int(cell_size)
        lay = self.layout
        self.n_states = lay.n_cells
        self.n_actions = 4
        self._free_states = [lay.index(c) for c in lay.free_cells]
        self.terminal = np.zeros(self.n_states, dtype=bool)
        for cell in lay.terminal_cells:
            self.terminal[lay.index(cell)] = True
        # The transition table: flat list indexed by s * 4 + a of (s', r, terminated), and the
        # toy-text form P[s][a] = [(prob, s', r, terminated)].
        self._table: list[tuple[int, float, bool]] = []
        self.P: dict[int, dict[int, list[tuple[float, int, float, bool]]]] = {}
        for s in range(self.n_states):
            self.P[s] = {}
            for a in range(self.n_actions):
                nxt, reward, done = self._model(lay.cell(s), a)
                self._table.append((nxt, reward, done))
                self.P[s][a] = [(1.0, nxt, reward, done)]
        if rng is not None:
            self.np_random = rng
        self.uniform: Callable[[], float] | None = None
        """If set, a function giving uniform numbers in [0, 1) that start cells are drawn with
        instead of ``np_random.random`` (a session's shared stream of the same generator)."""
        self.start: Cell | None = None if start is None else lay.cell(self._start_state(start))
        """The cell every episode starts from (``start`` or the layout's), None for a random one."""
        if self.start is None:
            self.start = lay.start
        self.s = self._free_states[0]
        self.t = 0
        self.lastaction: int | None = None

    def _model(self, cell: Cell, action: int) -> tuple[int, float, bool]:
        lay = self.layout
        here = lay.index(cell)
        if cell in lay.terminal_cells:  # terminal cells absorb, with no reward
            return here, 0.0, True
        dr, dc = _MOVES[action]
        r, c = cell[0] + dr, cell[1] + dc
        if not (0 <= r < lay.rows and 0 <= c < lay.cols) or (r, c) in lay.shelves:
            r, c = cell
        nxt = lay.index((r, c))
        if (r, c) == lay.goal:
            return nxt, self.goal_reward, True
        if (r, c) in lay.hazards:
            return nxt, self.hazard_reward, True
        return nxt, self.step_reward, False

    # --- seeding, as gymnasium.Env does it (WarehouseEnv takes gymnasium.Env's own) ---------------
    _np_random: np.random.Generator | None = None
    _np_random_seed: int | None = None

    @property
    def np_random(self) -> np.random.Generator:
        """The generator start cells are drawn from (seeded by ``reset(seed=...)``)."""
        rng = self._np_random
        if rng is None:
            rng = self._seed(None)
        return rng

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self._np_random, self._np_random_seed = value, -1

    def _seed(self, seed: int | None) -> np.random.Generator:
        """Seed a new generator with ``seed`` (None: fresh entropy); returns it."""
        ss = np.random.SeedSequence(seed)
        rng = np.random.Generator(np.random.PCG64(ss))
        # numpy types ``entropy`` for every kind of seed; one made of an int or None is an int.
        self._np_random, self._np_random_seed = rng, cast(int, ss.entropy)
        return rng

    @property
    def unwrapped(self) -> Warehouse:
        return self

    # --- Gymnasium API ----------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict]:
        """Start an episode; ``options={"start": (row, col)}`` (or a state index) fixes the cell."""
        if seed is not None:
            self._seed(seed)
        start = self.start if options is None else options.get("start", self.start)
        return self._restart(start), {}

    def _restart(self, start: Any) -> int:
        """:meth:`reset` from ``start`` (None: a random free cell); the start state.

        The session calls it once an episode with :attr:`start`.
        """
        if start is None:
            free = self._free_states
            u = self.uniform() if self.uniform is not None else self.np_random.random()
            self.s = s = free[int(u * len(free))]
        else:
            self.s = s = self._start_state(start)
        self.t = 0
        self.lastaction = None
        return s

    def _start_state(self, start: Any) -> int:
        """The state index of a start given as a ``(row, col)`` cell or a state index."""
        lay = self.layout
        if isinstance(start, (int, np.integer)) and not isinstance(start, bool):
            s = int(start)
        else:
            cell = tuple(start) if isinstance(start, (tuple, list, np.ndarray)) else ()
            if len(cell) != 2 or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in cell):
                raise LayoutError(f"start must be a (row, col) cell of whole numbers, not {start!r}")
            cell = (int(cell[0]), int(cell[1]))
            if not (0 <= cell[0] < lay.rows and 0 <= cell[1] < lay.cols):
                raise LayoutError(f"start {start!r} is outside the {lay.rows}x{lay.cols} grid")
            s = lay.index(cell)
        if s not in self._free_states:
            raise LayoutError(f"start {start!r} is not a free cell of the layout")
        return s

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        """Move the robot one cell; returns ``(obs, reward, terminated, truncated, info)``.

        Raises:
            ValueError: if ``action`` is not in the action space ``Discrete(4)`` (checked by the
                rule of ``action_space.contains``, as Gymnasium's own environments do).
        """
        if not _contains(4, action):
            raise ValueError(_bad_action(action))
        nxt, reward, terminated, truncated = self._move(int(action))
        return nxt, reward, terminated, truncated, {}

    def _move(self, action: int) -> tuple[int, float, bool, bool]:
        """:meth:`step` without the check of ``action`` or the info dict."""
        nxt, reward, terminated = self._table[self.s * 4 + action]
        self.s = nxt
        self.t = t = self.t + 1
        self.lastaction = action
        return nxt, reward, terminated, (not terminated) and t >= self._cut

    def render(self) -> str | np.ndarray | None:
        """An ``ansi`` text grid or an ``rgb_array`` frame of the current state."""
        if self.render_mode == "ansi":
            return self.render_text()
        if self.render_mode == "rgb_array":
            return draw_frame(self.layout, self.layout.cell(self.s), cell_size=self.cell_size)
        return None

    def render_text(self) -> str:
        """The grid as text: ``R`` robot, ``G`` goal, ``H`` hazards, ``X`` shelves, ``.`` floor."""
        lay = self.layout
        robot = lay.cell(self.s)
        lines = []
        if self.lastaction is not None:
            lines.append(f"  ({ACTION_NAMES[self.lastaction].title()})")
        for r in range(lay.rows):
            row = []
            for c in range(lay.cols):
                kind = lay.kind((r, c))
                row.append("R" if (r, c) == robot else ("." if kind == "S" else kind))
            lines.append(" ".join(row))
        return "\n".join(lines) + "\n"

    # --- model access for planners and the session ------------------------------------------
    def transition(self, state: int, action: int) -> tuple[int, float, bool]:
        """The deterministic model: ``(next_state, reward, terminated)`` of ``action`` in ``state``.

        Raises:
            ValueError: if ``state`` or ``action`` is outside its space.
        """
        if not _contains(self.n_states, state):
            raise ValueError(_bad_state(state, self.n_states))
        if not _contains(4, action):
            raise ValueError(_bad_action(action))
        return self._table[int(state) * 4 + int(action)]

    @property
    def free_states(self) -> list[int]:
        """State indices a robot can start from."""
        return list(self._free_states)

    def set_state(self, state: int, t: int = 0) -> None:
        """Put the robot on ``state`` with ``t`` steps taken (for undo and branching).

        Raises:
            ValueError: if ``state`` is not in the observation space ``Discrete(n_states)``.
        """
        if not _contains(self.n_states, state):
            raise ValueError(_bad_state(state, self.n_states))
        self.s = int(state)
        self.t = int(t)


def register() -> None:
    """Register :class:`WarehouseEnv` with Gymnasium as :data:`ENV_ID` (idempotent).

    An installed tui-irl also registers it whenever Gymnasium is imported (see
    :mod:`tui_irl.core.registration`), with the same spec: ``max_episode_steps=120``.
    """
    register_envs()
