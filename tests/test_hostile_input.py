"""Hostile input outside the apps: escapes and markup in logs and file names, empty values,
files that are not files, files too large, and a goal that some cells cannot reach."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from tui_irl.base.textsafe import shown
from tui_irl.core.layout import Layout

PAYLOAD = "[/x]\x1b[2J\x1b]0;PWNED\x07[bold]"
SHOWN = "[/x]\\x1b[2J\\x1b]0;PWNED\\x07[bold]"


def cli(*args: str, cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run tui-irl with bytes out (to see every ESC) and at most 4 GiB of memory."""
    def cap_memory():
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))

    env = {k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}
    env["COLUMNS"] = "250"
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env=env, capture_output=True,
                          timeout=timeout, preexec_fn=cap_memory)


def refused(done: subprocess.CompletedProcess, message: str) -> None:
    err = done.stderr.decode()
    assert done.returncode == 2, (done.returncode, err[-2000:])
    assert message in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


# --- shown(): the one helper ------------------------------------------------------------------

@pytest.mark.parametrize(("raw", "text"), [
    ("\x1b[2J\x1b]0;PWNED\x07", "\\x1b[2J\\x1b]0;PWNED\\x07"),
    ("[red]y.jsonl", "[red]y.jsonl"),
    ("a\nb\tc\r", "a\\nb\\tc\\r"),
    ("\x9b31m", "\\x9b31m"),                       # the 8-bit CSI
    ("abc\u202edcba", "abc\\u202edcba"),           # right-to-left override
    ("x\u200by", "x\\u200by"),                     # zero-width space
    (b"log\xff.jsonl".decode("utf-8", "surrogateescape"), "log\\xff.jsonl"),
    ("Q-learning · ε 0.5 → ok", "Q-learning · ε 0.5 → ok"),
])
def test_shown_escapes_controls_and_leaves_text(raw, text):
    assert shown(raw) == text


def _hostile_log(folder: Path, name: str, edit=None) -> Path:
    """A real log under a hostile file name; ``edit(records)`` changes its content as a forger
    would (the hash chain recomputed, so only the content checks can object)."""
    from conftest import forge

    done = cli("train", "--headless", "--no-progress", "--episodes", "3", "--seed", "1", "--teacher", "oracle",
               cwd=folder)
    assert done.returncode == 0, done.stderr
    (path,) = (folder / "sessions").glob("*.jsonl")
    if edit is not None:
        forge(path, edit)
    target = path.with_name(name)
    path.rename(target)
    return target


NAME = "[red]y\\x1b[31m"
HOSTILE_VIEWS = [  # a valid log whose file name carries markup and an escape
    (["replay", "--headless", "{log}"], (NAME,)),  # the title names the file
    (["replay", "--verify", "{log}"], (NAME,)),
    (["compare", "{log}", "--group-by", "preset"], ()),  # table, charts and their legend
    (["compare", "{log}", "--group-by", "preset", "--no-charts"], ()),
    (["compare", "{log}", "--group-by", "session"], ("Q-learning · replace · oracle · seed 1",)),  # names the run
    (["sessions"], (NAME,)),
    (["compare", "{log}", "--group-by", "preset", "--format", "md"], ()),
    (["compare", "{log}", "--group-by", "preset", "--format", "csv"], ()),
    (["compare", "{log}", "--group-by", "preset", "--format", "json"], ()),
]


@pytest.mark.parametrize(("args", "expected"), HOSTILE_VIEWS, ids=[" ".join(a) for a, _ in HOSTILE_VIEWS])
def test_escapes_and_markup_in_a_log_name_are_shown_as_text(tmp_path, args, expected):
    log = _hostile_log(tmp_path, "[red]y\x1b[31m.jsonl")
    done = cli(*[a.format(log=log) for a in args], cwd=tmp_path)
    out = done.stdout.decode() + done.stderr.decode()
    assert done.returncode == 0 and "Traceback" not in out, out
    assert b"\x1b" not in done.stdout + done.stderr and b"\x07" not in done.stdout + done.stderr
    for text in expected:  # markup and escapes as text, verbatim
        assert text in out, out


