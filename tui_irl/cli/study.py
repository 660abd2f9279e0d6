"""``tui-irl study run|status|report|export|serve``: participants through a protocol, and its report.

Its options are declared in :mod:`tui_irl.cli.parser`; :func:`study` runs the action. The study
model is :mod:`tui_irl.session.study`, the report
:mod:`tui_irl.analysis.study_report`, the participant's screens :mod:`tui_irl.app.study`.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import secrets
import sys
from pathlib import Path

from rich import box
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, TaskID, TextColumn
from rich.table import Table

from tui_irl.analysis.export import write_atomic
from tui_irl.analysis.study_export import to_long_csv
from tui_irl.app.term import console, natural_width, plain, progress_bar
from tui_irl.base.errors import UserError
from tui_irl.base.textsafe import shown
from tui_irl.cli.headless import INTERRUPTED, stop_signals, teach_to_end
from tui_irl.cli.jsonout import write_json
from tui_irl.cli.serve import check_server_options
from tui_irl.session.log import read_log
from tui_irl.session.loop import Session
from tui_irl.session.study import Study, StudyError, check_folder, check_query, load_protocol, study_status
from tui_irl.session.teachers import load_teacher_spec
from tui_irl.session.writer import open_log
from tui_irl.web import study as web_study
from tui_irl.web.messages import served


def study(args: argparse.Namespace) -> int:
    """Run ``tui-irl study ACTION``."""
    _check_folders(args)
    if args.study_command == "run":
        return run(args)
    if args.study_command == "status":
        return status(args)
    if args.study_command == "serve":
        check_server_options(args)
        return web_study.serve_study(args)
    if args.study_command == "export":
        return export(args)
    return report(args)


def _check_folders(args: argparse.Namespace) -> None:
    """The folder given (``--studies-dir``, ``$TUI_IRL_STUDIES`` or ``STUDY_DIR``) must be able to be one.

    Raises:
        StudyError: naming the option and the path (too long, a file, a device).
    """
    if getattr(args, "folder", None) is not None:
        check_folder(args.folder, "STUDY_DIR")
    if hasattr(args, "studies_dir"):
        if args.studies_dir:
            check_folder(args.studies_dir, "--studies-dir")
        elif os.environ.get("TUI_IRL_STUDIES"):
            check_folder(os.environ["TUI_IRL_STUDIES"], "$TUI_IRL_STUDIES")


def _open(args: argparse.Namespace):
    protocol = load_protocol(args.protocol)
    if args.seed is not None and args.seed < 0:
        raise UserError(f"--seed must be at least 0, not {args.seed}")
    if args.teacher is not None:
        if not args.headless:
            raise UserError("--teacher needs --headless (in the app the participant decides)")

        load_teacher_spec(args.teacher)  # a bad spec or model path fails before anything is recorded
    return protocol, Study(protocol, args.studies_dir, force=args.force)


def seed_for(args: argparse.Namespace, entry: dict) -> int:
    """The seed of an entry's session: ``--seed`` plus its position, else a fresh one."""
    return args.seed + entry["position"] if args.seed is not None else secrets.randbelow(2**31)


def run(args: argparse.Namespace) -> int:
    """``tui-irl study run``: one participant, headless or in the app."""
    protocol, study_ = _open(args)
    query = _query(args.query)  # before the participant is locked: a bad parameter records nothing
    if not args.headless and not (sys.stdout.isatty() and sys.stdin.isatty()) and not served():
        raise UserError("a participant needs a terminal; use --headless for a simulated participant")
    with study_.participant(args.participant) as person:
        for log in person.recovered:
            print(f"tui-irl: {args.participant}: {shown(log)} was interrupted; it is kept, left out of the "
                  "analysis, and its condition runs again", file=sys.stderr)
        if person.finished:
            print(f"participant {args.participant} has finished study {protocol.name} already; nothing new "
                  f"is recorded (see tui-irl study status {shown(study_.folder)})")
            return 0
        person.visited(query)
        if args.headless:
            return _run_headless(args, person)
        from tui_irl.app.study import run_study_app  # start-up time: Textual loads only when the app opens

        return run_study_app(person, lambda entry: seed_for(args, entry))


