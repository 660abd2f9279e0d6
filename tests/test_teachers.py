"""Teacher specs (parse_teacher) and the simulated teachers' decisions.

The behaviour tests judge hand-built proposals against value iteration on the reference study's
4x4 warehouse (goal (2,2) = state 10, hazards (1,2) = 6 and (3,2) = 14, gamma 0.89). Q* there,
computed by hand: a move into the goal is worth 10, one step further away 0.89 * 10 = 8.9, then
7.921, 7.0497, 6.2742; a move into a hazard is worth -10. Hence the spreads
max Q*(s,.) - min Q*(s,.) used below:

* state 0  (0,0): 7.0497 - 6.2742 = 0.7755
* state 1  (0,1): 7.921  - 6.2742 = 1.6468   (same for states 3 and 4)
* state 8  (2,0): 8.9    - 7.0497 = 1.8503
* state 9  (2,1): 10     - 7.921  = 2.079    (same for state 11)
* state 5  (1,1): 8.9    - (-10)  = 18.9     (RIGHT runs into the hazard (1,2); DOWN is optimal)
* terminal states 6, 10, 14: 0
"""

from __future__ import annotations

import numpy as np
import pytest

from tui_irl.base.errors import UserError
from tui_irl.core.env import DOWN, LEFT, RIGHT, UP
from tui_irl.core.gym_env import WarehouseEnv
from tui_irl.core.planning import value_iteration
from tui_irl.session.loop import Proposal
from tui_irl.session.teachers import (
    ACCEPT,
    REJECT,
    TeacherSpec,
    TeacherSpecError,
    make_teacher,
    parse_teacher,
)

H = 1.5  # the reward size h the behaviour tests give their teachers


@pytest.fixture(scope="module")
def plan():
    return value_iteration(WarehouseEnv(), 0.89)


def proposal(state: int, action: int, step: int = 0) -> Proposal:
    return Proposal(step=step, episode=0, t=0, state=state, action=action, explored=False,
                    epsilon=0.0, q=[0.0, 0.0, 0.0, 0.0])


def teacher(spec: str, plan, seed: int = 0):
    return make_teacher(spec, plan, np.random.default_rng(seed), H)


