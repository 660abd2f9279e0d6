"""Paths too long for the system, paths with ``@``, addresses that cannot be looked up, and a
model teacher's logs checked before a server starts.

Real processes (``sys.executable -m tui_irl``): each refusal is one line naming the option (or
the path, shortened), exit status 2 and no traceback.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_model_teacher import person_log

from tui_irl.session import read_log, verify

LONG_PATH = "a/" * 5000                 # 10,000 bytes: more than PATH_MAX
LONG_NAME = "x" * 300                   # one name over NAME_MAX
WIDE_NAME = "\u00e9" * 200              # 200 characters, 400 bytes in UTF-8: over NAME_MAX
ODD = {"10KB path": LONG_PATH, "400-byte name of 200 letters": WIDE_NAME}


def cli(*args: str, cwd: Path, env: dict | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if k not in ("TUI_IRL_SESSIONS", "TUI_IRL_STUDIES")}
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env={**base, **(env or {})},
                          capture_output=True, text=True, timeout=timeout)


def one_line(done: subprocess.CompletedProcess, *words: str) -> str:
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    assert "Traceback" not in done.stderr, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr[-2000:]
    for word in words:
        assert word in lines[0], lines[0]
    assert len(lines[0]) < 400, lines[0]  # the path is shortened for display
    return lines[0]


# Every command that takes a path, with {} where the path goes and the option the error names.
TAKES_A_PATH = [
    (["train", "--headless", "--layout", "{}"], "argument --layout"),
    (["train", "--headless", "--sessions-dir", "{}"], "argument --sessions-dir"),
    (["sweep", "--layout", "{}"], "argument --layout"),
    (["sweep", "--figures", "{}"], "argument --figures"),
    (["sweep", "--format", "csv", "-o", "{}"], "argument -o/--output"),
    (["sweep", "--episodes-csv", "{}"], "argument --episodes-csv"),
    (["sweep", "--logs", "--sessions-dir", "{}"], "argument --sessions-dir"),
    (["compare", "{}"], "argument LOG"),
    (["compare", "x.jsonl", "--figures", "{}"], "argument --figures"),
    (["compare", "x.jsonl", "--format", "md", "-o", "{}"], "argument -o/--output"),
    (["compare", "x.jsonl", "--episodes-csv", "{}"], "argument --episodes-csv"),
    (["export", "{}"], "argument LOG"),
    (["replay", "--verify", "{}"], "argument LOG"),
    (["replay", "x.jsonl", "--sessions-dir", "{}"], "argument --sessions-dir"),
    (["window", "{}", "--snapshot", "x.png"], "argument LOG"),
    (["window", "x.jsonl", "--snapshot", "{}"], "argument --snapshot"),
    (["sessions", "--sessions-dir", "{}"], "argument --sessions-dir"),
    (["serve", "--layout", "{}"], "argument --layout"),
    (["serve", "--sessions-dir", "{}"], "argument --sessions-dir"),
    # the study commands take the same rule (tui_irl.cli.options gives every path option its type)
    (["study", "run", "{}", "--participant", "p1"], "argument PROTOCOL"),
    (["study", "run", "p.toml", "--participant", "p1", "--studies-dir", "{}"], "argument --studies-dir"),
    (["study", "status", "{}"], "argument STUDY_DIR"),
    (["study", "report", "{}"], "argument STUDY_DIR"),
    (["study", "serve", "p.toml", "--studies-dir", "{}"], "argument --studies-dir"),
]
CASES = [(args, option, kind) for args, option in TAKES_A_PATH for kind in ODD]


@pytest.mark.parametrize(("args", "option", "kind"), CASES, ids=[f"{' '.join(a)} {k}" for a, _, k in CASES])
def test_a_path_too_long_for_the_system_is_one_line_naming_the_option(tmp_path, args, option, kind):
    line = one_line(cli(*(a.replace("{}", ODD[kind]) for a in args), cwd=tmp_path), option)
    assert "bytes long" in line and "…" in line
    assert list(tmp_path.iterdir()) == []  # nothing made, nothing written


@pytest.mark.parametrize("path", [LONG_PATH, LONG_NAME, WIDE_NAME], ids=["10KB path", "300-byte name", "400-byte name"])
def test_a_model_teachers_path_too_long_is_one_line(tmp_path, path):
    for command in (["train", "--headless"], ["sweep", "--logs"]):
        one_line(cli(*command, "--teacher", f"model:{path}", cwd=tmp_path), "teacher model:", "bytes long")
    assert list(tmp_path.iterdir()) == []


def test_a_sessions_folder_from_the_environment_too_long_is_one_line(tmp_path):
    """$TUI_IRL_SESSIONS is no option: the path, shortened, is named instead."""
    done = cli("sessions", cwd=tmp_path, env={"TUI_IRL_SESSIONS": LONG_PATH})
    one_line(done, "a/a/a/", "…", "the path is too long for the system (File name too long)")


HOSTS = {"10KB": "h" * 10_000, "a label of 64": "a" * 64 + ".example", "an empty label": "a..b",
         "400 characters": "h." * 200}


@pytest.mark.parametrize("command", [["serve"], ["study", "serve", "p.toml"]], ids=["serve", "study serve"])
@pytest.mark.parametrize("kind", list(HOSTS))
def test_a_host_that_cannot_be_looked_up_is_one_line(tmp_path, command, kind):
    one_line(cli(*command, "--host", HOSTS[kind], "--port", "0", cwd=tmp_path, timeout=30), "argument --host")
    assert list(tmp_path.iterdir()) == []


def test_serve_refuses_a_model_teacher_it_cannot_fit_before_it_starts(tmp_path):
    """As train does: the logs are fitted at start, not in every visitor's session."""
    for command in (["train", "--headless"], ["serve", "--port", "0"]):
        one_line(cli(*command, "--teacher", "model:/etc/passwd", "--sessions-dir", "logs", cwd=tmp_path, timeout=30),
                 "tui-irl: error: /etc/passwd:1: not a tui-irl session log")
    assert not (tmp_path / "logs").exists()  # neither a server's folder nor a log with no end