def _query(given: list[str]) -> dict[str, str]:
    """``--query NAME=VALUE`` options as the parameters to record.

    Raises:
        StudyError: for one without ``=``, or parameters that :func:`~tui_irl.session.study.check_query` refuses.
    """
    pairs = []
    for item in given:
        name, equals, value = item.partition("=")
        if not equals:
            raise StudyError(f"--query must be NAME=VALUE, not {shown(item[:80])!r}")
        pairs.append((name, value))
    try:
        return check_query(pairs)
    except StudyError as exc:
        raise StudyError(f"--query: {exc}") from None



def _run_headless(args: argparse.Namespace, person) -> int:
    """A simulated participant: each condition's teacher decides; a stop signal sets the condition aside.

    Returns:
        0, or :data:`~tui_irl.cli.headless.INTERRUPTED` (130) after a stop signal, whichever it was.
    """
    person.begin(simulated=True)
    err = console(stderr=True)
    with stop_signals() as stop:
        while (item := person.next_item()) is not None:
            kind, entry = item
            if kind == "questions":  # a simulated participant answers nothing
                person.answer(entry, [None] * len(person.study.protocol.questions))
                continue
            position, k = person.progress(entry)
            label = "practice" if position == 0 else f"condition {position} of {k}"
            if stop:  # came between two conditions: the next one does not start
                print(f"interrupted before {label}; `study run` resumes there", file=sys.stderr)
                return INTERRUPTED
            seed = seed_for(args, entry)
            config, header = person.start(entry, seed=seed, teacher=args.teacher)
            writer = open_log(config, person.folder, study=header)
            person.running(entry, writer.path)
            session = Session(config, sink=writer, undo_depth=0)
            title = f"[bold]{label}[/] {escape(shown(entry['condition']))}"
            try:
                with progress_bar(TextColumn(title), BarColumn(), MofNCompleteColumn(), TextColumn("episodes"),
                                  console=err, enabled=not args.no_progress) as bar:
                    task = bar.add_task("run", total=config.episodes)

                    def advanced(done: int, task: TaskID = task) -> None:
                        bar.update(task, completed=done)

                    reason = teach_to_end(session, stop, advanced)
            except UserError as exc:  # the log cannot be written (a full disk): stopped, as by a signal
                raise UserError(f"{exc}{_set_aside(person, entry, session)}") from None
            except BaseException:  # a crash keeps its traceback; its condition is set aside all the same
                _set_aside(person, entry, session)
                raise
            if reason == "interrupted":
                person.interrupt(entry)
                print(f"interrupted in {label}; the log is kept and set aside, and `study run` resumes here",
                      file=sys.stderr)  # one line, however narrow the terminal
                return INTERRUPTED
            person.complete(entry, seed)
            episodes = read_log(writer.path).episodes
            success = sum(e["outcome"] == "goal" for e in episodes) / max(1, len(episodes))
            print(shown(f"{person.id}: {label}: {entry['condition']}: {len(episodes)} episodes, success "
                        f"{100 * success:.0f} %, log {writer.path}"))
    print(shown(f"participant {person.id} finished study {person.study.protocol.name} "
                f"(order: {', '.join(person.order)})"))
    return 0


def _set_aside(person, entry: dict, session) -> str:
    """Close a session that cannot go on and set its condition aside, as an interrupt does.

    Returns:
        What became of the condition, for the end of the error's line.
    """
    with contextlib.suppress(Exception):  # the log's own failure is the one reported
        session.close("error")
    try:
        person.interrupt(entry, "error")
    except StudyError as exc:
        return f"; {exc} as well, so the next `study run` sets the condition aside"
    return "; the log is kept and set aside, and `study run` resumes at this condition"