def all_pairs(n: int):
    """n proposals cycling through every (non-terminal and terminal) state and action."""
    return [proposal((i // 4) % 16, i % 4, step=i) for i in range(n)]


# --- parsing ---------------------------------------------------------------------------------

VALID = [
    ("none", TeacherSpec("none")),
    ("oracle", TeacherSpec("oracle")),
    ("noisy:0.2", TeacherSpec("noisy", 0.2)),
    ("probabilistic:0.5", TeacherSpec("probabilistic", 0.5)),
    ("early:100", TeacherSpec("early", 100.0)),
    ("importance:2.5", TeacherSpec("importance", 2.5)),
    ("mistake:1", TeacherSpec("mistake", 1.0)),
    ("oracle@50", TeacherSpec("oracle", None, 50)),
    ("noisy:0.2@500", TeacherSpec("noisy", 0.2, 500)),
    ("probabilistic:0.5@10", TeacherSpec("probabilistic", 0.5, 10)),
    ("early:100@20", TeacherSpec("early", 100.0, 20)),
    ("importance:2.5@7", TeacherSpec("importance", 2.5, 7)),
    ("mistake:1@0", TeacherSpec("mistake", 1.0, 0)),
]


@pytest.mark.parametrize("text, expected", VALID, ids=[v[0] for v in VALID])
def test_parse_valid_specs(text, expected):
    assert parse_teacher(text) == expected


@pytest.mark.parametrize("text", [v[0] for v in VALID])
def test_str_round_trip(text):
    spec = parse_teacher(text)
    assert str(spec) == text
    assert parse_teacher(str(spec)) == spec


INVALID = [
    ("bogus", "unknown teacher"),
    ("Oracle", "unknown teacher"),
    ("noisy", "needs a probability"),
    ("probabilistic", "needs a probability"),
    ("early", "needs a count"),
    ("importance", "needs a threshold"),
    ("mistake", "needs a threshold"),
    ("none:0.5", "takes no parameter"),
    ("oracle:1", "takes no parameter"),
    ("noisy:abc", "must be a number"),
    ("noisy:1.5", "probability must be in [0, 1]"),
    ("probabilistic:1.5", "probability must be in [0, 1]"),
    ("probabilistic:-0.1", "probability must be in [0, 1]"),
    ("early:-1", "count must be a whole number"),
    ("early:2.5", "count must be a whole number"),
    # An infinite or NaN count is no whole number either; it must be reported like -1 or 2.5.
    ("early:inf", "count must be a whole number"),
    ("early:nan", "count must be a whole number"),
    ("importance:-1", "threshold must be"),
    ("mistake:inf", "threshold must be"),
    ("oracle@-3", "budget must be a whole number"),
    ("oracle@x", "budget must be a whole number"),
    ("noisy:0.2@2.5", "budget must be a whole number"),
    ("none@5", "takes no budget"),
]


@pytest.mark.parametrize("text, words", INVALID, ids=[v[0] for v in INVALID])
def test_parse_invalid_specs(text, words):
    with pytest.raises(TeacherSpecError) as info:
        parse_teacher(text)
    assert words in str(info.value)
    assert isinstance(info.value, UserError)  # front ends report it as one line


def test_unknown_teacher_message_lists_the_accepted_forms():
    with pytest.raises(TeacherSpecError) as info:
        parse_teacher("bogus")
    msg = str(info.value)
    assert "'bogus'" in msg
    for form in ("none", "oracle", "noisy:P", "probabilistic:P", "early:N", "importance:T",
                 "mistake:T", "@BUDGET"):
        assert form in msg


def test_non_string_spec_is_rejected():
    with pytest.raises(TeacherSpecError):
        parse_teacher(3)


def test_teacher_needing_a_plan_without_one_raises():
    with pytest.raises(ValueError):
        make_teacher("oracle", None, np.random.default_rng(0), 1.0)


# --- behaviour -------------------------------------------------------------------------------

def test_plan_matches_the_hand_computed_values(plan):
    # Guards the numbers the docstring derives and the tests below rely on.
    assert plan.spread(0) == pytest.approx(0.7755, abs=1e-4)
    assert plan.spread(1) == pytest.approx(1.6468, abs=1e-4)
    assert plan.spread(8) == pytest.approx(1.8503, abs=1e-4)
    assert plan.spread(9) == pytest.approx(2.079, abs=1e-4)
    assert plan.spread(5) == pytest.approx(18.9, abs=1e-9)
    assert plan.optimal_actions(5) == (DOWN,)
    assert plan.optimal_actions(9) == (RIGHT,)


@pytest.mark.parametrize("state, action", [(9, RIGHT), (5, DOWN), (0, DOWN), (0, RIGHT), (13, UP)])
def test_oracle_accepts_optimal_actions(plan, state, action):
    assert teacher("oracle", plan).decide(proposal(state, action)) == (ACCEPT, H, True)


@pytest.mark.parametrize("state, action", [(9, LEFT), (5, RIGHT), (5, UP), (0, UP), (13, RIGHT)])
def test_oracle_rejects_non_optimal_actions(plan, state, action):
    assert teacher("oracle", plan).decide(proposal(state, action)) == (REJECT, -H, True)


def test_oracle_follows_the_plan_on_every_pair(plan):
    t = teacher("oracle", plan)
    for p in all_pairs(64):
        expected = (ACCEPT, H, True) if plan.optimal[p.state, p.action] else (REJECT, -H, True)
        assert t.decide(p) == expected


def test_noisy_flips_about_its_probability(plan):
    # 4000 decisions at P = 0.25: 1000 flips expected, sd sqrt(4000 * .25 * .75) = 27.4;
    # 0.21..0.29 is +-160 flips, almost 6 sd, so the fixed seed cannot be a near miss.
    t = teacher("noisy:0.25", plan, seed=12)
    flips = 0
    for p in all_pairs(4000):
        decision, reward, advised = t.decide(p)
        assert advised is True  # noisy always speaks
        assert reward == (H if decision == ACCEPT else -H)
        flips += (decision == ACCEPT) != bool(plan.optimal[p.state, p.action])
    assert 0.21 <= flips / 4000 <= 0.29


def test_noisy_zero_is_the_oracle_and_one_is_its_opposite(plan):
    never, always = teacher("noisy:0", plan), teacher("noisy:1", plan)
    for p in all_pairs(64):
        right = bool(plan.optimal[p.state, p.action])
        assert (never.decide(p)[0] == ACCEPT) == right
        assert (always.decide(p)[0] == ACCEPT) == (not right)


def test_probabilistic_gives_feedback_about_its_probability(plan):
    # 4000 decisions at P = 0.4: 1600 advised expected, sd 31; 0.36..0.44 is +-160 (5 sd).
    t = teacher("probabilistic:0.4", plan, seed=5)
    advised_count = 0
    for p in all_pairs(4000):
        decision, reward, advised = t.decide(p)
        if advised:
            advised_count += 1
            right = bool(plan.optimal[p.state, p.action])
            assert (decision, reward) == ((ACCEPT, H) if right else (REJECT, -H))
        else:
            assert (decision, reward) == (ACCEPT, 0.0)
    assert 0.36 <= advised_count / 4000 <= 0.44
    assert t.used == advised_count


def test_early_advises_exactly_the_first_n_steps(plan):
    t = teacher("early:5", plan)
    for step in range(12):
        p = proposal(5, RIGHT, step=step)  # non-optimal: the oracle would reject
        if step < 5:
            assert t.decide(p) == (REJECT, -H, True), step
        else:
            assert t.decide(p) == (ACCEPT, 0.0, False), step
    assert t.used == 5


def test_early_judges_by_the_proposal_step_not_by_calls(plan):
    t = teacher("early:5", plan)
    assert t.decide(proposal(9, RIGHT, step=7)) == (ACCEPT, 0.0, False)
    assert t.decide(proposal(9, RIGHT, step=4)) == (ACCEPT, H, True)


# T = 1.7 lies between the spreads 1.6468 (states 1, 3, 4) and 1.8503 (state 8);
# T = 2.0 between 1.8503 and 2.079 (states 9, 11).
@pytest.mark.parametrize("threshold, advised_states, silent_states", [
    (1.7, [8, 9, 11, 5, 2], [0, 1, 3, 4, 12]),
    (2.0, [9, 11, 5, 2], [0, 1, 3, 4, 8, 12]),
])
def test_importance_advises_where_the_spread_exceeds_the_threshold(plan, threshold, advised_states,
                                                                   silent_states):
    t = teacher(f"importance:{threshold}", plan)
    for s in advised_states:
        assert plan.spread(s) > threshold
        for a in range(4):
            right = bool(plan.optimal[s, a])
            assert t.decide(proposal(s, a)) == ((ACCEPT, H, True) if right else (REJECT, -H, True))
    for s in silent_states:
        assert plan.spread(s) < threshold
        for a in range(4):
            assert t.decide(proposal(s, a)) == (ACCEPT, 0.0, False)


def test_importance_on_every_pair(plan):
    t = teacher("importance:1.7", plan)
    for p in all_pairs(64):
        assert t.decide(p)[2] == (plan.spread(p.state) > 1.7)


@pytest.mark.parametrize("threshold", [1.0, 1.7, 2.0])
def test_mistake_only_rejects_non_optimal_actions_in_important_states(plan, threshold):
    t = teacher(f"mistake:{threshold}", plan)
    rejections = 0
    for p in all_pairs(64):
        decision, reward, advised = t.decide(p)
        should_reject = plan.spread(p.state) > threshold and not plan.optimal[p.state, p.action]
        if should_reject:
            assert (decision, reward, advised) == (REJECT, -H, True), p
            rejections += 1
        else:
            assert (decision, reward, advised) == (ACCEPT, 0.0, False), p  # never a spoken accept
    assert rejections > 0 and t.used == rejections


def test_mistake_threshold_1_by_hand(plan):
    t = teacher("mistake:1", plan)
    assert t.decide(proposal(1, UP)) == (REJECT, -H, True)       # spread 1.6468 > 1, UP not optimal
    assert t.decide(proposal(1, DOWN)) == (ACCEPT, 0.0, False)   # optimal: silent, not +h
    assert t.decide(proposal(0, UP)) == (ACCEPT, 0.0, False)     # spread 0.7755 <= 1: silent


BUDGETED = ["oracle@3", "noisy:0.5@3", "probabilistic:1@3", "early:100@3", "importance:1@3",
            "mistake:1@3"]


@pytest.mark.parametrize("spec", BUDGETED)
def test_budget_caps_the_advice(plan, spec):
    # State 5, UP: non-optimal with spread 18.9, so each of these teachers speaks every time.
    t = teacher(spec, plan, seed=1)
    assert t.remaining == 3
    results = [t.decide(proposal(5, UP, step=i)) for i in range(10)]
    assert [r[2] for r in results] == [True] * 3 + [False] * 7
    assert results[3:] == [(ACCEPT, 0.0, False)] * 7
    assert t.used == 3 and t.remaining == 0


def test_zero_budget_is_always_silent(plan):
    t = teacher("oracle@0", plan)
    assert [t.decide(proposal(5, UP)) for _ in range(3)] == [(ACCEPT, 0.0, False)] * 3


def test_no_budget_means_unlimited(plan):
    t = teacher("oracle", plan)
    assert t.remaining is None
    assert all(t.decide(proposal(5, UP))[2] for _ in range(50))


def test_get_state_and_set_state_restore_the_budget_used(plan):
    t = teacher("oracle@3", plan)
    t.decide(proposal(5, UP))
    t.decide(proposal(5, UP))
    saved = t.get_state()
    assert t.remaining == 1
    assert t.decide(proposal(5, UP))[2] is True
    assert t.decide(proposal(5, UP))[2] is False  # spent
    t.set_state(saved)
    assert t.remaining == 1
    assert t.decide(proposal(5, UP)) == (REJECT, -H, True)
    assert t.decide(proposal(5, UP)) == (ACCEPT, 0.0, False)


def test_none_teacher_is_silent_and_needs_no_plan():
    t = make_teacher("none", None, np.random.default_rng(0), H)
    assert t.who == "teacher:none"
    for p in all_pairs(64):
        assert t.decide(p) == (ACCEPT, 0.0, False)
