"""The app's first screen imports only what it draws: no Gymnasium, sweep engine, replay, plotext,
log reader or metrics."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import run_until

NOT_FOR_THE_FIRST_SCREEN = ("gymnasium", "plotext", "textual_plotext", "matplotlib", "pygame",
                            "tui_irl.session.batch", "tui_irl.session.replay", "tui_irl.session.timeline",
                            "tui_irl.analysis.sweep", "tui_irl.analysis.compare", "tui_irl.core.gym_env",
                            "tui_irl.core.training", "tui_irl.session.log", "tui_irl.analysis.metrics")


def _run(code: str) -> str:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[-1]


def test_the_first_screen_needs_none_of_the_heavy_modules(tmp_path):
    code = f"""
import asyncio, json, sys
import tui_irl.cli.main, tui_irl.cli.train  # what `tui-irl train` loads before its app
from tui_irl.session.config import SessionConfig
from tui_irl.app.app import make_app
import tui_irl.app.board
tui_irl.app.board.CHART_SECONDS = 3600  # the charts' first drawing (plotext's import) comes after the screen

async def main():
    app = make_app(SessionConfig(seed=1, teacher="none"), sessions_dir={str(tmp_path)!r})
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        status = str(app.screen.query_one("#status").render_line(0).text)
        loaded = sorted(sys.modules)
        await pilot.press("q")
    print(json.dumps({{"status": status, "loaded": loaded}}))

