"""Gymnasium finds the warehouse by itself; episode limits and the start cell the Gymnasium way."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium as gym
import pytest
from gymnasium.wrappers import TimeLimit

from tui_irl.core import ENV_ID, WarehouseEnv
from tui_irl.core.layout import LayoutError

UP = 0  # into the border from the top row: the robot stays, the episode never terminates


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd="/")


@pytest.mark.parametrize("form", [
    "import tui_irl\nimport gymnasium as gym\nenv = gym.make('tui_irl/Warehouse-v0', start=(0, 0))",
    "import gymnasium as gym\nimport tui_irl\nenv = gym.make('tui_irl/Warehouse-v0', start=(0, 0))",
    "import gymnasium as gym\nimport tui_irl\ngym.register_envs(tui_irl)\nenv = gym.make('tui_irl/Warehouse-v0', start=(0, 0))",
    "import gymnasium as gym\nenv = gym.make('tui_irl:tui_irl/Warehouse-v0', start=(0, 0))",
], ids=["import-first", "gymnasium-first", "register_envs", "module-prefix"])
def test_the_three_documented_forms_make_the_env_in_a_fresh_interpreter(form):
    code = form + (
        "\nimport json, sys\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(json.dumps({'obs': int(obs), 'limit': env.spec.max_episode_steps, 'cls': type(env.unwrapped).__name__}))\n"
    )
    out = _run(code)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == {"obs": 0, "limit": 120, "cls": "WarehouseEnv"}


def test_without_import_tui_irl_gymnasium_does_not_know_the_env():
    # no start-up hook: a plain interpreter that never imports tui_irl has no tui_irl namespace
    out = _run("import gymnasium as gym\ntry:\n    gym.make('tui_irl/Warehouse-v0')\nexcept gym.error.Error as e:\n"
               "    print(type(e).__name__)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "NamespaceNotFound"


def test_import_tui_irl_loads_neither_gymnasium_nor_a_ui_library():
    out = _run("import sys, json\nimport tui_irl\n"
               "print(json.dumps(sorted(m for m in ('gymnasium', 'numpy', 'textual', 'rich', 'plotext', 'pygame') "
               "if m in sys.modules)))")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == []


def test_a_broken_hook_never_breaks_import_gymnasium():
    # the registration fails (the registry refuses it): gymnasium still imports and works
    code = (
        "import tui_irl.core.registration as p\n"
        "p.ENV_ID = 'not a valid id!!'\n"
        "p.uninstall(); p.install()\n"
        "import sys; [sys.modules.pop(m) for m in list(sys.modules) if m.startswith('gymnasium')]\n"
        "import gymnasium as gym\n"
        "print(gym.make('CartPole-v1').spec.id)\n"
    )
    out = _run(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "CartPole-v1"


def test_registered_with_the_studys_limit():
    assert gym.spec(ENV_ID).max_episode_steps == 120


def _steps_until_end(env) -> tuple[int, bool, bool]:
    env.reset(seed=0, options={"start": (0, 0)})
    n = 0
    while True:
        n += 1
        _, _, terminated, truncated, _ = env.step(UP)
        if terminated or truncated:
            return n, terminated, truncated


@pytest.mark.parametrize("limit", [5, 120, 300])
def test_gym_make_max_episode_steps_sets_the_episode_length(limit):
    env = gym.make(ENV_ID, max_episode_steps=limit)
    assert _steps_until_end(env) == (limit, False, True)


def test_gym_make_default_episodes_are_truncated_at_120():
    assert _steps_until_end(gym.make(ENV_ID)) == (120, False, True)


@pytest.mark.parametrize("limit", [7, 300])
def test_time_limit_wrapper_on_the_bare_env(limit):
    env = TimeLimit(WarehouseEnv(), max_episode_steps=limit)
    assert _steps_until_end(env) == (limit, False, True)
    assert _steps_until_end(env) == (limit, False, True)  # and again after a reset


def test_the_bare_env_has_no_cut_of_its_own():
    env = WarehouseEnv()
    env.reset(options={"start": (0, 0)})
    flags = {env.step(UP)[2:4] for _ in range(1000)}
    assert flags == {(False, False)}


def test_the_session_loop_keeps_its_own_max_steps():
    from tui_irl.session.config import SessionConfig
    from tui_irl.session.loop import Session

    sess = Session(SessionConfig(max_steps=9, episodes=30, seed=1, epsilon=1.0))
    lengths, t = [], 0
    while not sess.finished:
        step = sess.teacher_step()
        t += 1
        if step.terminated or step.truncated:
            lengths.append((t, step.truncated))
            t = 0
    assert max(n for n, _ in lengths) == 9
    assert {n for n, truncated in lengths if truncated} == {9}


def test_start_keyword_to_gym_make():
    env = gym.make(ENV_ID, start=(3, 3))
    for seed in range(5):
        assert env.reset(seed=seed)[0] == 15
    # reset options still override it for one episode
    assert env.reset(options={"start": (0, 1)})[0] == 1
    assert env.reset()[0] == 15


@pytest.mark.parametrize("bad", [(2, 2), (1, 2), (9, 9), (0,), "a1", (0.5, 1), (True, 0)])
def test_bad_start_keyword(bad):
    with pytest.raises(LayoutError):
        gym.make(ENV_ID, start=bad)
