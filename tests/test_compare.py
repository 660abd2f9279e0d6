"""Comparing sessions: statistics, grouping, the export formats, figures and the command."""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tui_irl.analysis.compare import ROWS, compare, parse_group_by, run_from_log
from tui_irl.analysis.export import to_csv, to_json, to_markdown, write_atomic
from tui_irl.analysis.stats import bootstrap_ci, describe, iqm
from tui_irl.base.errors import UserError
from tui_irl.session import SessionConfig, read_log

from conftest import run_logged


def test_iqm_cuts_a_quarter_from_each_end():
    assert iqm([1, 2, 3, 4, 100, -100, 5, 6]) == pytest.approx(np.mean([2, 3, 4, 5]))  # n=8: cut 2 and 2
    assert iqm([10, 1, 2, 3, 4]) == pytest.approx(np.mean([2, 3, 4]))  # n=5: cut 1 and 1
    with pytest.raises(ValueError):
        iqm([])


def test_bootstrap_ci_is_seeded_and_covers_the_mean():
    values = np.random.default_rng(4).normal(3.0, 1.0, size=40)
    a = bootstrap_ci(values, seed=7)
    assert a == bootstrap_ci(values, seed=7)
    assert a != bootstrap_ci(values, seed=8)
    assert a[0] < values.mean() < a[1]
    # the 95 % interval of a mean is about 2 * 1.96 * sd / sqrt(n) wide
    assert (a[1] - a[0]) == pytest.approx(2 * 1.96 * values.std(ddof=1) / np.sqrt(40), rel=0.2)
    assert bootstrap_ci([5.0]) == (5.0, 5.0)


def test_one_run_has_no_interval():
    st = describe([5.0])
    assert (st.n, st.mean, st.std) == (1, 5.0, 0.0)
    assert (st.interval, st.ci_low, st.ci_high) == (None, None, None)
    assert st.as_dict()["interval"] is None and st.as_dict()["ci_low"] is None


@pytest.mark.parametrize("n", [2, 3, 12, 29])
def test_below_30_runs_the_interval_is_the_t_interval(n):
    from scipy import stats

    x = np.random.default_rng(n).normal(0.5, 0.1, size=n)
    st = describe(x)
    assert st.interval == "t"
    expected = stats.t.interval(0.95, n - 1, loc=x.mean(), scale=stats.sem(x))
    assert (st.ci_low, st.ci_high) == pytest.approx(expected, rel=1e-12)
    if n == 2:  # not the range of the two values, as a percentile bootstrap gives
        assert st.ci_low < x.min() and st.ci_high > x.max()
        assert bootstrap_ci(x) == pytest.approx((x.min(), x.max()))


@pytest.mark.parametrize("n", [30, 31, 100])
def test_from_30_runs_the_interval_is_the_seeded_bootstrap(n):
    x = np.random.default_rng(n).normal(0.5, 0.1, size=n)
    st = describe(x, seed=4)
    assert st.interval == "bootstrap"
    assert (st.ci_low, st.ci_high) == bootstrap_ci(x, seed=4)