HOSTILE_CONTENT = [  # strings a log may not hold: refused, and the refusal shows them as text
    ("preset", lambda recs: recs[0]["config"].update(preset=PAYLOAD), "config field 'preset'"),
    ("end reason", lambda recs: recs[-1].update(reason=PAYLOAD), "end field 'reason'"),
    ("who", lambda recs: recs[1].update(who=PAYLOAD), "step field 'who'"),
]


@pytest.mark.parametrize("command", [["replay", "--headless"], ["replay", "--verify"], ["compare"]])
@pytest.mark.parametrize(("field", "edit", "message"), HOSTILE_CONTENT, ids=[f for f, _, _ in HOSTILE_CONTENT])
def test_escapes_and_markup_inside_a_log_are_refused_as_text(tmp_path, command, field, edit, message):
    log = _hostile_log(tmp_path, "[red]y\x1b[31m.jsonl", edit)
    done = cli(*command, str(log), cwd=tmp_path)
    refused(done, message)
    err = done.stderr.decode()
    assert NAME in err and SHOWN in err, err
    assert b"\x1b" not in done.stdout + done.stderr and b"\x07" not in done.stdout + done.stderr


def test_an_error_naming_a_hostile_file_is_one_plain_line(tmp_path):
    bad = tmp_path / "[red]z\x1b]0;T\x07.jsonl"
    bad.write_text("garbage\n")
    done = cli("replay", "--headless", str(bad), cwd=tmp_path)
    refused(done, "[red]z\\x1b]0;T\\x07.jsonl:1: not a tui-irl session log")
    assert b"\x1b" not in done.stderr


def test_a_hostile_sessions_folder_name_is_shown_as_text(tmp_path):
    folder = "[blue]runs\x1b[5m"
    done = cli("train", "--headless", "--no-progress", "--episodes", "2", "--sessions-dir", folder, cwd=tmp_path)
    assert done.returncode == 0 and b"\x1b" not in done.stdout
    assert "session log: [blue]runs\\x1b[5m/" in done.stdout.decode()


# --- empty values ---------------------------------------------------------------------------

EMPTY = [
    ["train", "--goal", ""], ["train", "--layout", ""], ["train", "--sessions-dir", ""], ["train", "--name", ""],
    ["train", "--size", ""], ["train", "--start", ""], ["train", "--teacher", ""], ["train", "--hazards", ""],
    ["train", "--shelves", "1,1", ""],
    ["replay", ""], ["replay", "x.jsonl", "--sessions-dir", ""],
    ["window", "x.jsonl", "--snapshot", ""], ["window", "", "--snapshot", "x.png"],
    ["compare", ""], ["compare", "x.jsonl", "-o", ""], ["compare", "x.jsonl", "--figures", ""],
    ["compare", "x.jsonl", "--group-by", ""], ["export", "x.jsonl", "--output", "  "],
    ["sweep", "-o", ""], ["sweep", "--figures", ""], ["sweep", "--sessions-dir", ""], ["sweep", "--teacher", "oracle", ""],
    ["sweep", "--layout", ""], ["sessions", "--sessions-dir", ""],
]


@pytest.mark.parametrize("args", EMPTY, ids=[" ".join(a) for a in EMPTY])
def test_empty_values_are_refused(tmp_path, args):
    refused(cli(*args, cwd=tmp_path), "must not be empty")
    assert not (tmp_path / "sessions").exists()


# --- files that are not files, and files too large --------------------------------------------

@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "pipe.jsonl"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("args", [
    ["train", "--headless", "--layout", "{fifo}"], ["train", "--headless", "--layout", "/dev/zero"],
    ["replay", "--headless", "{fifo}"], ["replay", "--verify", "/dev/zero"], ["compare", "{fifo}"],
    ["compare", "/dev/zero"], ["window", "--snapshot", "x.png", "{fifo}"],
], ids=["layout-fifo", "layout-zero", "replay-fifo", "verify-zero", "compare-fifo", "compare-zero", "window-fifo"])
def test_fifos_and_devices_are_refused_without_reading(tmp_path, fifo, args):
    done = cli(*[a.format(fifo=fifo) for a in args], cwd=tmp_path, timeout=30)
    refused(done, "not a regular file")


