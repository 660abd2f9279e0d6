"""The tui-irl command as a user runs it: real processes, real files, exit statuses."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tui_irl.session import read_log, verify

from conftest import forge

TABLE2 = ("Average total reward per episode", "Success rate", "Average steps per episode", "Exploration rate")


def run(*args: str, cwd: Path, env: dict | None = None, **kw) -> subprocess.CompletedProcess:
    full_env = {k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}
    full_env.update({"COLUMNS": "120", **(env or {})})
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env=full_env,
                          capture_output=True, text=True, timeout=120, **kw)


def log_path(out: str, cwd: Path) -> Path:
    line = [x for x in out.splitlines() if x.startswith("session log: ")][-1]
    return cwd / line.removeprefix("session log: ")


def test_the_console_script_is_installed(tmp_path):
    exe = shutil.which("tui-irl")
    assert exe, "pip install should put tui-irl on PATH"
    done = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.startswith("tui-irl ")


@pytest.mark.parametrize(
    "args",
    [
        ["train", "--headless", "--preset", "paper-q", "--teacher", "oracle", "--seed", "1"],
        ["train", "--headless", "--preset", "paper-sarsa", "--teacher", "noisy:0.2", "--episodes", "300", "--seed", "7"],
        ["train", "--headless", "--algo", "q", "--teacher", "none", "--mode", "veto", "--episodes", "50"],
    ],
    ids=["paper-q-oracle", "paper-sarsa-noisy", "veto-none"],
)
def test_headless_training_writes_a_log_that_verifies(tmp_path, args):
    done = run(*args, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    for label in TABLE2 + ("Feedback given", "Rejected", "Mean response time"):
        assert label in done.stdout
    path = log_path(done.stdout, tmp_path)
    assert path.parent == tmp_path / "sessions" and path.exists()
    log = read_log(path)
    expected = int(args[args.index("--episodes") + 1]) if "--episodes" in args else 100
    assert len(log.episodes) == expected
    assert log.end["reason"] == "completed"
    check = run("replay", "--verify", str(path), cwd=tmp_path)
    assert check.returncode == 0, check.stdout + check.stderr
    assert "identical" in check.stdout


def test_options_override_the_preset_and_land_in_the_header(tmp_path):
    done = run("train", "--headless", "--preset", "paper-sarsa", "--alpha", "0.3", "--episodes", "5",
               "--seed", "4", "--size", "5x6", "--goal", "4,5", "--hazards", "0,5", "--shelves", "2,2", "2,3",
               "--name", "custom", "--sessions-dir", "runs", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    path = log_path(done.stdout, tmp_path)
    assert path.parent == tmp_path / "runs" and path.name.endswith("-sarsa-s4-custom.jsonl")
    config = json.loads(path.read_text().splitlines()[0])["config"]
    assert (config["algo"], config["alpha"], config["epsilon"], config["epsilon_decay"]) == ("sarsa", 0.3, 0.99, 0.98)
    assert config["layout"] == {"rows": 5, "cols": 6, "goal": [4, 5], "hazards": [[0, 5]],
                                "shelves": [[2, 2], [2, 3]], "start": None}


def test_the_sessions_dir_comes_from_the_environment(tmp_path):
    done = run("train", "--headless", "--episodes", "2", "--seed", "1", cwd=tmp_path,
               env={"TUI_IRL_SESSIONS": str(tmp_path / "elsewhere")})
    assert done.returncode == 0, done.stderr
    assert list((tmp_path / "elsewhere").glob("*.jsonl"))


def test_sessions_lists_what_was_recorded(tmp_path):
    for seed in ("1", "2"):
        assert run("train", "--headless", "--episodes", "4", "--seed", seed, "--teacher", "oracle",
                   cwd=tmp_path).returncode == 0
    done = run("sessions", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("-q-s1") == 1 and done.stdout.count("-q-s2") == 1
    assert "oracle" in done.stdout and "completed" in done.stdout


def test_replay_prints_a_summary(tmp_path):
    done = run("train", "--headless", "--episodes", "4", "--seed", "3", cwd=tmp_path)
    summary = run("replay", "--headless", str(log_path(done.stdout, tmp_path)), cwd=tmp_path)
    assert summary.returncode == 0 and all(label in summary.stdout for label in TABLE2)


def test_replay_verify_names_the_first_difference(tmp_path):
    done = run("train", "--headless", "--episodes", "5", "--seed", "3", "--teacher", "oracle", cwd=tmp_path)
    path = log_path(done.stdout, tmp_path)
    lines = path.read_text().splitlines()
    target = 5 if json.loads(lines[5])["type"] == "step" else 4
    rec = json.loads(lines[target])
    forge(path, lambda records: records[target].update(reward=rec["reward"] + 1))
    check = run("replay", "--verify", str(path), cwd=tmp_path)
    assert check.returncode == 1
    assert f":{target + 1}: differs at step {rec['step']} " in check.stdout
    assert "reward differs" in check.stdout


BAD_INPUT = [
    (["train", "--headless", "--teacher", "wizard"], "unknown teacher 'wizard'"),
    (["train", "--headless", "--goal", "5,5"], "goal (5,5) is outside the 4x4 grid"),
    (["train", "--headless", "--hazards", "2,2"], "hazard (2,2) is on the goal"),
    (["train", "--headless", "--episodes", "-3"], "argument --episodes: must be at least 1, not -3"),
    (["train", "--headless", "--goal", "two"], "goal must look like ROW,COL"),
    (["train", "--headless", "--alpha", "2"], "argument --alpha/--learning-rate: must be in (0, 1], not 2.0"),
    (["train", "--headless", "--layout", "nowhere.txt"], "no layout file 'nowhere.txt'"),
    (["train", "--headless", "--frobnicate"], "unrecognized arguments: --frobnicate"),
    (["train", "--headless", "--mode", "mix"], "invalid choice: 'mix'"),
    (["train", "--headless", "--episodes", "many"], "argument --episodes: must be a whole number, not 'many'"),
    (["replay", "--verify", "missing.jsonl"], "missing.jsonl: cannot read"),
    (["train", "--headless", "--sessions-dir", "blocker/sub"], "cannot create sessions folder"),
    (["train", "--episodes", "2"], "the app needs a terminal; use --headless in scripts"),
]


@pytest.mark.parametrize(("args", "message"), BAD_INPUT, ids=[m for _, m in BAD_INPUT])
def test_bad_input_gets_one_line_and_status_2(tmp_path, args, message):
    (tmp_path / "blocker").write_text("a file where a folder should be")
    done = run(*args, cwd=tmp_path)
    assert done.returncode == 2
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "sessions").exists() or not list((tmp_path / "sessions").iterdir())


def test_a_broken_log_is_refused_with_file_and_line(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"type":"header"}\nnot json\n')
    for args in (["replay", "--verify", str(bad)], ["replay", "--headless", str(bad)]):
        done = run(*args, cwd=tmp_path)
        assert done.returncode == 2
        assert done.stderr.startswith(f"tui-irl: error: {bad}:1: ")
        assert "Traceback" not in done.stderr


def test_sessions_reports_a_broken_log_and_lists_the_rest(tmp_path):
    assert run("train", "--headless", "--episodes", "2", "--seed", "5", cwd=tmp_path).returncode == 0
    (good,) = (tmp_path / "sessions").glob("*.jsonl")
    lines = good.read_text().splitlines(keepends=True)
    (tmp_path / "sessions" / "zz-broken.jsonl").write_text(lines[0] + '{"type":"step"}\n')
    done = run("sessions", cwd=tmp_path)
    assert done.returncode == 2
    assert "-q-s5" in done.stdout
    assert "error: " in done.stderr and "zz-broken.jsonl:2: step record has an unknown field" not in done.stdout
    assert "zz-broken.jsonl:2: " in done.stderr


def _wait_for_lines(path_glob, folder: Path, n: int, timeout: float = 60) -> Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        files = list(folder.glob(path_glob))
        if files and len(files[0].read_bytes().splitlines()) >= n:
            return files[0]
        time.sleep(0.05)
    raise AssertionError("the log did not grow")


def _long_run(tmp_path: Path) -> subprocess.Popen:
    env = {**os.environ}
    env.pop("TUI_IRL_SESSIONS", None)
    return subprocess.Popen(
        [sys.executable, "-m", "tui_irl", "train", "--headless", "--episodes", "100000000",
         "--seed", "9", "--no-progress"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def test_ctrl_c_closes_the_log_cleanly(tmp_path):
    proc = _long_run(tmp_path)
    path = _wait_for_lines("*.jsonl", tmp_path / "sessions", 200)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    log = read_log(path)
    assert log.warnings == [] and log.end["reason"] == "interrupted"
    assert verify(log).ok
    assert TABLE2[0] in out


def test_a_killed_run_leaves_a_valid_log(tmp_path):
    proc = _long_run(tmp_path)
    path = _wait_for_lines("*.jsonl", tmp_path / "sessions", 200)
    proc.kill()  # SIGKILL: no clean-up at all in the session's process
    proc.communicate(timeout=60)
    log = read_log(path)
    assert log.end is None and len(log.steps) >= 150
    assert verify(log).ok


