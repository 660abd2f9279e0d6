"""Time of ``study report`` against ``compare`` on the same logs: a study of many participants.

Run:  python benchmarks/bench_study_report.py [--participants N] [--conditions K] [--episodes E] [--rounds R]

A study of ``--participants`` people (registered through the study API, a teacher deciding)
doing ``--conditions`` conditions of ``--episodes`` episodes each is written to a temporary
folder. Then, in this one process and in interleaved rounds (the machine is shared and noisy, so
only ratios measured side by side mean much), each command runs on it through ``tui_irl.cli.main.main``
with its output thrown away:

* compare — ``tui-irl compare LOG …`` on every analysed log of the study, ``--format md``;
* report md / report json — ``tui-irl study report STUDY_DIR --format md`` (``json``);
* report all formats — ``build_report`` once, then the Markdown, JSON and CSV of it.

The medians of the rounds and their ratios to compare are printed.

Target (issue "The study report's statistics", part 3): the report of 100 participants × 4
conditions in under 5× the time of compare on the same logs.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

from tui_irl.analysis.study_report import build_report, to_csv, to_json, to_markdown
from tui_irl.cli.main import main as cli
from tui_irl.session import Session, open_log
from tui_irl.session.study import Study, load_protocol

TARGET = 5.0


def protocol(k: int, episodes: int) -> str:
    """A latin-square protocol of ``k`` conditions (the algorithms and ε in turn), one question."""
    text = '[study]\nname = "bench"\norder = "latin"\ninstructions = "Teach the robot."\n\n'
    for i in range(k):
        text += (f'[[conditions]]\nname = "c{i + 1}"\npreset = "fast"\nalgo = "{("q", "sarsa")[i % 2]}"\n'
                 f"epsilon = {0.2 + 0.1 * i:.1f}\nepisodes = {episodes}\nmax_steps = 20\n\n")
    return text + '[[questions]]\ntext = "How well?"\nscale = [1, 7]\n'


def make_study(root: Path, participants: int, k: int, episodes: int) -> tuple[Path, list[str]]:
    """The study folder and its analysed logs: every participant through every condition."""
    path = root / "bench.toml"
    path.write_text(protocol(k, episodes))
    study = Study(load_protocol(path), root / "studies")
    logs = []
    for i in range(participants):
        with study.participant(f"p{i:03d}") as person:
            person.begin()
            while (item := person.next_item()) is not None:
                kind, entry = item
                if kind == "questions":
                    person.answer(entry, [1 + (i + entry["position"]) % 7])
                    continue
                config, header = person.start(entry, seed=i * 10 + entry["position"], teacher="noisy:0.2")
                writer = open_log(config, person.folder, study=header)
                person.running(entry, writer.path)
                session = Session(config, sink=writer, undo_depth=0)
                while not session.finished:
                    session.teacher_step()
                session.close()
                person.complete(entry, config.seed)
                logs.append(str(writer.path))
    return root / "studies" / "bench", logs


def timed(run) -> float:
    """Seconds ``run()`` takes, its standard output thrown away."""
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        status = run()
    elapsed = time.perf_counter() - start
    if status not in (None, 0):
        raise SystemExit(f"exit status {status}")
    return elapsed


def all_formats(folder: Path) -> None:
    rep = build_report(folder)
    for write in (to_markdown, to_json, to_csv):
        write(rep)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--participants", type=int, default=100, help="participants (people)")
    parser.add_argument("--conditions", type=int, default=4, help="conditions each participant does")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per condition")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median reported)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        folder, logs = make_study(Path(tmp), args.participants, args.conditions, args.episodes)
        print(f"{args.participants} participants x {args.conditions} conditions x {args.episodes} episodes: "
              f"{len(logs)} logs written in {time.perf_counter() - start:.1f} s; {args.rounds} rounds, medians",
              file=sys.stderr)
        runs = {
            "compare": lambda: cli(["compare", *logs, "--format", "md"]),
            "report md": lambda: cli(["study", "report", str(folder), "--format", "md"]),
            "report json": lambda: cli(["study", "report", str(folder), "--format", "json"]),
            "report all formats": lambda: all_formats(folder),
        }
        times: dict[str, list[float]] = {name: [] for name in runs}
        for _ in range(args.rounds):
            for name, run in runs.items():
                times[name].append(timed(run))
    base = statistics.median(times["compare"])
    print(f"{args.participants} participants x {args.conditions} conditions x {args.episodes} episodes "
          f"({len(logs)} logs), {args.rounds} rounds, medians")
    print(f"{'command':<20} {'seconds':>9} {'ratio':>8}  target")
    for name, values in times.items():
        t = statistics.median(values)
        ratio = t / base
        target = "" if name == "compare" else f"  < {TARGET:.0f}x  {'met' if ratio < TARGET else 'NOT met'}"
        print(f"{name:<20} {t:>9.2f} {ratio:>7.2f}x{target}")


if __name__ == "__main__":
    main()