def test_describe_gives_the_iqm_only_from_five_runs():
    assert describe([1.0, 2.0, 3.0, 4.0]).iqm is None
    st = describe([1.0, 2.0, 3.0, 4.0, 5.0])
    assert (st.n, st.mean, st.iqm) == (5, 3.0, 3.0)
    assert st.std == pytest.approx(np.std([1, 2, 3, 4, 5], ddof=1))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Nine logged sessions: Q-learning with the oracle (5 seeds) and without a teacher (4)."""
    folder = tmp_path_factory.mktemp("sessions")
    paths = []
    for seed in range(5):
        paths.append(run_logged(SessionConfig(teacher="oracle", alpha=0.5, episodes=15, seed=seed), folder))
    for seed in range(4):
        paths.append(run_logged(SessionConfig(teacher="none", alpha=0.5, episodes=15, seed=seed), folder))
    return folder, [run_from_log(read_log(p)) for p in paths]


def test_runs_group_by_algorithm_mode_and_teacher(runs):
    _, all_runs = runs
    groups = compare(all_runs)
    assert [g.label for g in groups] == ["Q-learning · replace · oracle", "Q-learning · replace · none"]
    assert [g.n for g in groups] == [5, 4]
    oracle = groups[0]
    values = [r.metrics.success_rate for r in oracle.runs]
    st = oracle.stats["success_rate"]
    assert st.mean == pytest.approx(np.mean(values)) and st.iqm is not None
    assert groups[1].stats["success_rate"].iqm is None  # 4 runs
    assert groups[1].stats["mean_response_ms"] is None  # nobody decided by hand
    assert groups[1].stats["feedback"].mean == 0


def test_grouping_choices(runs):
    _, all_runs = runs
    assert len(compare(all_runs, ())) == 9  # one column per session
    assert len(compare(all_runs, ("algo",))) == 1
    assert parse_group_by("session") == () and parse_group_by(None) == ("algo", "mode", "teacher")
    with pytest.raises(UserError, match="cannot group by 'colour'"):
        parse_group_by("algo,colour")


def test_csv_is_tidy_one_row_per_run_and_metric(runs):
    _, all_runs = runs
    rows = list(csv.DictReader(io.StringIO(to_csv(compare(all_runs)))))
    assert len(rows) == 9 * len(ROWS)
    first = [r for r in rows if r["run"] == all_runs[0].label]
    assert {r["metric"] for r in first} == {name for name, _, _ in ROWS}
    success = next(r for r in first if r["metric"] == "success_rate")
    assert float(success["value"]) == all_runs[0].metrics.success_rate
    assert next(r for r in first if r["metric"] == "mean_response_ms")["value"] == ""


def test_json_carries_numbers_and_configurations(runs):
    _, all_runs = runs
    doc = json.loads(to_json(compare(all_runs), group_by=("algo", "mode", "teacher"), seed=3))
    assert doc["bootstrap"]["seed"] == 3 and doc["group_by"] == ["algo", "mode", "teacher"]
    g = doc["groups"][0]
    assert g["n"] == 5
    assert set(g["stats"]["avg_steps"]) == {"n", "mean", "std", "interval", "ci_low", "ci_high", "iqm"}
    assert g["stats"]["avg_steps"]["interval"] == "t"
    assert SessionConfig.from_dict(g["runs"][0]["config"]) == all_runs[0].config
    assert g["runs"][0]["steps_per_episode"] == all_runs[0].metrics.steps_per_episode


def test_markdown_has_a_column_per_group_and_the_iqm(runs):
    _, all_runs = runs
    md = to_markdown(compare(all_runs))
    header = md.splitlines()[0]
    assert "oracle (n=5, t-interval)" in header and "none (n=4, t-interval)" in header
    assert "| Success rate |" in md and "| IQM |" in md and "±" in md


def test_write_atomic_never_overwrites_without_force(tmp_path):
    target = tmp_path / "out.csv"
    write_atomic(target, b"first")
    with pytest.raises(UserError, match="exists already; add --force"):
        write_atomic(target, b"second")
    assert target.read_bytes() == b"first"
    write_atomic(target, b"second", force=True)
    assert target.read_bytes() == b"second"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]  # no temporary file left behind


def test_figures_are_written_as_png_and_svg(runs, tmp_path):
    from tui_irl.analysis.figures import NAMES, write_figures

    _, all_runs = runs
    written = write_figures(compare(all_runs), tmp_path / "figs")
    assert sorted(p.name for p in written) == sorted(f"{n}.{e}" for n in NAMES for e in ("png", "svg"))
    for p in written:
        data = p.read_bytes()
        assert data.startswith(b"\x89PNG") if p.suffix == ".png" else b"<svg" in data[:2000]
    svg = (tmp_path / "figs" / "steps_per_episode.svg").read_text()
    assert "episode" in svg and "oracle (n=5)" in svg  # labelled axis and legend
    with pytest.raises(UserError, match="exists already"):
        write_figures(compare(all_runs), tmp_path / "figs")


def test_figures_without_matplotlib_name_the_extra(runs, tmp_path):
    _, all_runs = runs
    code = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "from tui_irl.base.errors import UserError\n"
        "from tui_irl.analysis.figures import write_figures\n"
        "try:\n    write_figures([], sys.argv[1])\n"
        "except UserError as e:\n    print(e)\n"
    )
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert "pip install 'tui-irl[figures]'" in done.stdout


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "TUI_IRL_SESSIONS"}
    return subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env={**env, "COLUMNS": "140"},
                          capture_output=True, text=True, timeout=120)


def test_the_compare_command(runs, tmp_path):
    folder, _ = runs
    done = cli("compare", str(folder), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "Success rate" in done.stdout and "Steps per episode" in done.stdout  # table and charts
    assert "(n=5, t-interval)" in done.stdout and "t-interval below 30 runs" in done.stdout
    done = cli("compare", str(folder), "--format", "json", "-o", "c.json", "--figures", "figs", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    sizes = {g["label"]: g["n"] for g in json.loads((tmp_path / "c.json").read_text())["groups"]}
    assert sizes == {"Q-learning · replace · oracle": 5, "Q-learning · replace · none": 4}
    assert (tmp_path / "figs" / "metrics.png").exists()
    again = cli("compare", str(folder), "--format", "json", "-o", "c.json", cwd=tmp_path)
    assert again.returncode == 2 and "exists already; add --force" in again.stderr
    forced = cli("compare", str(folder), "--format", "md", "-o", "c.json", "--force", cwd=tmp_path)
    assert forced.returncode == 0 and "| Metric |" in (tmp_path / "c.json").read_text()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["compare", "missing.jsonl"], "missing.jsonl: cannot read"),
        (["compare", "empty"], "no session logs (.jsonl) in empty"),
        (["compare", "broken.jsonl"], "broken.jsonl:1: not a tui-irl session log"),
        (["compare", "ok.jsonl", "--group-by", "colour"], "cannot group by 'colour'"),
        (["compare", "ok.jsonl", "-o", "x.txt"], "-o needs --format csv, json or md"),
    ],
)
def test_compare_refuses_bad_input_in_one_line(runs, tmp_path, args, message):
    folder, _ = runs
    (tmp_path / "empty").mkdir()
    (tmp_path / "broken.jsonl").write_text("hello\n")
    (tmp_path / "ok.jsonl").write_bytes(next(folder.glob("*.jsonl")).read_bytes())
    done = cli(*args, cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


def test_compare_accepts_a_crash_cut_log_with_a_warning(runs, tmp_path):
    folder, _ = runs
    data = next(folder.glob("*.jsonl")).read_bytes()
    (tmp_path / "cut.jsonl").write_bytes(data[: len(data) - 40])
    done = cli("compare", "cut.jsonl", "--format", "csv", cwd=tmp_path)
    assert done.returncode == 0
    assert "warning" in done.stderr and "incomplete" in done.stderr


def test_the_sweep_command(tmp_path):
    done = cli("sweep", "--algo", "q", "sarsa", "--teacher", "oracle", "noisy:0.2", "--seeds", "20",
               "--preset", "fast", "--episodes", "15", "--format", "json", "-o", "sweep.json",
               "--no-progress", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "80 runs: 4 combinations × 20 seeds at" in done.stderr
    doc = json.loads((tmp_path / "sweep.json").read_text())
    labels = {g["label"]: g["n"] for g in doc["groups"]}
    assert labels == {"Q-learning · replace · oracle": 20, "Q-learning · replace · noisy:0.2": 20,
                      "SARSA · replace · oracle": 20, "SARSA · replace · noisy:0.2": 20}
    runs = doc["groups"][0]["runs"]
    assert [r["config"]["seed"] for r in runs] == list(range(20))
    assert all(len(r["steps_per_episode"]) == 15 for r in runs)


def test_a_sweep_with_logs_keeps_a_replayable_log_per_run(tmp_path):
    from tui_irl.session import verify

    done = cli("sweep", "--teacher", "oracle", "--seeds", "3", "--seed-start", "5", "--episodes", "4",
               "--logs", "--sessions-dir", "runs", "--format", "csv", "--no-progress", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    logs = sorted((tmp_path / "runs").glob("*.jsonl"))
    assert [read_log(p).config.seed for p in logs] == [5, 6, 7]
    assert all(verify(read_log(p)).ok for p in logs)
    rows = list(csv.DictReader(io.StringIO(done.stdout)))
    assert {r["source"] for r in rows} == {str(Path("runs") / p.name) for p in logs}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["sweep", "--seeds", "0"], "--seeds: must be at least 1, not 0"),
        (["sweep", "--teacher", "oracle", "wizard"], "unknown teacher 'wizard'"),
        (["sweep", "--algo", "dqn"], "invalid choice: 'dqn'"),
        (["sweep", "--seeds", "2", "-o", "x.csv"], "-o needs --format csv, json or md"),
    ],
)
def test_sweep_refuses_bad_input_in_one_line(tmp_path, args, message):
    done = cli(*args, cwd=tmp_path)
    assert done.returncode == 2 and message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


def test_a_log_with_no_finished_episode_is_left_out(runs, tmp_path):
    from tui_irl.session import Session, open_log

    folder, _ = runs
    config = SessionConfig(episodes=5, seed=1)
    writer = open_log(config, tmp_path)
    session = Session(config, sink=writer)
    session.feedback("accept")
    session.close("quit")
    done = cli("compare", str(writer.path), str(next(folder.glob("*.jsonl"))), "--format", "csv", cwd=tmp_path)
    assert done.returncode == 0 and "no finished episode; left out" in done.stderr
    assert writer.path.stem not in done.stdout
    alone = cli("compare", str(writer.path), cwd=tmp_path)
    assert alone.returncode == 2 and "none of the logs has a finished episode" in alone.stderr


@pytest.fixture(scope="module")
def two_alphas(tmp_path_factory):
    """Two seeds each of α = 0.001 and α = 0.5, named apart, and a preset named on one."""
    folder = tmp_path_factory.mktemp("alphas")
    for seed in range(2):
        run_logged(SessionConfig(alpha=0.001, episodes=6, seed=seed, name=f"slow{seed}", preset="paper-q"), folder)
        run_logged(SessionConfig(alpha=0.5, episodes=6, seed=seed, name=f"fast{seed}"), folder)
    return folder, [run_from_log(read_log(p)) for p in sorted(folder.glob("*.jsonl"))]


def test_the_default_grouping_splits_on_every_setting_that_differs(two_alphas):
    from tui_irl.analysis.compare import default_group_by

    _, runs = two_alphas
    group_by = default_group_by(runs)
    assert group_by == ("algo", "mode", "teacher", "alpha")  # not on seed, name or preset
    groups = compare(runs, group_by)
    assert sorted(g.label for g in groups) == ["Q-learning · replace · none · alpha 0.001",
                                               "Q-learning · replace · none · alpha 0.5"]
    for g in groups:
        assert g.n == 2 and len({r.config.alpha for r in g.runs}) == 1
    alike = [r for r in runs if r.config.alpha == 0.5]
    assert default_group_by(alike) == ("algo", "mode", "teacher") and len(compare(alike, default_group_by(alike))) == 1


def test_settings_that_differ_only_in_how_they_are_written_are_one_setting(two_alphas):
    import dataclasses

    from tui_irl.analysis.compare import default_group_by

    _, runs = two_alphas
    base = [r for r in runs if r.config.alpha == 0.5]
    zero = dataclasses.replace(base[0], config=base[0].config.replace(step_reward=-0.0, alpha=1))
    one = dataclasses.replace(base[1], config=base[1].config.replace(step_reward=0.0, alpha=1.0))
    assert default_group_by([zero, one]) == ("algo", "mode", "teacher")


def test_the_compare_command_groups_by_every_setting_that_differs(two_alphas, tmp_path):
    folder, _ = two_alphas
    done = cli("compare", str(folder), "--format", "json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["group_by"] == ["algo", "mode", "teacher", "alpha"]
    assert {g["label"]: g["n"] for g in doc["groups"]} == {"Q-learning · replace · none · alpha 0.001": 2,
                                                            "Q-learning · replace · none · alpha 0.5": 2}
    pooled = json.loads(cli("compare", str(folder), "--group-by", "algo,mode,teacher", "--format", "json",
                            cwd=tmp_path).stdout)
    assert [g["n"] for g in pooled["groups"]] == [4]  # asked for: pooled


@pytest.fixture
def branched(tmp_path):
    """A finished session and a branch of it from its step 20, finished too, in one folder."""
    from tui_irl.session.replay import branch

    folder = tmp_path / "logs"
    parent = read_log(run_logged(SessionConfig(teacher="oracle", alpha=0.5, episodes=5, seed=1), folder))
    session, writer = branch(parent, 20, folder)
    while not session.finished:
        session.teacher_step()
    session.close()
    return folder, parent.path, writer.path


def test_a_branch_compared_with_its_parent_is_warned_about(branched, tmp_path):
    from tui_irl.analysis.compare import branch_warnings

    folder, parent, child = branched
    runs = [run_from_log(read_log(p)) for p in (parent, child)]
    (warning,) = branch_warnings(runs)
    assert warning == (f"{child.stem} is a branch of {parent.stem} from its step 20: the episodes before "
                       "that are in both logs and count twice")
    assert branch_warnings(runs[1:]) == [] and branch_warnings(runs[:1]) == []  # no parent, no warning
    done = cli("compare", str(folder), "--format", "csv", cwd=tmp_path)
    assert done.returncode == 0 and f"tui-irl: warning: {warning}\n" == done.stderr


def test_the_branch_warning_finds_a_parent_moved_with_it(branched, tmp_path):
    folder, parent, child = branched
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    for p in (parent, child):
        (moved / p.name).write_bytes(p.read_bytes())
    done = cli("compare", "elsewhere", "--format", "md", cwd=tmp_path)
    assert done.returncode == 0 and f"{child.stem} is a branch of {parent.stem}" in done.stderr
