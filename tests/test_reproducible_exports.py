"""Exports that reproduce a run: every configuration field in every row, columns split by every
setting that differs (and said so), sweep rows with a source, and a long per-episode CSV."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tui_irl.analysis.compare import compare, default_group_by, layout_name, run_from_log
from tui_irl.analysis.export import to_csv
from tui_irl.analysis.sweep import sweep
from tui_irl.session import SessionConfig, read_log
from tui_irl.session.config import PRESETS, value_type

from conftest import run_logged

TEXT, WHOLE, REAL = "text", "whole", "real"


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env={**env, "COLUMNS": "200"},
                          capture_output=True, text=True, timeout=120)


def read_csv(path: Path) -> list[dict]:
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def column_type(values: list[str]) -> str:
    """The type a reader infers for a column (pandas' rule): whole numbers, real numbers, else text.

    A column of empty cells only is real (pandas reads it as float64 NaN): the defect of a
    sweep's empty ``source``.
    """
    present = [v for v in values if v != ""]

    def parses(kind, v):
        try:
            kind(v)
        except ValueError:
            return False
        return True

    if all(parses(int, v) for v in present) and present:
        return WHOLE
    if all(parses(float, v) for v in present):
        return REAL
    return TEXT


def config_type(name: str) -> str:
    f = next(f for f in dataclasses.fields(SessionConfig) if f.name == name)
    return {int: WHOLE, float: REAL}.get(value_type(f), TEXT)


@pytest.fixture(scope="module")
def two_goal_rewards(tmp_path_factory):
    """Two seeds each of runs that differ only in --goal-reward, both saying preset paper-q."""
    folder = tmp_path_factory.mktemp("rewards")
    for seed in range(2):
        for goal in (10.0, 5.0):
            run_logged(SessionConfig(**{**PRESETS["paper-q"], "episodes": 4}, preset="paper-q", goal_reward=goal,
                                     seed=seed), folder)
    return folder


# --- every configuration field in every row --------------------------------------------------------


def test_every_configuration_field_is_in_every_row_of_the_csv(two_goal_rewards):
    runs = [run_from_log(read_log(p)) for p in sorted(two_goal_rewards.glob("*.jsonl"))]
    groups = compare(runs, default_group_by(runs))
    rows = list(csv.DictReader(io.StringIO(to_csv(groups))))
    by_run = {r.label: r.config for g in groups for r in g.runs}
    assert {row["goal_reward"] for row in rows} == {"10.0", "5.0"}
    for row in rows:
        config = by_run[row["run"]]
        for f in dataclasses.fields(SessionConfig):
            value = getattr(config, f.name)
            expected = layout_name(value) if f.name == "layout" else "" if value is None else str(value)
            assert row[f.name] == expected, f.name
        assert row["group"].endswith(f"goal_reward {config.goal_reward}")


# --- grouping, and saying so -------------------------------------------------------------------------


def test_compare_says_which_settings_split_its_columns_and_which_it_pools(two_goal_rewards, tmp_path):
    split = json.loads(cli("compare", str(two_goal_rewards), "--format", "json", cwd=tmp_path).stdout)
    assert split["group_by"] == ["algo", "mode", "teacher", "goal_reward"] and split["pooled"] == []
    md = cli("compare", str(two_goal_rewards), "--format", "md", cwd=tmp_path).stdout
    assert ("Columns: runs grouped by algo, mode, teacher, goal_reward; the runs of a column share every other "
            "setting (seed, preset, name and cell_size aside).") in md
    asked = ("compare", str(two_goal_rewards), "--group-by", "algo,mode,teacher")
    pooled = json.loads(cli(*asked, "--format", "json", cwd=tmp_path).stdout)
    assert [g["n"] for g in pooled["groups"]] == [4] and pooled["pooled"] == ["goal_reward"]
    table = cli(*asked, "--no-charts", cwd=tmp_path)
    assert "the runs of a column differ in goal_reward too" in table.stdout


def test_a_setting_that_follows_from_the_algorithm_splits_no_column_and_names_none():
    runs, _ = sweep([SessionConfig(**{**PRESETS[name], "episodes": 2}) for name in ("paper-q", "paper-sarsa")], [0, 1])
    assert runs[0].config.epsilon != runs[2].config.epsilon
    assert default_group_by(runs) == ("algo", "mode", "teacher")
    changed = dataclasses.replace(runs[1], config=runs[1].config.replace(epsilon=0.5))
    assert default_group_by([runs[0], changed, *runs[2:]]) == ("algo", "mode", "teacher", "epsilon")


def test_a_sweep_groups_as_compare_does_says_so_and_its_rows_have_a_source(tmp_path):
    done = cli("sweep", "--algo", "q", "sarsa", "--seeds", "2", "--episodes", "3", "--no-progress", "--format", "csv",
               "-o", "s.csv", "--episodes-csv", "e.csv", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    for name in ("s.csv", "e.csv"):
        rows = read_csv(tmp_path / name)
        assert {row["source"] for row in rows} == {"sweep (no log)"}
        assert column_type([row["source"] for row in rows]) == TEXT
    doc = json.loads(cli("sweep", "--algo", "q", "sarsa", "--mode", "replace", "veto", "--seeds", "2", "--episodes",
                         "3", "--no-progress", "--format", "json", cwd=tmp_path).stdout)
    assert doc["group_by"] == ["algo", "mode", "teacher"] and doc["pooled"] == []
    assert len(doc["groups"]) == 4


# --- the per-episode CSV -----------------------------------------------------------------------------


def test_the_episodes_csv_has_a_typed_row_for_every_episode_of_every_run(two_goal_rewards, tmp_path):
    from tui_irl.session.records import RECORDS

    done = cli("compare", str(two_goal_rewards), "--episodes-csv", "out/episodes.csv", "--format", "csv",
               cwd=tmp_path)
    assert done.returncode == 0 and "wrote out/episodes.csv" in done.stderr, done.stderr
    rows = read_csv(tmp_path / "out" / "episodes.csv")
    logs = {str(p): read_log(p) for p in sorted(two_goal_rewards.glob("*.jsonl"))}
    assert len(rows) == sum(len(log.episodes) for log in logs.values())
    assert {row["source"] for row in rows} == set(logs)
    fields = [name for name in RECORDS["episode"].fields if name != "type"]
    configs = [f.name for f in dataclasses.fields(SessionConfig)]
    for source, log in logs.items():
        mine = [row for row in rows if row["source"] == source]
        assert [row["run"] for row in mine] == [log.path.stem] * len(log.episodes)
        for row, rec in zip(mine, log.episodes, strict=True):
            got = {name: row["episode_epsilon" if name == "epsilon" else name] for name in fields}
            assert got == {name: repr(rec[name]) if isinstance(rec[name], float) else str(rec[name])
                           for name in fields}
            assert float(row["goal_reward"]) == log.config.goal_reward and int(row["seed"]) == log.config.seed
            assert set(configs) <= set(row)
    types = {name: column_type([row[name] for row in rows]) for name in rows[0]}
    assert {name: types[name] for name in ("group", "run", "source", "outcome")} == dict.fromkeys(
        ("group", "run", "source", "outcome"), TEXT)
    assert (types["episode"], types["steps"], types["env_reward"]) == (WHOLE, WHOLE, REAL)
    for name in configs:
        if name not in ("name", "preset"):  # unset in these logs: empty
            assert types[name] == config_type(name), name


def test_the_sweeps_episodes_csv_is_its_logs_episodes_csv(tmp_path):
    args = ("sweep", "--teacher", "none", "oracle", "--seeds", "2", "--seed-start", "7", "--episodes", "4",
            "--alpha", "0.5", "--no-progress", "--no-charts")
    assert cli(*args, "--episodes-csv", "vectorised.csv", cwd=tmp_path).returncode == 0
    logged = cli(*args, "--logs", "--sessions-dir", "runs", "--episodes-csv", "logged.csv", cwd=tmp_path)
    assert logged.returncode == 0, logged.stderr
    vectorised, from_logs = read_csv(tmp_path / "vectorised.csv"), read_csv(tmp_path / "logged.csv")
    assert len(vectorised) == 2 * 2 * 4
    assert {row["source"] for row in from_logs} == {str(Path("runs") / p.name) for p in (tmp_path / "runs").iterdir()}
    drop = ("run", "source")  # a sweep's run is named after its settings, a logged one after its file
    assert [{k: v for k, v in row.items() if k not in drop} for row in vectorised] == \
        [{k: v for k, v in row.items() if k not in drop} for row in from_logs]


def test_texts_from_a_log_are_text_in_both_csvs_and_never_a_formula(two_goal_rewards, tmp_path):
    folder = tmp_path / "logs"
    folder.mkdir()
    source = sorted(two_goal_rewards.glob("*.jsonl"))[0]
    evil = folder / "=HYPERLINK(1)\x1b[2J.jsonl"
    shutil.copy(source, evil)
    odd = os.fsencode(folder) + b"/-bad\xff.jsonl"  # a name that is not UTF-8
    shutil.copy(source, odd)
    done = cli("compare", str(folder), "--format", "csv", "-o", "c.csv", "--episodes-csv", "e.csv", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    for name in ("c.csv", "e.csv"):
        data = (tmp_path / name).read_bytes()
        assert b"\x1b" not in data
        rows = read_csv(tmp_path / name)
        assert {row["run"] for row in rows} == {"'=HYPERLINK(1)\\x1b[2J", "'-bad\\xff"}
        assert {row["source"] for row in rows} == {f"{folder}/=HYPERLINK(1)\\x1b[2J.jsonl", f"{folder}/-bad\\xff.jsonl"}
    md = cli("compare", str(folder), "--group-by", "session", "--format", "md", "-o", "c.md", cwd=tmp_path)
    assert md.returncode == 0, md.stderr
    assert "(-bad\\xff)" in (tmp_path / "c.md").read_text(encoding="utf-8")


@pytest.mark.parametrize(("extra", "message"), [
    (["--format", "csv", "-o", "same.csv", "--episodes-csv", "./same.csv"],
     "-o and --episodes-csv name the same file, same.csv"),
    (["--episodes-csv", "taken.csv"], "taken.csv exists already; add --force to replace it"),
    (["--episodes-csv", "/dev/full"], "/dev/full exists and is a device, not a file"),
    (["--episodes-csv", "taken.csv/e.csv"], "cannot write taken.csv/e.csv: Not a directory"),
], ids=["same-file", "exists", "device", "file-as-folder"])
def test_the_episodes_csv_is_refused_in_one_line_and_nothing_is_lost(two_goal_rewards, tmp_path, extra, message):
    (tmp_path / "taken.csv").write_text("keep\n")
    done = cli("compare", str(two_goal_rewards), "--no-charts", *extra, cwd=tmp_path)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith(f"tui-irl: error: {message}"), line
    assert (tmp_path / "taken.csv").read_text() == "keep\n"
    assert not (tmp_path / "same.csv").exists()


def test_the_episodes_csv_with_force_replaces_the_file_whole(two_goal_rewards, tmp_path):
    (tmp_path / "e.csv").write_text("old\n")
    done = cli("compare", str(two_goal_rewards), "--no-charts", "--episodes-csv", "e.csv", "--force", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    rows = read_csv(tmp_path / "e.csv")
    assert len(rows) == 4 * 4 and [p.name for p in tmp_path.iterdir()] == ["e.csv"]


# --- the atomic write, in chunks -----------------------------------------------------------------------


def test_the_atomic_write_takes_chunks_and_a_failing_one_leaves_nothing(tmp_path):
    from tui_irl.base.atomic import write_atomic

    write_atomic(tmp_path / "a.csv", (part for part in (b"one,", b"two\n")))
    assert (tmp_path / "a.csv").read_bytes() == b"one,two\n"

    def broken():
        yield b"half"
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        write_atomic(tmp_path / "b.csv", broken())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]


@pytest.mark.parametrize("option", ["-o", "--episodes-csv"])
def test_a_sweep_refuses_a_file_it_would_not_replace_before_it_trains(tmp_path, option):
    (tmp_path / "taken.csv").write_text("keep\n")
    done = cli("sweep", "--seeds", "2", "--episodes", "3", "--no-progress", "--format", "csv", option, "taken.csv",
               cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["tui-irl: error: taken.csv exists already; add --force to replace it"]
    assert (tmp_path / "taken.csv").read_text() == "keep\n"  # and no "N runs: …" line: nothing was trained