def status(args: argparse.Namespace) -> int:
    """``tui-irl study status``: per participant, done / interrupted / to do, as a table or JSON."""
    rows = study_status(args.folder)
    if args.format == "json":
        write_json(status_document(args.folder, rows))
        return 0

    out = console()
    if not rows:
        out.print(plain(f"no participants in {args.folder} yet"))
        return 0
    names = _condition_names(rows)
    plural = "s" if len(rows) != 1 else ""
    title = f"Study {Path(args.folder).name}: {len(rows)} participant{plural}"
    if _fits(out, table := _status_table(rows, names, title)):
        out.print(table)
    elif _fits(out, _status_table(rows, names, title, short=True, participant_width=_NARROWEST_ID)):
        out.print(_status_table(rows, names, title, short=True))
        for line in _status_key(rows, names):
            out.print(plain(line))
    else:
        out.print(plain(title))
        for r in rows:
            out.print(plain(f"{r['index'] + 1}. {r['participant']} ({_kind(r)}): {_state(r)}, "
                            f"{r['interrupted']} interrupted"))
            if r["practice"] is not None:
                out.print(plain(f"   practice: {r['practice']}"))
            for position, (name, state) in enumerate(r["conditions"].items(), start=1):
                out.print(plain(f"   {position}. {name}: {state}"))
    done = sum(1 for r in rows if r["finished"])
    simulated = sum(1 for r in rows if r["simulated"])
    people = len(rows) - simulated
    out.print(f"{done} of {len(rows)} finished; {people} {'person' if people == 1 else 'people'}, {simulated} "
              "simulated (study run --headless)")
    return 0


_SHORT_STATES = {"interrupted": "intr", "running": "run", "questionnaire": "quest"}
"""How the lettered table writes the states longer than ``to do`` (the key below says it)."""
_NARROWEST_ID = 12
"""The lettered table is used while it leaves the participant's id this many columns (it wraps)."""


def _condition_names(rows: list[dict]) -> list[str]:
    """Every condition of the study, in the order the participants first list them."""
    names: list[str] = []
    for r in rows:
        names += [c for c in r["conditions"] if c not in names]
    return names


def _kind(row: dict) -> str:
    return "simulated" if row["simulated"] else "person"


def _state(row: dict) -> str:
    return "running now" if row["running"] else ("finished" if row["finished"] else "unfinished")


def _letter(i: int) -> str:
    """The ``i``-th condition's letter: A to Z, then AA, AB and so on."""
    text = ""
    i += 1
    while i:
        i, rest = divmod(i - 1, 26)
        text = chr(ord("A") + rest) + text
    return text


def _fits(out, table) -> bool:
    """Whether the table, nothing in it folded, fits the console's width."""
    return natural_width(out, table) <= out.width


def _status_table(rows: list[dict], names: list[str], title: str, *, short: bool = False,
                  participant_width: int | None = None):
    """The status as a table: full names, or (``short``) conditions lettered and long states cut.

    In the short table the participant's id wraps (at ``participant_width`` columns, if given);
    every other column keeps its text whole.
    """
    letters = {n: _letter(i) if short else n for i, n in enumerate(names)}
    short_state = (lambda s: _SHORT_STATES.get(s, s)) if short else (lambda s: s)
    practice = any(r["practice"] is not None for r in rows)
    table = Table(title=plain(title), title_justify="left", header_style="bold", box=box.SIMPLE_HEAD,
                  pad_edge=False)
    headers = ["#", "participant", "kind", "order", *(["prac" if short else "practice"] if practice else []),
               *letters.values(), "intr" if short else "interrupted", "state"]
    for col in headers:
        if col == "participant":
            table.add_column(plain(col), overflow="fold", max_width=participant_width)
        else:
            table.add_column(plain(col), no_wrap=col != "order" or short, overflow="fold",
                             min_width=len(col) if col != "order" else None)
    for r in rows:
        cells = [str(r["index"] + 1), r["participant"], "sim" if short and r["simulated"] else _kind(r),
                 (" " if short else " → ").join(letters.get(n, n) for n in r["order"])]
        if practice:
            cells.append(short_state(r["practice"] or "—"))
        cells += [short_state(r["conditions"].get(n, "—")) for n in names]
        cells += [str(r["interrupted"]), _state(r)]
        table.add_row(*(plain(cell) for cell in cells))
    return table


def _status_key(rows: list[dict], names: list[str]) -> tuple[str, str]:
    """What the short table's letters and abbreviations stand for: the conditions, the rest."""
    key = "Conditions: " + ", ".join(f"{_letter(i)} = {n}" for i, n in enumerate(names)) + "."
    states = {s for r in rows for s in (r["practice"], *r["conditions"].values())}
    meanings = {"interrupted": "intr = interrupted (under intr: how many times)", "running": "run = running",
                "questionnaire": "quest = done, questionnaire to answer"}
    used = [meanings[s] for s in meanings if s in states]
    if not any(s in states for s in meanings):
        used.append("intr = times interrupted")
    if any(r["simulated"] for r in rows):
        used.append("sim = simulated")
    if any(r["practice"] is not None for r in rows):
        used.append("prac = practice")
    return key, f"{'; '.join(used)}."