def test_sessions_lists_the_logs_beside_a_fifo(tmp_path):
    assert cli("train", "--headless", "--no-progress", "--episodes", "2", "--seed", "4", cwd=tmp_path).returncode == 0
    os.mkfifo(tmp_path / "sessions" / "a-pipe.jsonl")
    done = cli("sessions", cwd=tmp_path, timeout=30)  # not blocked by the FIFO: skipped, with a warning
    assert done.returncode == 0
    assert "-q-s4" in done.stdout.decode()
    assert "a-pipe.jsonl: not a regular file; skipped" in done.stderr.decode()


def test_a_layout_file_over_the_size_limit_is_refused(tmp_path):
    big = tmp_path / "big.txt"
    big.write_text("# padding\n" * 120_000 + ". G\n")
    refused(cli("train", "--headless", "--layout", str(big), cwd=tmp_path), "it is larger than the 1 MiB limit")


# --- a goal some cells cannot reach -------------------------------------------------------------

def test_unreachable_cells_are_those_walled_off_from_the_goal():
    walled = Layout(rows=3, cols=3, goal=(0, 0), hazards=((1, 1),), shelves=((0, 1), (1, 0)))
    assert walled.unreachable_cells() == ((0, 2), (1, 2), (2, 0), (2, 1), (2, 2))
    assert Layout().unreachable_cells() == ()
    assert Layout(rows=1, cols=3, goal=(0, 0), hazards=((0, 1),)).unreachable_cells() == ((0, 2),)


def test_training_on_a_layout_with_unreachable_cells_warns_naming_them(tmp_path):
    layout = tmp_path / "walled.txt"
    layout.write_text("G X .\nX H .\n. . .\n")
    done = cli("train", "--headless", "--no-progress", "--no-log", "--episodes", "2", "--layout", str(layout),
               cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert ("tui-irl: warning: the goal (0,0) cannot be reached from 5 free cells: (0,2), (1,2), (2,0), (2,1), "
            "(2,2)") in done.stderr.decode()
    fine = cli("train", "--headless", "--no-progress", "--no-log", "--episodes", "2", cwd=tmp_path)
    assert fine.returncode == 0 and b"warning" not in fine.stderr
    swept = cli("sweep", "--no-progress", "--seeds", "2", "--episodes", "2", "--layout", str(layout), "--format",
                "json", cwd=tmp_path)
    assert swept.returncode == 0 and b"cannot be reached from 5 free cells" in swept.stderr


# --- the bounded reader -----------------------------------------------------------------------

def test_the_reader_takes_a_regular_file_up_to_its_limit_and_no_more(tmp_path):
    from tui_irl.base.files import UnreadableFile, read_regular

    path = tmp_path / "data"
    path.write_bytes(b"x" * 100)
    assert read_regular(path, 100) == b"x" * 100
    with pytest.raises(UnreadableFile, match="it is larger than the 99 bytes limit"):
        read_regular(path, 99)
    os.mkfifo(tmp_path / "pipe")
    for target, message in ((tmp_path / "pipe", "it is a FIFO"), ("/dev/zero", "it is a device"),
                            (tmp_path, "it is a folder"), (tmp_path / "missing", "No such file")):
        with pytest.raises(UnreadableFile, match=message):
            read_regular(target, 1 << 30)


def test_a_file_name_that_is_not_utf8_is_shown_by_its_bytes(tmp_path):
    folder = tmp_path / "sessions"
    folder.mkdir()
    (folder / b"bad\xff\x1b.jsonl".decode("utf-8", "surrogateescape")).write_bytes(b"garbage\n")
    for args in (["sessions"], ["compare", "sessions"]):  # a folder-wide command skips it, with a warning
        done = cli(*args, cwd=tmp_path)
        assert done.returncode in (0, 2) and b"Traceback" not in done.stderr and b"\x1b" not in done.stderr
        assert "sessions/bad\\xff\\x1b.jsonl:1: not a tui-irl session log" in done.stderr.decode()
