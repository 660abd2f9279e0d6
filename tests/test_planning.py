"""Value iteration: V*, Q* and the optimal actions, checked against values worked out by hand."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from tui_irl.core.env import DOWN, LEFT, RIGHT, UP
from tui_irl.core.gym_env import WarehouseEnv
from tui_irl.core.layout import Layout
from tui_irl.core.planning import model_arrays, value_iteration

GAMMA = 0.89

# Fewest moves from each cell of the default 4x4 layout (goal (2,2), hazards (1,2), (3,2)) to the
# goal without entering a hazard; None for the terminal cells. Counted by hand on the grid:
# (2,1) and (2,3) touch the goal; (1,1), (3,1), (2,0), (1,3), (3,3) touch those; and so on.
# (0,2) sits above a hazard, so it must go round: (0,2)->(0,1)->(1,1)->(2,1)->G, four moves.
MOVES = [
    [4, 3, 4, 3],
    [3, 2, None, 2],
    [2, 1, None, 1],
    [3, 2, None, 2],
]


def cell_index(r, c):
    return r * 4 + c


@pytest.fixture(scope="module")
def plan():
    return value_iteration(WarehouseEnv(), GAMMA)


@pytest.mark.parametrize("r", range(4))
@pytest.mark.parametrize("c", range(4))
def test_v_star_of_default_layout(plan, r, c):
    # With n moves to go, reward +10 arrives on the n-th move: V* = gamma**(n-1) * 10.
    n = MOVES[r][c]
    expected = 0.0 if n is None else GAMMA ** (n - 1) * 10
    assert plan.v[cell_index(r, c)] == pytest.approx(expected, abs=1e-9)


def test_v_star_named_values(plan):
    assert plan.v[cell_index(2, 1)] == pytest.approx(10.0)  # next to the goal
    assert plan.v[cell_index(2, 3)] == pytest.approx(10.0)
    assert plan.v[cell_index(1, 1)] == pytest.approx(8.9)  # two moves: 0.89 * 10
    assert plan.v[cell_index(3, 3)] == pytest.approx(8.9)
    assert plan.v[cell_index(0, 1)] == pytest.approx(7.921)  # three moves: 0.89**2 * 10
    assert plan.v[cell_index(0, 0)] == pytest.approx(7.04969)  # four moves: 0.89**3 * 10


def test_terminal_cells_have_zero_value(plan):
    for cell in [(2, 2), (1, 2), (3, 2)]:
        s = cell_index(*cell)
        assert plan.v[s] == 0.0
        assert plan.q[s].tolist() == [0.0, 0.0, 0.0, 0.0]
        assert plan.optimal_actions(s) == (UP, DOWN, LEFT, RIGHT)  # nothing to choose
        assert plan.spread(s) == 0.0


@pytest.mark.parametrize(
    "cell, actions",
    [
        # (2,1): RIGHT enters the goal (10); UP/DOWN/LEFT lead to two-move cells (7.921).
        ((2, 1), (RIGHT,)),
        ((2, 3), (LEFT,)),
        # (0,0): DOWN to (1,0) and RIGHT to (0,1) are both three moves from the goal;
        # UP and LEFT hit the border and stay on a four-move cell.
        ((0, 0), (DOWN, RIGHT)),
        # (0,2): DOWN is the hazard (1,2); LEFT (0,1) and RIGHT (0,3) are both three moves away.
        ((0, 2), (LEFT, RIGHT)),
        # (1,1): RIGHT is the hazard; DOWN reaches (2,1), one move from the goal.
        ((1, 1), (DOWN,)),
        ((1, 3), (DOWN,)),
        ((3, 1), (UP,)),
        ((3, 3), (UP,)),
        # (1,0): DOWN (2,0) and RIGHT (1,1) are both two moves away.
        ((1, 0), (DOWN, RIGHT)),
        ((3, 0), (UP, RIGHT)),
        ((2, 0), (RIGHT,)),
        ((0, 1), (DOWN,)),
        ((0, 3), (DOWN,)),
    ],
)
def test_optimal_actions_by_hand(plan, cell, actions):
    s = cell_index(*cell)
    assert plan.optimal_actions(s) == actions
    assert plan.optimal[s].tolist() == [a in actions for a in range(4)]


def test_q_star_entries(plan):
    s = cell_index(2, 1)
    # UP to (1,1): 0 + 0.89 * 8.9 = 7.921; RIGHT: +10 and the episode ends.
    assert plan.q[s, UP] == pytest.approx(7.921)
    assert plan.q[s, RIGHT] == pytest.approx(10.0)
    s = cell_index(1, 1)
    assert plan.q[s, RIGHT] == pytest.approx(-10.0)  # the hazard, no future
    # (0,0) UP bumps the border: 0.89 * V*(0,0) = 0.89 * 7.04969
    assert plan.q[cell_index(0, 0), UP] == pytest.approx(0.89 * 7.04969)


@pytest.mark.parametrize(
    "cell, spread",
    [
        ((2, 1), 10.0 - 7.921),  # best RIGHT 10, worst any other move 0.89 * 8.9
        ((1, 1), 10.0 * 0.89 + 10.0),  # best DOWN 0.89*10, worst RIGHT -10
        ((0, 2), 0.89**3 * 10 + 10.0),  # best LEFT/RIGHT 0.89**3*10, worst DOWN -10
        ((0, 0), 0.89**3 * 10 - 0.89**4 * 10),  # best DOWN/RIGHT, worst UP/LEFT (stay)
    ],
)
def test_spread(plan, cell, spread):
    assert plan.spread(cell_index(*cell)) == pytest.approx(spread)


def test_plan_metadata(plan):
    assert plan.gamma == GAMMA
    assert plan.q.shape == (16, 4)
    assert plan.v.shape == (16,)
    assert plan.optimal.shape == (16, 4) and plan.optimal.dtype == bool
    assert 1 <= plan.iterations < 100
    np.testing.assert_array_equal(plan.v, plan.q.max(axis=1))


def test_value_iteration_accepts_a_wrapped_env():
    wrapped = gym.make("tui_irl/Warehouse-v0")
    direct = value_iteration(WarehouseEnv(), GAMMA)
    np.testing.assert_allclose(value_iteration(wrapped, GAMMA).q, direct.q)


def test_shelves_make_detours():
    # 3x3, goal (0,2), shelf (1,1), hazard (2,2). From (2,1): UP is blocked by the shelf, RIGHT is
    # the hazard, so LEFT (2,0) -> (1,0) -> (0,0) -> (0,1) -> goal: five moves.
    env = WarehouseEnv(layout=Layout(rows=3, cols=3, goal=(0, 2), hazards=((2, 2),), shelves=((1, 1),)))
    plan = value_iteration(env, 0.9)
    s = 2 * 3 + 1
    assert plan.v[s] == pytest.approx(0.9**4 * 10)
    assert plan.optimal_actions(s) == (LEFT,)


def test_model_arrays_of_warehouse():
    env = WarehouseEnv()
    reward, cont = model_arrays(env.P, 16, 4)
    assert reward[cell_index(2, 1), RIGHT] == 10.0
    assert reward[cell_index(1, 1), RIGHT] == -10.0
    assert cont[cell_index(2, 1), RIGHT].sum() == 0.0  # terminated: no continuation
    assert cont[cell_index(0, 0), UP, 0] == 1.0  # bump: stay with probability 1


# --- FrozenLake ---------------------------------------------------------------------------------


def test_frozenlake_slippery():
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
    plan = value_iteration(env, 0.99)
    # The known optimal value of the slippery 4x4 start with gamma 0.99 is about 0.542.
    assert 0.53 <= plan.v[0] <= 0.56
    # holes and the goal are terminal
    for s in (5, 7, 11, 12, 15):
        assert plan.v[s] == 0.0
    # the known optimal first move from the start is LEFT (0): it can never fall into a hole
    assert plan.optimal_actions(0) == (0,)


def test_frozenlake_gamma_zero():
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
    plan = value_iteration(env, 0.0)
    # Only state 14 (row 3, col 2) borders the goal 15 from a frozen cell. A slippery action a
    # moves along a-1, a, a+1 (mod 4, with 0 LEFT 1 DOWN 2 RIGHT 3 UP) with 1/3 each, so DOWN,
    # RIGHT and UP each reach the goal with probability 1/3, LEFT never.
    expected = np.zeros(16)
    expected[14] = 1 / 3
    np.testing.assert_allclose(plan.v, expected, atol=1e-12)
    assert plan.optimal_actions(14) == (1, 2, 3)


def test_warehouse_gamma_zero_is_best_immediate_reward():
    plan = value_iteration(WarehouseEnv(), 0.0)
    # Only (2,1) and (2,3) can collect the +10 in one move; every other free cell can at best
    # make an ordinary move worth 0 (a hazard move is -10), and terminal cells are 0.
    expected = np.zeros(16)
    expected[cell_index(2, 1)] = 10.0
    expected[cell_index(2, 3)] = 10.0
    np.testing.assert_array_equal(plan.v, expected)
    # (1,1): UP, DOWN and LEFT all give 0, RIGHT the hazard's -10
    assert plan.optimal_actions(cell_index(1, 1)) == (UP, DOWN, LEFT)
    assert plan.spread(cell_index(1, 1)) == 10.0
