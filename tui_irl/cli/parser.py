"""The ``tui-irl`` command line's parser: every subcommand's options, declared here only.

The options of a session's configuration come from its declaration
(:class:`~tui_irl.session.config.SessionConfig`); the rest are written out below. Kept quick to
import (nothing but argparse and the declarations): ``tui-irl --help`` builds this parser.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from tui_irl.base.version import __version__
from tui_irl.cli.options import Parser, check_text_options, number, parser_actions
from tui_irl.session import config
from tui_irl.web.pages import ID_PARAM

SUBCOMMANDS = ("train", "replay", "sessions", "compare", "export", "sweep", "study", "serve", "window")
"""The subcommands (``tui_irl.cli.main`` runs each from its own module)."""
DEFAULT_PORT = 8000
DEFAULT_MAX_SESSIONS = 8
SERVER_OPTIONS = ("host", "port", "max_sessions")

SELECTIONS = ("people", "simulated", "all")
"""``study report --participants`` (``study_report.SELECTIONS``; not imported: scipy stays unloaded for --help)."""
CORRECTIONS = ("holm", "bonferroni", "none")
"""``study report --correction`` (``inference.CORRECTIONS``)."""
EPISODES_CSV_HELP = ("also write every run's episodes to FILE, one CSV row each with the run's configuration "
                     "(long, for pandas and rliable)")



def build_parser() -> Parser:
    top = Parser(
        prog="tui-irl",
        description="A terminal laboratory for interactive reinforcement learning. "
        "With no subcommand, runs 'train'.",
    )
    top.add_argument("-V", "--version", action="version", version=f"tui-irl {__version__}")
    sub = top.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)

    train = sub.add_parser(
        "train", help="train an agent: in the terminal app, or --headless with a teacher",
        description="Train a tabular agent on the warehouse grid. Options left out come from the "
        "preset (default: paper-q, or paper-sarsa with --algo sarsa).",
    )
    _agent_options(train, many=False)
    g = train.add_argument_group("session")
    g.add_argument("--seed", type=number("seed"), metavar="N",
                   help="random seed (default: a fresh one, recorded in the log)")
    g.add_argument("--name", help="a label for the session, added to its log file name")
    g.add_argument("--sessions-dir", metavar="DIR", help="where logs go (default: $TUI_IRL_SESSIONS or ./sessions)")
    g.add_argument("--no-log", action="store_true", help="keep no session log")
    g.add_argument("--headless", action="store_true", help="no app: run the teacher to the end and print a summary")
    g.add_argument("--no-progress", action="store_true", help="with --headless: no progress bar")
    g.add_argument("--format", choices=("text", "json"), default="text",
                   help="with --headless: the summary as text (default) or as one JSON document for scripts")
    g.add_argument("--window", action="store_true", help="open the pygame window beside the app (w toggles it)")

    replay = sub.add_parser(
        "replay", help="replay a recorded session in the app, verify it, or summarise it",
        description="Open a recorded session in the replay screen (play, step both ways, jump, "
        "branch into a new live session). --verify rebuilds it and checks every step bit for bit "
        "(exit 0 identical; 1 a difference, a broken hash chain included; 2 a log it cannot read); "
        "--headless prints its summary.",
    )
    replay.add_argument("log", metavar="LOG", help="a session log (.jsonl)")
    replay.add_argument("--verify", action="store_true", help="rebuild the session and check every record")
    replay.add_argument("--headless", action="store_true",
                        help="print the session's summary (no app; also what happens without a terminal)")
    replay.add_argument("--format", choices=("text", "json"), default="text",
                        help="with --verify or --headless: text (default) or one JSON document for scripts")
    replay.add_argument("--sessions-dir", metavar="DIR", help="where a branch's log goes (default: as train)")
    replay.add_argument("--window", action="store_true", help="open the pygame window beside the replay")

    window = sub.add_parser(
        "window", help="save a picture of a logged state (as the pygame window draws it)",
        description="Save a PNG of a session's state after a given number of frames (step and undo "
        "records; default: the end), drawn as the pygame window draws it — for reports.",
    )
    window.add_argument("log", metavar="LOG", help="a session log (.jsonl)")
    window.add_argument("--snapshot", metavar="FILE.png", required=True, help="the PNG file to write")
    window.add_argument("--frame", type=number("frame"), metavar="N",
                        help="the state after N frames (default: the end)")
    window.add_argument("--cell-size", type=number("cell_size"), metavar="PX",
                        help="pixels per cell (default: the log's, 100)")
    window.add_argument("--heat", action="store_true", help="draw V(s) as a heat map and the greedy policy")
    window.add_argument("--force", action="store_true", help="replace the file if it exists")

    compare = sub.add_parser(
        "compare", aliases=["export"], help="compare sessions: the study's Table 2 with statistics, files, figures",
        description="Compare recorded sessions. Sessions that share every setting but the seed form a "
        "group (--group-by chooses); each group is a column with mean ± std, a 95 %% interval and, "
        "from 5 runs, the interquartile mean.",
    )
    compare.add_argument("logs", nargs="+", metavar="LOG", help="session logs, or folders of them")
    compare.add_argument("--format", choices=("table", "csv", "json", "md"), default="table",
                         help="table (the terminal, with charts; default), csv, json or md")
    compare.add_argument("-o", "--output", metavar="FILE", help="write csv/json/md to FILE (default: stdout)")
    compare.add_argument("--figures", metavar="DIR", help="write the figures (PNG and SVG) into DIR")
    compare.add_argument("--episodes-csv", metavar="FILE", help=EPISODES_CSV_HELP)
    compare.add_argument("--group-by", metavar="FIELDS",
                         help="comma-separated configuration fields (default: algo, mode, teacher and every "
                         "other setting in which the sessions differ), or session")
    compare.add_argument("--seed", type=number("bootstrap_seed"), metavar="N", default=0,
                         help="seed of the bootstrap (default 0)")
    compare.add_argument("--no-charts", action="store_true", help="with --format table: the table only")
    compare.add_argument("--force", action="store_true", help="replace output files that exist")

    sweep = sub.add_parser(
        "sweep", help="train every algorithm × mode × teacher for many seeds and compare them",
        description="Train every combination for every seed, headless and vectorised (all seeds "
        "of a combination advance together in numpy), and compare them as compare does. With "
        "--logs each run is trained by the one-session loop instead and keeps a log that replays.",
    )
    _agent_options(sweep, many=True)
    g = sweep.add_argument_group("sweep")
    g.add_argument("--seeds", type=number("seeds"), default=10, metavar="N", help="seeds per combination (default 10)")
    g.add_argument("--seed-start", type=number("seed_start"), default=0, metavar="N", help="the first seed (default 0)")
    g.add_argument("--format", choices=("table", "csv", "json", "md"), default="table",
                   help="the comparison: table (default), csv, json or md")
    g.add_argument("-o", "--output", metavar="FILE", help="write the comparison (csv/json/md) to FILE")
    g.add_argument("--figures", metavar="DIR", help="write the figures (PNG and SVG) into DIR")
    g.add_argument("--episodes-csv", metavar="FILE", help=EPISODES_CSV_HELP)
    g.add_argument("--logs", action="store_true", help="keep a session log per run (the one-session loop)")
    g.add_argument("--sessions-dir", metavar="DIR", help="where --logs go (default: $TUI_IRL_SESSIONS or ./sessions)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--no-charts", action="store_true", help="with --format table: the table only")
    g.add_argument("--force", action="store_true", help="replace output files that exist")

    add_serve_parser(sub, _agent_options)

    sessions = sub.add_parser("sessions", help="list the recorded sessions",
                              description="List the session logs in the sessions folder.")
    sessions.add_argument("--sessions-dir", metavar="DIR", help="the folder (default: $TUI_IRL_SESSIONS or ./sessions)")
    sessions.add_argument("--format", choices=("table", "json"), default="table",
                          help="table (default; one line per log when not on a terminal) or json for scripts")

    add_study_parser(sub, Parser, config.TEACHER_HELP)
    return check_text_options(top)


def _agent_options(parser: argparse.ArgumentParser, *, many: bool) -> None:
    """The options of a session's configuration, and the layout's.

    One option per tunable field of the configuration's declaration
    (:class:`~tui_irl.session.config.SessionConfig`); with ``many``, the fields a sweep takes
    several values of take lists.
    """
    groups = {name: parser.add_argument_group(name) for name in ("agent", "feedback", "warehouse")}
    groups["agent"].add_argument("--preset", choices=tuple(config.PRESETS),
                                 help="paper-q / paper-sarsa: the reference study's Table 1; fast: learns in a "
                                 "few dozen episodes")
    for f, s in config.declared():
        if not s.tunable:
            continue
        flags = ("--" + f.name.replace("_", "-"), *s.aliases)
        kind: dict = {"choices": s.choices} if s.choices else {"metavar": s.metavar}
        if s.bounds is not None:
            kind["type"] = number(f.name)
        if many and s.many:
            groups[s.group].add_argument(*flags, dest=f.name, nargs="+", default=[f.default], **kind,
                                         help=f"{s.help}; several make a run each (default {f.default})")
        else:
            told = "" if "default" in s.help else f" ({_default(f.name, f.default)})"
            groups[s.group].add_argument(*flags, dest=f.name, **kind, help=s.help + told)
    g = groups["warehouse"]
    g.add_argument("--layout", metavar="NAME|FILE",
                   help="a built-in layout (paper, shelves-6x6, aisle-5x8) or a layout file")
    g.add_argument("--size", metavar="N|RxC", help="grid size (Table 1: 4)")
    g.add_argument("--goal", metavar="R,C", help="the task cell (Table 1: 2,2)")
    g.add_argument("--hazards", nargs="*", metavar="R,C",
                   help="hazard cells (Table 1: 1,2 3,2); give none for no hazards")
    g.add_argument("--shelves", nargs="*", metavar="R,C", help="shelf cells that block movement")
    g.add_argument("--start", metavar="R,C|random", help="a fixed start cell (default: random each episode)")


def _default(name: str, default: object) -> str:
    """Where an option left out takes its value from, for its help."""
    paper = [config.PRESETS[p].get(name) for p in ("paper-q", "paper-sarsa")]
    if None in paper:
        return f"default {default}"
    if isinstance(default, str):
        return "default: the preset's"
    q, sarsa = paper
    return f"Table 1: {q}" if q == sarsa else f"Table 1: {q} Q, {sarsa} SARSA"


def add_server_options(parser: argparse.ArgumentParser) -> None:
    """``--host``, ``--port`` and ``--max-sessions`` (``tui-irl serve`` and ``tui-irl study serve``)."""
    g = parser.add_argument_group("server")
    g.add_argument("--host", default="127.0.0.1",
                   help="the address to listen on (default 127.0.0.1: this machine only; 0.0.0.0: every network)")
    g.add_argument("--port", type=number("port"), default=DEFAULT_PORT, metavar="N",
                   help=f"the port (default {DEFAULT_PORT}; 0: any free one)")
    g.add_argument("--max-sessions", type=number("max_sessions"), default=DEFAULT_MAX_SESSIONS, metavar="N",
                   help="sessions at once; the next visitor is told the server is full "
                   f"(default {DEFAULT_MAX_SESSIONS})")


def add_serve_parser(sub, agent_options: Callable[..., None]) -> None:
    """The ``serve`` subcommand: the server's options and the train options it passes on."""
    serve = sub.add_parser(
        "serve", help="serve the training app to web browsers: every visitor trains their own session",
        description="Serve the training app over HTTP (textual-serve). Every browser that opens the "
        "page runs its own session, with its own log in the sessions folder; the train options "
        "apply to every session (each gets a fresh seed unless --seed is given).",
    )
    add_server_options(serve)
    agent_options(serve, many=False)
    g = serve.add_argument_group("session")
    g.add_argument("--seed", type=number("seed"), metavar="N",
                   help="the same seed for every session (default: a fresh one each)")
    g.add_argument("--name", help="a label for the sessions, added to their log file names")
    g.add_argument("--sessions-dir", metavar="DIR", help="where logs go (default: $TUI_IRL_SESSIONS or ./sessions)")
    # The options that make a train command line again.
    serve.set_defaults(train_actions=[a for a in parser_actions(serve)
                                      if a.option_strings and a.dest not in (*SERVER_OPTIONS, "help")])


