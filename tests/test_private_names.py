"""Other libraries' private names: each in one module of tui-irl, each still there and still working.

Every private name tui-irl uses is listed by the one module that uses it — Textual's by
:mod:`tui_irl.app.textual_private`, plotext's and textual-plotext's by
:mod:`tui_irl.app.plotext_private`, textual-serve's by :mod:`tui_irl.web.server`, argparse's by
:mod:`tui_irl.cli.options` — and these tests check that each still exists and does what tui-irl relies
on. They run with the test environment's libraries, and :func:`test_the_guards_pass_on_the_floors_and_the_latest_releases`
runs them again (with the behaviour tests that drive the same names) in a Python that has the
declared floors and one that has the latest releases (``.ci/run`` makes both; the test is
skipped where they are missing).
"""

from __future__ import annotations

import argparse
import ast
import asyncio
import contextlib
import importlib
import os
import re
import subprocess
from pathlib import Path

import pytest

from tui_irl.app import plotext_private, textual_private
from tui_irl.cli import options
from tui_irl.web import server

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "tui_irl"
OWNERS = {"textual": textual_private, "plotext": plotext_private, "textual_plotext": plotext_private,
          "textual_serve": server, "argparse": options}
"""The one module of tui-irl that may use each library's private names."""
LISTED = [(module, name) for module in (textual_private, plotext_private, server, options)
          for name in module.PRIVATE_NAMES]


@contextlib.contextmanager
def _pollable_stdin():
    """Standard input as a pipe for a while (the test runner's may be /dev/null, which epoll refuses)."""
    read, write = os.pipe()
    saved = os.dup(0)
    os.dup2(read, 0)
    try:
        yield
    finally:
        os.dup2(saved, 0)
        for fd in (saved, read, write):
            os.close(fd)


def _instance(cls: type) -> object:
    """An object of ``cls`` made as the library makes it (instance attributes are set in ``__init__``)."""
    from textual.app import App
    from textual.driver import Driver
    from textual_serve.app_service import AppService

    if issubclass(cls, Driver):
        if cls is Driver:  # abstract: Textual's terminal driver is one
            from textual.drivers.linux_driver import LinuxDriver as cls

        async def make():
            with _pollable_stdin():  # Textual's web driver watches its input from the start
                return cls(App())
        return asyncio.run(make())
    if issubclass(cls, App):
        return cls()
    if issubclass(cls, AppService):
        async def nothing(*args) -> None:
            return None
        return cls("true", write_bytes=nothing, write_str=nothing, close=nothing, download_manager=None)
    if issubclass(cls, argparse.ArgumentParser):
        return cls()
    return cls


def _resolve(dotted: str) -> object:
    """The object ``dotted`` names: a module's attribute, or a class's (its instance's if set in ``__init__``)."""
    parts = dotted.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        try:
            owner = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for i, name in enumerate(parts[cut:]):
            if isinstance(owner, type) and not hasattr(owner, name):
                owner = _instance(owner)
            owner = getattr(owner, name)
            if i < len(parts[cut:]) - 1 and not isinstance(owner, type):
                break
        return owner
    raise ImportError(dotted)


@pytest.mark.parametrize(("module", "name"), LISTED, ids=[name for _, name in LISTED])
def test_every_private_name_listed_is_still_there(module, name):
    assert name.split(".")[-1].startswith("_") or name.split(".")[-2].startswith("_")
    _resolve(name)


def _private_uses(path: Path, libraries: set[str]) -> set[str]:
    """The libraries of ``libraries`` whose private names ``path`` uses: ``from lib._x``, ``import lib._x``,
    ``from lib import _x``, ``lib._x``, or a name ``_x`` imported from the library."""
    tree = ast.parse(path.read_text(), str(path))
    used = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            top, *rest = node.module.split(".")
            if top in libraries and (any(p.startswith("_") for p in rest)
                                     or any(a.name.startswith("_") for a in node.names)):
                used.add(top)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                top, *rest = alias.name.split(".")
                if top in libraries and any(p.startswith("_") for p in rest):
                    used.add(top)
        elif (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
              and isinstance(node.value, ast.Name) and node.value.id in libraries):
            used.add(node.value.id)
    return used


def test_no_other_module_reaches_into_a_librarys_private_names():
    offenders = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        owned = {lib for lib, owner in OWNERS.items() if Path(owner.__file__).resolve() == path.resolve()}
        used = _private_uses(path, set(OWNERS)) - owned
        if used:
            offenders[path.relative_to(ROOT).as_posix()] = sorted(used)
    assert offenders == {}


def test_the_hangup_safe_driver_wraps_the_terminal_and_knows_its_size():
    driver = _instance(textual_private.HangupSafeDriver)
    assert isinstance(driver._file, textual_private.QuietTerminal)
    assert driver._size is not None and driver._suspended is False


def test_the_app_hooks_reach_textual():
    from textual.app import App

    app = App()
    assert textual_private.app_driver(app) is None  # not running yet
    from textual.drivers.web_driver import WebDriver

    driver = _instance(WebDriver)
    assert isinstance(textual_private.driver_app(driver), App)
    sent: list[bytes] = []
    textual_private.send_packets_through(driver, lambda data: sent.append(bytes(data)) or len(data))
    driver.write_meta({"type": "ping"})  # a packet as the web driver sends it
    assert len(sent) == 1 and sent[0].startswith(b"M") and b'"ping"' in sent[0]


def _crash(app) -> None:
    try:
        raise RuntimeError("boom")
    except RuntimeError as exc:  # as Textual's message loop hands it on
        app._handle_exception(exc)


