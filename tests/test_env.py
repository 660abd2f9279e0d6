"""WarehouseEnv: the Gymnasium contract, transitions, episode ends, starts and pictures."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tui_irl.core  # noqa: F401  (registers tui_irl/Warehouse-v0)
from tui_irl.core.draw import draw_frame
from tui_irl.core.env import DOWN, ENV_ID, LEFT, RIGHT, UP
from tui_irl.core.gym_env import WarehouseEnv
from tui_irl.core.layout import Layout, LayoutError

BLUE = (0, 0, 255)
GREEN = (0, 200, 0)
BLACK = (0, 0, 0)
WHITE = (255, 255, 255)
BROWN = (140, 90, 40)
ORANGE = (255, 140, 0)
MAGENTA = (200, 0, 200)

# A 3x3 grid with a shelf in the middle, used for "shelves block" checks.
SHELF_LAYOUT = Layout(rows=3, cols=3, goal=(0, 2), hazards=((2, 2),), shelves=((1, 1),))


def idx(cell, cols=4):
    return cell[0] * cols + cell[1]


# --- the Gymnasium contract ---------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:.*Not able to test alternative render modes")
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"layout": "aisle-5x8"},  # shelves and a fixed start S
        {"layout": "shelves-6x6", "render_mode": "rgb_array", "cell_size": 10},
        {"render_mode": "ansi"},
    ],
)
def test_check_env_passes(kwargs):
    env = WarehouseEnv(**kwargs)
    check_env(env)  # raises AssertionError on a violated contract


def test_check_env_via_make_without_warnings():
    env = gym.make(ENV_ID, layout="aisle-5x8")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_gym_make_works():
    env = gym.make(ENV_ID)
    assert isinstance(env.unwrapped, WarehouseEnv)
    assert env.observation_space == gym.spaces.Discrete(16)
    assert env.action_space == gym.spaces.Discrete(4)
    obs, info = env.reset(seed=3)
    assert obs in env.unwrapped.free_states
    assert info == {}
    obs, reward, terminated, truncated, info = env.step(UP)
    assert 0 <= obs < 16


def test_gym_make_passes_layout_kwargs():
    env = gym.make(ENV_ID, layout="aisle-5x8", max_steps=7)
    base = env.unwrapped
    assert (base.layout.rows, base.layout.cols) == (5, 8)
    assert base.max_steps == 7
    assert env.reset()[0] == 2 * 8 + 0  # the fixed start S at (2,0)


def test_bad_render_mode_and_max_steps():
    with pytest.raises(ValueError):
        WarehouseEnv(render_mode="human")
    for bad in (0, -1, 2.5, True):
        with pytest.raises(LayoutError):
            WarehouseEnv(max_steps=bad)


# --- transitions --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "start, action, nxt, reward, terminated",
    [
        # the border: the robot stays where it is, reward 0
        ((0, 0), UP, (0, 0), 0.0, False),
        ((0, 0), LEFT, (0, 0), 0.0, False),
        ((0, 3), RIGHT, (0, 3), 0.0, False),
        ((0, 3), UP, (0, 3), 0.0, False),
        ((3, 0), DOWN, (3, 0), 0.0, False),
        ((3, 3), DOWN, (3, 3), 0.0, False),
        ((3, 3), RIGHT, (3, 3), 0.0, False),
        ((2, 0), LEFT, (2, 0), 0.0, False),
        # entering the goal (2,2)
        ((2, 1), RIGHT, (2, 2), 10.0, True),
        ((2, 3), LEFT, (2, 2), 10.0, True),
        # entering a hazard (1,2) or (3,2)
        ((1, 1), RIGHT, (1, 2), -10.0, True),
        ((0, 2), DOWN, (1, 2), -10.0, True),
        ((1, 3), LEFT, (1, 2), -10.0, True),
        ((3, 1), RIGHT, (3, 2), -10.0, True),
        ((3, 3), LEFT, (3, 2), -10.0, True),
        # ordinary moves
        ((0, 0), RIGHT, (0, 1), 0.0, False),
        ((0, 0), DOWN, (1, 0), 0.0, False),
        ((1, 1), UP, (0, 1), 0.0, False),
        ((1, 1), DOWN, (2, 1), 0.0, False),
        ((2, 1), LEFT, (2, 0), 0.0, False),
    ],
)
def test_default_transitions(start, action, nxt, reward, terminated):
    env = WarehouseEnv()
    obs, _ = env.reset(options={"start": start})
    assert obs == idx(start)
    obs, r, term, trunc, info = env.step(action)
    assert obs == idx(nxt)
    assert r == reward
    assert term is terminated
    assert trunc is False
    assert info == {}


@pytest.mark.parametrize(
    "start, action",
    [((1, 0), RIGHT), ((0, 1), DOWN), ((2, 1), UP), ((1, 2), LEFT)],
)
def test_shelves_block(start, action):
    env = WarehouseEnv(layout=SHELF_LAYOUT)
    env.reset(options={"start": start})
    obs, r, term, trunc, _ = env.step(action)
    assert obs == idx(start, cols=3)  # still in place: (1,1) is a shelf
    assert (r, term, trunc) == (0.0, False, False)


def test_shelf_in_aisle_blocks():
    env = WarehouseEnv(layout="aisle-5x8")
    env.reset(options={"start": (2, 1)})
    assert env.step(UP)[0] == 2 * 8 + 1  # (1,1) is a shelf
    assert env.step(DOWN)[0] == 2 * 8 + 1  # (3,1) is a shelf
    assert env.step(RIGHT)[0] == 2 * 8 + 2  # (2,2) is floor


def test_custom_rewards():
    env = WarehouseEnv(goal_reward=1.0, hazard_reward=-5.0, step_reward=-0.5)
    env.reset(options={"start": (2, 1)})
    assert env.step(UP)[1] == -0.5  # (2,1) -> (1,1), an ordinary move
    assert env.step(RIGHT)[1:3] == (-5.0, True)  # (1,1) -> hazard (1,2)
    env.reset(options={"start": (2, 1)})
    assert env.step(RIGHT)[1:3] == (1.0, True)


def test_terminal_cells_absorb_with_no_reward():
    env = WarehouseEnv()
    for cell in [(2, 2), (1, 2), (3, 2)]:
        for a in range(4):
            assert env.transition(idx(cell), a) == (idx(cell), 0.0, True)


@pytest.mark.parametrize("max_steps", [1, 5, 120])
def test_truncation_exactly_at_max_steps(max_steps):
    env = WarehouseEnv(max_steps=max_steps)
    env.reset(options={"start": (0, 0)})
    flags = [env.step(UP)[2:4] for _ in range(max_steps)]  # UP into the border forever
    assert flags[:-1] == [(False, False)] * (max_steps - 1)
    assert flags[-1] == (False, True)


def test_termination_on_the_last_step_is_not_truncation():
    env = WarehouseEnv(max_steps=1)
    env.reset(options={"start": (2, 1)})
    _, r, term, trunc, _ = env.step(RIGHT)
    assert (r, term, trunc) == (10.0, True, False)


def test_reset_restarts_the_step_count():
    env = WarehouseEnv(max_steps=3)
    env.reset(options={"start": (0, 0)})
    env.step(UP)
    env.step(UP)
    env.reset(options={"start": (0, 0)})
    assert [env.step(UP)[3] for _ in range(3)] == [False, False, True]


def test_P_matches_transition():
    for layout in (None, "aisle-5x8", "shelves-6x6", SHELF_LAYOUT):
        env = WarehouseEnv(layout=layout)
        assert sorted(env.P) == list(range(env.n_states))
        for s in range(env.n_states):
            assert sorted(env.P[s]) == [0, 1, 2, 3]
            for a in range(4):
                nxt, r, done = env.transition(s, a)
                assert env.P[s][a] == [(1.0, nxt, r, done)]


def test_step_agrees_with_transition():
    env = WarehouseEnv(layout="shelves-6x6")
    for s in env.free_states:
        for a in range(4):
            env.set_state(s)
            assert env.step(a)[:3] == env.transition(s, a)


# --- starts -------------------------------------------------------------------------------------


def test_reset_with_same_seed_is_repeatable():
    env = WarehouseEnv()
    for seed in range(20):
        first = env.reset(seed=seed)[0]
        env.step(RIGHT)
        assert env.reset(seed=seed)[0] == first


def test_starts_cover_exactly_the_free_cells():
    env = WarehouseEnv()
    free = set(env.free_states)
    # 16 cells minus goal (2,2) and hazards (1,2), (3,2)
    assert free == set(range(16)) - {10, 6, 14}
    starts = [env.reset(seed=seed)[0] for seed in range(400)]
    assert set(starts) == free
    assert len(set(starts)) > 1


def test_starts_on_a_layout_with_shelves_avoid_shelves():
    env = WarehouseEnv(layout="shelves-6x6")
    starts = {env.reset(seed=seed)[0] for seed in range(500)}
    assert starts == set(env.free_states)
    shelves = {r * 6 + c for r, c in env.layout.shelves}
    assert not starts & shelves
    assert len(starts) == 36 - 1 - 2 - 6


def test_starts_without_seed_vary():
    env = WarehouseEnv()
    env.reset(seed=0)
    assert len({env.reset()[0] for _ in range(100)}) > 5


def test_given_rng_drives_starts():
    a = WarehouseEnv(rng=np.random.default_rng(7))
    b = WarehouseEnv(rng=np.random.default_rng(7))
    c = WarehouseEnv(rng=np.random.default_rng(8))
    sa = [a.reset()[0] for _ in range(30)]
    sb = [b.reset()[0] for _ in range(30)]
    sc = [c.reset()[0] for _ in range(30)]
    assert sa == sb
    assert sa != sc


def test_fixed_layout_start():
    env = WarehouseEnv(layout="aisle-5x8")
    assert {env.reset(seed=seed)[0] for seed in range(20)} == {2 * 8 + 0}


@pytest.mark.parametrize("layout", [None, "aisle-5x8"])
@pytest.mark.parametrize("start, state", [((0, 0), 0), ((0, 3), 3), ([0, 1], 1)])
def test_options_start_overrides(layout, start, state):
    env = WarehouseEnv(layout=layout)
    assert env.reset(seed=1, options={"start": start})[0] == state
    # only for that episode: the next reset goes back to the layout's rule
    if layout == "aisle-5x8":
        assert env.reset()[0] == 16


def test_options_start_as_state_index():
    env = WarehouseEnv()
    assert env.reset(options={"start": 13})[0] == 13
    assert env.reset(options={"start": np.int64(4)})[0] == 4


@pytest.mark.parametrize("start", [(1, 2), (3, 2), (2, 2), 6, 10])
def test_options_start_on_terminal_raises(start):
    env = WarehouseEnv()
    with pytest.raises(LayoutError, match="free cell"):
        env.reset(options={"start": start})


def test_options_start_on_shelf_raises():
    env = WarehouseEnv(layout=SHELF_LAYOUT)
    with pytest.raises(LayoutError):
        env.reset(options={"start": (1, 1)})


@pytest.mark.parametrize("start", [(4, 0), (-1, 0), (0, 4), (1, -1), (0, 5), 16, -1], ids=str)
def test_options_start_outside_the_grid_raises(start):
    # (0,4) is not a cell of a 4x4 grid; it must not be taken for state 0*4+4 == (1,0).
    env = WarehouseEnv()
    with pytest.raises(LayoutError):
        env.reset(options={"start": start})


def test_uniform_stub_zero_gives_first_free_state():
    calls = []

    def zero():
        calls.append(1)
        return 0.0

    for layout, first in [(None, 0), (SHELF_LAYOUT, 0), (Layout(goal=(0, 0), hazards=((0, 1),)), 2)]:
        env = WarehouseEnv(layout=layout)
        env.uniform = zero
        calls.clear()
        assert [env.reset(seed=s)[0] for s in range(5)] == [first] * 5
        assert len(calls) == 5  # one number per reset, from the stub


def test_uniform_stub_near_one_gives_last_free_state():
    env = WarehouseEnv()
    env.uniform = lambda: 0.999999
    assert env.reset()[0] == 15  # (3,3) is the last free cell in row-major order


def test_uniform_not_used_with_fixed_start():
    env = WarehouseEnv(layout="aisle-5x8")

    def boom():
        raise AssertionError("uniform called for a fixed start")

    env.uniform = boom
    assert env.reset()[0] == 16


# --- pictures -----------------------------------------------------------------------------------


def test_render_ansi_default():
    env = WarehouseEnv(render_mode="ansi")
    env.reset(options={"start": (0, 0)})
    assert env.render() == "R . . .\n. . H .\n. . G .\n. . H .\n"


def test_render_ansi_after_a_step():
    env = WarehouseEnv(render_mode="ansi")
    env.reset(options={"start": (3, 0)})
    env.step(RIGHT)
    # the last action on top, then the robot at (3,1)
    assert env.render() == "  (Right)\n. . . .\n. . H .\n. . G .\n. R H .\n"


def test_render_ansi_shelves_and_hidden_start():
    env = WarehouseEnv(render_mode="ansi", layout="aisle-5x8")
    env.reset(options={"start": (0, 0)})
    lines = env.render().splitlines()
    assert lines == [
        "R . . . . . . .",
        ". X X X X X X .",
        ". . . H . . . G",  # the start S is drawn as floor
        ". X X X X X X .",
        ". . . . . . . .",
    ]


def test_render_none_without_mode():
    env = WarehouseEnv()
    env.reset(seed=0)
    assert env.render() is None


def centre(frame, cell, size):
    r, c = cell
    return tuple(int(v) for v in frame[r * size + size // 2, c * size + size // 2])


@pytest.mark.parametrize("size", [20, 100])
def test_render_rgb_array(size):
    env = WarehouseEnv(render_mode="rgb_array", cell_size=size)
    env.reset(options={"start": (0, 1)})
    frame = env.render()
    assert frame.shape == (4 * size, 4 * size, 3)
    assert frame.dtype == np.uint8
    assert centre(frame, (0, 1), size) == BLUE
    assert centre(frame, (2, 2), size) == GREEN
    assert centre(frame, (1, 2), size) == BLACK
    assert centre(frame, (3, 2), size) == BLACK
    # floor: a pixel near the top-left corner of the cell, inside, past the grid line
    near = size // 10
    for r, c in [(0, 0), (3, 3), (2, 0), (0, 1)]:
        assert tuple(int(v) for v in frame[r * size + near, c * size + near]) == WHITE
    # a floor cell without the robot is white in the centre too
    assert centre(frame, (3, 3), size) == WHITE


def test_render_rgb_array_follows_the_robot():
    env = WarehouseEnv(render_mode="rgb_array", cell_size=20)
    env.reset(options={"start": (0, 0)})
    env.step(DOWN)
    frame = env.render()
    assert centre(frame, (1, 0), 20) == BLUE
    assert centre(frame, (0, 0), 20) == WHITE


def test_rgb_array_non_square_with_shelves():
    env = WarehouseEnv(render_mode="rgb_array", layout="aisle-5x8", cell_size=12)
    env.reset()
    frame = env.render()
    assert frame.shape == (5 * 12, 8 * 12, 3)
    assert centre(frame, (2, 0), 12) == BLUE
    assert centre(frame, (2, 7), 12) == GREEN
    assert centre(frame, (2, 3), 12) == BLACK
    assert centre(frame, (1, 1), 12) == BROWN


def colour_mask(frame, colour):
    return np.all(frame == np.array(colour, dtype=np.uint8), axis=-1)


@pytest.mark.parametrize("explored, colour, other", [(False, ORANGE, MAGENTA), (True, MAGENTA, ORANGE)])
@pytest.mark.parametrize(
    "action, side",
    [(RIGHT, "right"), (LEFT, "left"), (UP, "up"), (DOWN, "down")],
)
def test_arrow_points_along_the_action(explored, colour, other, action, side):
    size = 100
    robot = (1, 1)
    frame = draw_frame(Layout(), robot, cell_size=size, action=action, explored=explored)
    mask = colour_mask(frame, colour)
    assert mask.any()
    assert not colour_mask(frame, other).any()
    ys, xs = np.nonzero(mask)
    cy = robot[0] * size + (size - 1) / 2
    cx = robot[1] * size + (size - 1) / 2
    # all arrow pixels are in the robot's cell or the next one along the action, beyond the robot
    dr, dc = {RIGHT: (0, 1), LEFT: (0, -1), UP: (-1, 0), DOWN: (1, 0)}[action]
    rows = sorted((robot[0], robot[0] + dr))
    cols = sorted((robot[1], robot[1] + dc))
    assert ys.min() >= rows[0] * size and ys.max() < (rows[1] + 1) * size
    assert xs.min() >= cols[0] * size and xs.max() < (cols[1] + 1) * size
    reach = np.maximum(np.abs(ys - cy), np.abs(xs - cx))
    assert reach.min() >= 0.3 * size - 1  # it starts at the robot's edge, so both stay visible
    assert reach.max() > 0.5 * size  # and reaches into the next cell
    # and on the side the action points to, none on the opposite side
    if side == "right":
        assert (xs > cx).all()
    elif side == "left":
        assert (xs < cx).all()
    elif side == "up":
        assert (ys < cy).all()
    else:
        assert (ys > cy).all()


def test_no_arrow_without_action():
    frame = draw_frame(Layout(), (0, 0), cell_size=50)
    assert not colour_mask(frame, ORANGE).any()
    assert not colour_mask(frame, MAGENTA).any()


def test_draw_frame_without_robot_has_no_blue():
    frame = draw_frame(Layout(), None, cell_size=20)
    assert not colour_mask(frame, BLUE).any()
    assert colour_mask(frame, GREEN).any()


# --- impossible input is refused ------------------------------------------------------------------


@pytest.mark.parametrize("action", [4, -1, 1.0, "UP", None, np.int64(7), np.array([1])])
def test_step_refuses_an_action_outside_the_action_space(action):
    env = WarehouseEnv()
    env.reset(options={"start": (1, 1)})  # state 5, beside the hazard (1, 2)
    with pytest.raises(ValueError, match="not in the action space Discrete\\(4\\): 0 UP, 1 DOWN, 2 LEFT or 3 RIGHT"):
        env.step(action)
    assert (env.s, env.t, env.lastaction) == (5, 0, None)


@pytest.mark.parametrize("action", [RIGHT, np.int64(RIGHT), np.array(RIGHT)])
def test_step_accepts_what_the_action_space_contains(action):
    env = WarehouseEnv()
    env.reset(options={"start": (1, 1)})
    assert env.step(action)[:3] == (6, -10.0, True)


@pytest.mark.parametrize("call", [
    lambda env: env.transition(16, 0),
    lambda env: env.transition(-1, 0),
    lambda env: env.transition(0, 4),
    lambda env: env.set_state(16),
    lambda env: env.set_state(-1),
])
def test_model_access_refuses_states_and_actions_outside_the_spaces(call):
    with pytest.raises(ValueError, match="is not in the (observation|action) space"):
        call(WarehouseEnv())