def test_a_model_teacher_takes_a_log_whose_path_holds_an_at_sign(tmp_path):
    made, _ = person_log(tmp_path)
    people = tmp_path / "people@home"
    people.mkdir()
    source = people / "p@1.jsonl"
    made.rename(source)
    for spec, budget in ((f"model:{source}", None), (f"model:{source}@5", 5), (f"model:{people}@7", 7)):
        done = cli("train", "--headless", "--no-progress", "--episodes", "20", "--seed", "3", "--teacher", spec,
                   "--sessions-dir", "runs", cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        (path,) = (tmp_path / "runs").glob("*.jsonl")
        log = read_log(path)
        assert log.config.teacher == spec
        assert {s["who"] for s in log.steps} == {"teacher:model"}
        given = sum(s["feedback"] for s in log.steps)
        assert given == (len(log.steps) if budget is None else budget)
        assert verify(log).ok
        path.unlink()
    swept = cli("sweep", "--episodes", "5", "--seeds", "2", "--teacher", f"model:{source}", "--format", "csv",
                "--no-progress", cwd=tmp_path)
    assert swept.returncode == 0, swept.stderr
    assert f"model:{source}" in swept.stdout


def test_the_length_check_agrees_with_the_system(tmp_path, monkeypatch):
    from tui_irl.base.files import NAME_MAX, PATH_MAX, path_too_long

    def system_says(path) -> str:
        try:
            os.stat(path)
        except OSError as exc:
            return os.strerror(exc.errno)
        return "exists"

    longest_name = tmp_path / ("n" * NAME_MAX)
    assert path_too_long(longest_name) is None and system_says(longest_name) == "No such file or directory"
    assert path_too_long(f"{longest_name}n") and system_says(f"{longest_name}n") == "File name too long"
    monkeypatch.chdir(tmp_path)  # where no folder n is
    longest_path = ("n/" * PATH_MAX)[:PATH_MAX - 2] + "n"
    assert len(longest_path) == PATH_MAX - 1
    assert path_too_long(longest_path) is None and system_says(longest_path) == "No such file or directory"
    assert path_too_long(longest_path + "n") and system_says(longest_path + "n") == "File name too long"
    assert path_too_long(WIDE_NAME) and len(WIDE_NAME) < NAME_MAX  # bytes count, not characters