asyncio.run(main())
"""
    got = json.loads(_run(code))
    assert "step 0" in got["status"]  # the first screen is up, with its proposal
    heavy = [m for m in got["loaded"] if m.split(".")[0] in NOT_FOR_THE_FIRST_SCREEN or m in NOT_FOR_THE_FIRST_SCREEN]
    assert heavy == []


def test_the_gymnasium_environment_is_one_lazy_name_away():
    code = (
        "import sys\n"
        "import tui_irl.core.env as env\n"
        "assert 'gymnasium' not in sys.modules\n"
        "from tui_irl.core import WarehouseEnv\n"
        "import gymnasium\n"
        "import tui_irl.core.gym_env as gym_env\n"
        "assert gym_env.WarehouseEnv is WarehouseEnv and issubclass(WarehouseEnv, gymnasium.Env)\n"
        "assert issubclass(WarehouseEnv, env.Warehouse) and not issubclass(env.Warehouse, gymnasium.Env)\n"
        "print('ok')\n"
    )
    assert _run(code) == "ok"


def test_the_session_layer_loads_its_modules_on_first_use():
    code = (
        "import sys, json\n"
        "import tui_irl.session as s\n"
        "before = sorted(m for m in sys.modules if m.startswith('tui_irl.session.'))\n"
        "s.run_batch, s.verify\n"
        "after = sorted(m for m in sys.modules if m.startswith('tui_irl.session.'))\n"
        "print(json.dumps([before, after]))\n"
    )
    before, after = json.loads(_run(code))
    assert before == []
    assert {"tui_irl.session.batch", "tui_irl.session.replay"} <= set(after)


def test_the_model_and_the_gymnasium_env_draw_the_same_starts():
    from tui_irl.core import Warehouse, WarehouseEnv

    for seed in range(20):
        model, env = Warehouse(layout="shelves-6x6"), WarehouseEnv(layout="shelves-6x6")
        assert [model.reset(seed=seed)[0]] + [model.reset()[0] for _ in range(5)] == \
            [env.reset(seed=seed)[0]] + [env.reset()[0] for _ in range(5)]


async def test_the_first_screen_builds_its_footer_once_with_the_keys_that_apply(tmp_path, monkeypatch):
    from tui_irl.app.app import make_app
    from tui_irl.app.footer import KeysFooter
    from tui_irl.session.config import SessionConfig

    builds, changes = [], []
    recompose, bindings_changed = KeysFooter.recompose, KeysFooter.bindings_changed

    async def counted(self):
        builds.append(self)
        await recompose(self)

    def changed(self, screen):
        changes.append(screen)
        bindings_changed(self, screen)

    monkeypatch.setattr(KeysFooter, "recompose", counted)
    monkeypatch.setattr(KeysFooter, "bindings_changed", changed)
    app = make_app(SessionConfig(seed=1, teacher="none"), sessions_dir=tmp_path)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        footer = app.screen.query_one(KeysFooter)
        shown = " ".join(str(key.render()) for key in footer.children)
        # the bindings changed several times while the screen was laid out (mount, size, the keys
        # that size allows); a burst of changes before a refresh got one rebuild, not one each
        assert len(changes) >= 4 and 1 <= len(builds) <= len(changes) // 2
        assert "accept" in shown and "reject" in shown and "quit" in shown
        await pilot.press("q")


async def test_the_heap_is_frozen_once_the_first_screen_is_up(tmp_path):
    import gc

    from tui_irl.app.app import make_app
    from tui_irl.session.config import SessionConfig

    app = make_app(SessionConfig(seed=1, teacher="none"), sessions_dir=tmp_path)
    assert gc.get_freeze_count() == 0
    gc.disable()  # as the command leaves it for the app's start-up (the test below)
    try:
        async with app.run_test(size=(120, 40)) as pilot:
            await run_until(pilot, lambda: gc.get_freeze_count() > 0)  # out of the full sweeps
            assert gc.isenabled()  # and the collector is on again
            await pilot.press("q")
    finally:
        gc.enable()
    assert gc.get_freeze_count() == 0


@pytest.mark.parametrize(("argv", "off"), [
    (["train"], True), (["replay", "x.jsonl"], True), (["study", "run", "p.toml", "--participant", "p1"], True),
    (["train", "--headless"], False), (["replay", "x.jsonl", "--headless"], False),
    (["study", "run", "p.toml", "--participant", "p1", "--headless"], False), (["sessions"], False),
    (["compare", "x.jsonl"], False), (["sweep"], False),
])
def test_the_collector_is_off_only_while_the_app_starts(argv, off):
    # Only a command that opens the app leaves the collector off (until the app freezes its heap).
    from tui_irl.cli.main import _opens_the_app, _with_default_command
    from tui_irl.cli.parser import build_parser as _parser

    assert _opens_the_app(_parser().parse_args(_with_default_command(argv))) is off


async def test_the_board_is_set_up_once_on_a_training_and_a_replay_screen(tmp_path):
    from tui_irl.app.app import make_app, make_replay_app
    from tui_irl.session import read_log
    from tui_irl.session.config import SessionConfig

    def chart_timers(screen) -> int:
        return sum(1 for t in list(screen._timers) if getattr(t, "_callback", None) == screen._update_charts)

    app = make_app(SessionConfig(seed=1, teacher="none", episodes=1), sessions_dir=tmp_path)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        assert chart_timers(app.main_screen) == 1
        await pilot.press("a", "q")
    log = next(tmp_path.glob("*.jsonl"))
    replay = make_replay_app(read_log(log), sessions_dir=tmp_path)
    async with replay.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        assert chart_timers(replay.main_screen) == 1
        await pilot.press("q")


def _blas_threads(tmp_path, env: dict) -> tuple[str, int]:
    """OPENBLAS_NUM_THREADS and the process's thread count after ``tui-irl sessions`` ran (numpy in)."""
    import os

    code = (
        "import os, sys\n"
        "from tui_irl.cli.main import main\n"
        f"status = main(['sessions', '--sessions-dir', {str(tmp_path)!r}])\n"
        "import numpy\n"
        "print(os.environ.get('OPENBLAS_NUM_THREADS'), len(os.listdir('/proc/self/task')))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={k: v for k, v in {**os.environ, **env}.items() if v is not None})
    assert done.returncode == 0, done.stderr
    value, threads = done.stdout.splitlines()[-1].split()
    return value, int(threads)


def test_the_command_keeps_numpy_to_one_blas_thread(tmp_path):
    # OpenBLAS's workers would spin on the other cores at every start for arrays of 64 numbers.
    assert _blas_threads(tmp_path, {"OPENBLAS_NUM_THREADS": None}) == ("1", 1)


def test_a_blas_thread_count_the_user_chose_is_kept(tmp_path):
    assert _blas_threads(tmp_path, {"OPENBLAS_NUM_THREADS": "2"})[0] == "2"


def test_help_loads_neither_numpy_nor_asyncio():
    # `tui-irl --help` builds every subcommand's parser and nothing else.
    code = (
        "import json, sys\n"
        "from tui_irl.cli.main import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print(json.dumps(sorted(m for m in ('numpy', 'asyncio', 'textual') if m in sys.modules)))\n"
    )
    assert json.loads(_run(code)) == []