def status_document(folder: str, rows: list[dict]) -> dict:
    """``study status --format json``: the study and, per participant in order of arrival, its state.

    Keys: ``study`` (the folder's name), ``folder``, ``conditions`` (every condition, as the
    table's columns), ``participants`` (each with ``participant``, ``index`` (the table's # less
    one), ``simulated``, ``order``, ``practice`` (its state, or None without practice),
    ``conditions`` (condition: ``done``, ``interrupted``, ``to do``, ``running`` or
    ``questionnaire``), ``interrupted`` (how many sessions were) and ``state`` (``finished``,
    ``unfinished`` or ``running``)), and the counts ``finished``, ``people`` and ``simulated``.
    """
    simulated = sum(1 for r in rows if r["simulated"])
    return {
        "study": Path(folder).name,
        "folder": str(folder),
        "conditions": _condition_names(rows),
        "participants": [{"participant": r["participant"], "index": r["index"], "simulated": r["simulated"],
                          "order": list(r["order"]), "practice": r["practice"], "conditions": dict(r["conditions"]),
                          "interrupted": r["interrupted"], "state": "running" if r["running"] else _state(r)}
                         for r in rows],
        "finished": sum(1 for r in rows if r["finished"]),
        "people": len(rows) - simulated,
        "simulated": simulated,
    }


def report_tables(rep) -> list:
    """The report's sections as rich tables (every string shown as text)."""
    from tui_irl.analysis.study_report import sections  # start-up time: scipy loads only for the report

    tables = []
    for title, headers, rows, notes in sections(rep):
        table = Table(title=plain(title), title_justify="left", header_style="bold", box=box.SIMPLE_HEAD,
                      pad_edge=False, caption=plain("\n".join(notes)) if notes else None, caption_justify="left")
        for i, h in enumerate(headers):
            table.add_column(plain(h), justify="left" if i == 0 else "right", overflow="fold")
        for r in rows:
            table.add_row(*(plain(cell) for cell in r))
        if not rows:
            table.add_row(*(plain("—") for _ in headers))
        tables.append(table)
    return tables


def report(args: argparse.Namespace) -> int:
    """``tui-irl study report``: the study's report as a table, CSV, JSON or Markdown."""
    from tui_irl.analysis.study_report import (  # start-up time: scipy loads only for the report
        build_report,
        to_csv,
        to_json,
        to_markdown,
    )

    if args.output and args.format == "table":
        raise UserError("-o needs --format csv, json or md")
    rep = build_report(args.folder, participants=args.participants, correction=args.correction)
    _warn(rep)
    if args.figures:
        from tui_irl.analysis.study_report import write_figures  # start-up time: scipy loads only for the report

        written = write_figures(rep, args.figures, force=args.force)
        print(f"figures: {len(written)} files in {shown(args.figures)}", file=sys.stderr)
    if args.format == "table":
        out = console()
        for table in report_tables(rep):
            out.print(table)
        return 0
    _write(args, {"csv": to_csv, "json": to_json, "md": to_markdown}[args.format](rep))
    return 0


def _warn(rep) -> None:
    """The report's warnings on stderr, one line each."""
    for warning in rep.warnings:
        print(f"tui-irl: warning: {shown(warning)}", file=sys.stderr)


def _write(args: argparse.Namespace, text: str) -> None:
    """``text`` into ``-o FILE`` (atomically, not over a file without ``--force``), else to stdout."""
    if args.output:
        write_atomic(Path(args.output), text.encode(), force=args.force)
        print(f"wrote {shown(args.output)}", file=sys.stderr)
    else:
        sys.stdout.write(text)


def export(args: argparse.Namespace) -> int:
    """``tui-irl study export``: the long table of every session analysed, as CSV."""
    from tui_irl.analysis.study_report import build_report  # start-up time: scipy loads only for the report

    rep = build_report(args.folder, participants=args.participants)
    _warn(rep)
    _write(args, to_long_csv(rep))
    return 0