def add_study_parser(sub, parser_class: type, teacher_help: str) -> None:
    """Add ``study`` with its three actions to the subparsers ``sub``."""
    study = sub.add_parser(
        "study", help="human-subject studies: run participants through a protocol, status, report",
        description="Run a study: participants do every condition of a protocol (TOML) in a "
        "counterbalanced order, with a questionnaire after each; see docs/how-to/studies.md.",
    )
    actions = study.add_subparsers(dest="study_command", metavar="ACTION", parser_class=parser_class, required=True)
    run = actions.add_parser("run", help="run one participant (in the app, or --headless with a teacher)",
                             description="Run a participant through the protocol: consent, instructions, "
                             "practice, the conditions in this participant's order with a questionnaire after "
                             "each. A participant who stopped half-way resumes at the first unfinished condition.")
    run.add_argument("protocol", metavar="PROTOCOL", help="the protocol file (.toml)")
    run.add_argument("--participant", required=True, metavar="ID", help="the participant's id (letters, digits, . _ -)")
    run.add_argument("--studies-dir", metavar="DIR", help="where studies go (default: $TUI_IRL_STUDIES or ./studies)")
    run.add_argument("--headless", action="store_true",
                     help="a simulated participant: no app, the teacher decides, questionnaires stay empty")
    run.add_argument("--teacher", metavar="SPEC", help="with --headless: the simulated teacher of every condition "
                     "(default: each condition's own); " + teacher_help + "; model:PATH plays a recorded person")
    run.add_argument("--seed", type=number("seed"), metavar="N",
                     help="seed of the first session; the session at position i gets N+i (default: fresh seeds)")
    run.add_argument("--force", action="store_true",
                     help="go on although the protocol changed after participants started")
    run.add_argument("--no-progress", action="store_true", help="with --headless: no progress bar")
    run.add_argument("--query", action="append", default=[], metavar="NAME=VALUE",
                     help="a parameter of the address the participant came with (study serve passes them on), "
                     "recorded with the time in the participant's progress file; may be repeated")

    status = actions.add_parser("status", help="who has done which condition",
                                description="Per participant: which conditions are done, interrupted, to do. "
                                "The table fits the terminal's width: where the full names do not fit, conditions "
                                "are lettered with a key below, and past that each participant's conditions are "
                                "listed one per line.")
    status.add_argument("folder", metavar="STUDY_DIR", help="a study's folder (STUDIES_DIR/<study name>)")
    status.add_argument("--format", choices=("table", "json"), default="table",
                        help="table (the terminal; default) or json (one document for scripts)")

    report = actions.add_parser(
        "report", help="the study's report: conditions compared within participants",
        description="Per condition, the Table 2 metrics and human effort across participants (mean, sd, a "
        "95 % t-interval); with more than two conditions, the Friedman test across them; paired comparisons of "
        "every pair of conditions (mean difference with its interval, Wilcoxon signed-rank and paired t "
        "p-values, corrected over the pairs, Cohen's d_z with its interval); order effects with the Friedman "
        "test across positions; questionnaire answers. Interrupted and practice sessions are listed, not "
        "analysed.")
    report.add_argument("folder", metavar="STUDY_DIR", help="a study's folder (STUDIES_DIR/<study name>)")
    report.add_argument("--format", choices=("table", "csv", "json", "md"), default="table",
                        help="table (the terminal; default), csv, json or md")
    report.add_argument("-o", "--output", metavar="FILE", help="write csv/json/md to FILE (default: stdout)")
    report.add_argument("--figures", metavar="DIR", help="write the figures (PNG and SVG) into DIR")
    report.add_argument("--participants", choices=SELECTIONS,
                        help="who is analysed: people (participants in the app), simulated (study run --headless) "
                        "or all; default: the people, or the simulated participants of a study without any person")
    report.add_argument("--correction", choices=CORRECTIONS, default="holm",
                        help="of the pairwise p-values over the pairs of each metric: holm (default), "
                        "bonferroni or none")
    report.add_argument("--force", action="store_true", help="replace output files that exist")

    export = actions.add_parser(
        "export", help="every session analysed as one long table (CSV) for R, statsmodels, JASP or SPSS",
        description="A row per participant × condition × metric, and per questionnaire answer: participant, "
        "simulated, condition, position, metric, value, the answer's check and question, the session's seed, "
        "log and every configuration field. The sessions are those the report analyses; see "
        "docs/how-to/studies.md, 'The report'.")
    export.add_argument("folder", metavar="STUDY_DIR", help="a study's folder (STUDIES_DIR/<study name>)")
    export.add_argument("-o", "--output", metavar="FILE", help="write the CSV to FILE (default: stdout)")
    export.add_argument("--participants", choices=SELECTIONS,
                        help="who is exported: people, simulated or all; default: as the report (the people, "
                        "or the simulated participants of a study without any person)")
    export.add_argument("--force", action="store_true", help="replace FILE if it exists")

    _add_study_serve(actions)


def _add_study_serve(actions) -> None:
    """``study serve`` among the ``study`` actions."""
    serve = actions.add_parser(
        "serve", help="serve the study to web browsers: every visitor is a participant",
        description="Serve the study over HTTP (textual-serve): a visitor enters a participant id (or opens "
        "the address with ?participant=ID) and follows the study as 'study run' would take them through it. "
        "A participant runs in one place at a time; one who left half-way resumes on the next visit. The "
        "address's other parameters are recorded in the participant's progress file, and the console says "
        "what each participant does.")
    serve.add_argument("protocol", metavar="PROTOCOL", help="the protocol file (.toml)")
    serve.add_argument("--studies-dir", metavar="DIR", help="where studies go (default: $TUI_IRL_STUDIES or ./studies)")
    serve.add_argument("--force", action="store_true",
                       help="go on although the protocol changed after participants started")
    serve.add_argument("--id-param", metavar="NAME", default=ID_PARAM,
                       help="the parameter of the address that holds the participant id, e.g. PROLIFIC_PID "
                       f"or workerId (default: {ID_PARAM})")
    add_server_options(serve)
