"""The layer rule: the core, the session and the analysis never load a UI library."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "tui_irl"
UI_LIBRARIES = ("textual", "plotext", "textual_plotext", "rich", "pygame", "matplotlib")


def loaded_after(code: str) -> set[str]:
    """Top-level modules of UI libraries in sys.modules after running ``code`` in a fresh interpreter."""
    probe = (
        f"{code}\n"
        "import sys, json\n"
        f"print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set({list(UI_LIBRARIES)!r}))))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("module", ["tui_irl", "tui_irl.core", "tui_irl.session", "tui_irl.analysis"])
def test_pure_layers_load_no_ui_library(module):
    assert loaded_after(f"import {module}") == set()


FORBIDDEN = {
    "core": {"textual", "textual_plotext", "plotext", "rich", "pygame", "scipy", "matplotlib"},
    "session": {"textual", "textual_plotext", "plotext", "rich", "pygame", "scipy", "matplotlib"},
    "analysis": {"textual", "textual_plotext", "plotext", "rich", "pygame"},
}
"""What each pure layer may never load: UI libraries everywhere; scipy and matplotlib below analysis."""


def layer_modules(layer: str) -> list[str]:
    """Every module of ``tui_irl.<layer>``, by its file (the package's lazy names load only some)."""
    folder = PACKAGE / layer
    return sorted(f"tui_irl.{layer}" + ("" if p.stem == "__init__" else f".{p.stem}") for p in folder.glob("*.py"))


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_every_module_of_a_pure_layer_loads_none_of_its_forbidden_libraries(layer):
    modules = layer_modules(layer)
    assert len(modules) > 3
    probe = ("import importlib, json, sys\n"
             f"for name in {modules!r}:\n"
             "    importlib.import_module(name)\n"
             "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    loaded = set(json.loads(done.stdout.strip().splitlines()[-1]))
    assert loaded & FORBIDDEN[layer] == set()


def imported_names(path: Path) -> set[str]:
    """The top-level package of every ``import`` in ``path``, those inside functions included."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_no_module_of_a_pure_layer_imports_a_forbidden_library_even_on_first_use(layer):
    offenders = {p.name: sorted(imported_names(p) & FORBIDDEN[layer]) for p in (PACKAGE / layer).glob("*.py")}
    assert {name: libs for name, libs in offenders.items() if libs} == {}


def test_core_and_session_load_no_scipy_with_the_study_model_and_the_model_teacher():
    code = ("import tui_irl.core, tui_irl.session, tui_irl.session.study, tui_irl.session.model_teacher, sys\n"
            "from tui_irl.session.study import load_protocol\n"
            "print('scipy' in {m.split('.')[0] for m in sys.modules})")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_the_study_report_and_screens_keep_to_their_layers():
    source = (PACKAGE / "session" / "study.py").read_text() + (PACKAGE / "session" / "protocol.py").read_text()
    assert not re.search(r"^\s*(from|import) (scipy|tui_irl\.(analysis|ui|cli))", source, flags=re.M)
    report = (PACKAGE / "analysis" / "study_report.py").read_text()
    assert not re.search(r"^\s*(from|import) tui_irl\.(ui|cli|study_cli)", report, flags=re.M)
    assert loaded_after("import tui_irl.analysis.study_report") == set()


def test_a_headless_session_loads_no_ui_library(tmp_path):
    code = (
        "from tui_irl.session import Session, SessionConfig, open_log, read_log, verify\n"
        "from tui_irl.analysis import session_metrics\n"
        "c = SessionConfig(teacher='oracle', episodes=3, seed=1)\n"
        f"w = open_log(c, {str(tmp_path)!r}); s = Session(c, sink=w)\n"
        "while not s.finished: s.teacher_step()\n"
        "s.close(); log = read_log(w.path); assert verify(log).ok; session_metrics(log)\n"
    )
    assert loaded_after(code) == set()


def test_help_and_headless_runs_do_not_load_textual(tmp_path):
    help_code = "from tui_irl.cli.main import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass"
    assert loaded_after(help_code) == set()
    run_code = f"from tui_irl.cli.main import main\nmain(['train', '--headless', '--episodes', '3', '--sessions-dir', {str(tmp_path)!r}])"
    loaded = loaded_after(run_code)
    assert loaded <= {"rich"}, loaded  # the progress bar and summary table are rich


def test_no_pickle_anywhere():
    pattern = re.compile(r"^\s*(import|from)\s+(c?pickle|dill|joblib|shelve)\b|allow_pickle\s*=\s*True", re.M)
    offenders = [p for p in PACKAGE.rglob("*.py") if pattern.search(p.read_text())]
    assert offenders == []
