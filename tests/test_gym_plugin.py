"""Gymnasium finds the warehouse by itself; episode limits and the start cell the Gymnasium way."""

from __future__ import annotations

import json
import os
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


def test_gym_make_in_a_fresh_interpreter_that_never_imports_tui_irl():
    code = (
        "import json, sys\n"
        "before = sorted(m for m in sys.modules if m.startswith('tui_irl') and m != 'tui_irl.gym_plugin' and m != 'tui_irl')\n"
        "import gymnasium as gym\n"
        "on_import = sorted(m for m in sys.modules if m.startswith('tui_irl'))\n"
        "heavy = [m for m in ('textual', 'rich', 'plotext', 'pygame') if m in sys.modules]\n"
        "env = gym.make('tui_irl/Warehouse-v0', start=(0, 0))\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(json.dumps({'before': before, 'on_import': on_import, 'heavy': heavy, 'obs': int(obs),\n"
        "                  'limit': env.spec.max_episode_steps, 'cls': type(env.unwrapped).__name__}))\n"
    )
    out = _run(code)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got["before"] == []
    # importing gymnasium loads only the stdlib-only hook, nothing of the core or the UI
    assert set(got["on_import"]) <= {"tui_irl", "tui_irl.gym_plugin"}
    assert got["heavy"] == []
    assert (got["cls"], got["obs"], got["limit"]) == ("WarehouseEnv", 0, 120)


def test_a_broken_hook_never_breaks_import_gymnasium():
    # the registration fails (the registry refuses it): gymnasium still imports and works
    code = (
        "import tui_irl.gym_plugin as p\n"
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


def test_the_start_up_hook_is_silent_when_tui_irl_cannot_load_it(tmp_path):
    # another, older tui_irl first on the path (no gym_plugin): Python starts without a word
    (tmp_path / "tui_irl").mkdir()
    (tmp_path / "tui_irl" / "__init__.py").write_text("")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", "import gymnasium; print('ok')"], capture_output=True, text=True,
                         env=env, timeout=60, cwd="/")
    assert (out.returncode, out.stdout.strip(), out.stderr) == (0, "ok", "")