def test_a_crash_reaches_the_hook_then_textual_which_prints_nothing():
    from textual.app import App

    seen = []

    class Crashing(textual_private.CrashHookedApp):
        def crashed(self, error: Exception) -> None:
            seen.append((str(error), self._return_code))

    app = Crashing()
    _crash(app)
    assert [message for message, _ in seen] == ["boom"] and seen[0][1] != 1  # told before Textual handled it
    assert app._return_code == 1 and app._exit_renderables == []  # Textual ended it, printing nothing
    plain = App()
    _crash(plain)
    assert len(plain._exit_renderables) == 1  # what Textual alone would print: the traceback


async def test_a_crash_in_a_running_app_reaches_the_hook():
    seen = []

    class Crashing(textual_private.CrashHookedApp):
        def crashed(self, error: Exception) -> None:
            seen.append(error)

        def on_mount(self) -> None:
            raise RuntimeError("boom")

    app = Crashing()
    with pytest.raises(RuntimeError, match="boom"):  # the test harness raises what ended the app
        async with app.run_test():
            pass
    assert [str(e) for e in seen] == ["boom"]


async def test_the_guarded_palette_searches_and_pages_through_textuals_own_code():
    from textual.app import App
    from textual.command import CommandList

    pages = []

    class Palette(textual_private.GuardedCommandPalette):
        def _action_command_list(self, action: str) -> None:
            pages.append(action)
            super()._action_command_list(action)

    app = App()
    async with app.run_test(size=(80, 24)) as pilot:
        palette = Palette()
        await app.push_screen(palette)
        palette._action_command_list("page_down")  # before the list has a size: to the last command
        await pilot.pause()
        commands = palette.query_one(CommandList)
        assert commands.option_count > 1  # Textual's search ran in the guarded worker
        palette._action_command_list("page_down")
        await pilot.pause()
        assert app.is_running and app.screen is palette and pages == ["page_down", "page_down"]
        await palette.dismiss()
    palette._action_command_list("page_up")  # a palette taken down takes no move


def test_a_themed_chart_has_the_size_it_is_given_even_beyond_the_terminals(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")  # plotext's figure is the terminal's size unless told otherwise
    monkeypatch.setenv("LINES", "40")
    plt = plotext_private.themed_plot("tui-irl-test", (10, 20, 30), (200, 210, 220))()
    plt.theme("tui-irl-test")
    plt.plot([1.0, 2.0, 3.0])
    plotext_private.size_chart(plt, 300, 60)
    lines = plt.build().splitlines()
    assert len(lines) == 60
    assert {len(re.sub(r"\x1b\[[0-9;]*m", "", line)) for line in lines} == {300}


def test_argparse_reads_negative_numbers_and_lists_its_options():
    parser = options.Parser(prog="t")
    parser.add_argument("--reward", type=float)
    parser.add_argument("--name")
    options.check_text_options(parser)
    assert parser.parse_args(["--reward", "-1e3"]).reward == -1000.0
    dests = [a.dest for a in options.parser_actions(parser)]
    assert dests == ["help", "reward", "name"]
    assert options.parser_actions(parser)[2].type is options.text


def test_textual_serve_builds_the_session_process_environment():
    service = _instance(server.SessionService)
    environment = service._build_environment(width=100, height=30)
    assert environment["COLUMNS"] == "100" and environment["ROWS"] == "30"
    assert environment["TEXTUAL_DRIVER"].startswith("textual.drivers.web_driver")


# --- the floors and the latest releases -------------------------------------------------------------
PYTHONS = {"floor": os.environ.get("TUI_IRL_UI_FLOOR_PYTHON", "/tmp/tui-irl-ui-floor/bin/python"),
           "latest": os.environ.get("TUI_IRL_UI_LATEST_PYTHON", "/tmp/tui-irl-ui-latest/bin/python")}
"""Pythons with the declared floors of Textual, textual-serve, rich, plotext and textual-plotext, and
with their latest releases (made by ``.ci/run``)."""
GUARDED = [
    "tests/test_private_names.py",
    "tests/test_driver.py",
    "tests/test_crash.py::test_a_failed_worker_leaves_the_traceback_of_its_own_error",
    "tests/test_keys.py::test_a_search_in_a_palette_being_taken_down_does_not_end_the_app",
    "tests/test_served.py::test_a_served_app_starts_without_a_terminal_and_closes_its_log_when_the_browser_goes",
    "tests/test_served.py::test_a_served_app_whose_server_is_gone_closes_its_log",
    "tests/test_served.py::test_serve_passes_its_train_options_on_to_every_session",
    "tests/test_serve_exits.py::test_messages_no_browser_sends_are_dropped_without_a_word",
]
"""The tests that drive each private name (this file's, and the behaviour each one is there for)."""


@pytest.mark.skipif(bool(os.environ.get("TUI_IRL_GUARD_RUN")), reason="already inside a floor or latest run")
@pytest.mark.parametrize("which", list(PYTHONS))
def test_the_guards_pass_on_the_floors_and_the_latest_releases(which):
    python = PYTHONS[which]
    if not Path(python).exists():
        pytest.skip(f"no Python with the {which} UI libraries (${'TUI_IRL_UI_' + which.upper() + '_PYTHON'})")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TUI_IRL_GUARD_RUN": "1"}
    done = subprocess.run([python, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0", *GUARDED],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    versions = subprocess.run([python, "-c", "from importlib.metadata import version as v; "
                               "print(*(f'{p} {v(p)}' for p in ('textual', 'textual-serve', 'rich', 'plotext')))"],
                              capture_output=True, text=True).stdout.strip()
    assert done.returncode == 0, f"{which} ({versions}):\n{done.stdout[-4000:]}\n{done.stderr[-2000:]}"
