"""``tui-irl sweep``: every algorithm × mode × teacher for every seed, then the comparison."""

from __future__ import annotations

import argparse
import itertools
import sys

from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

from tui_irl.analysis.compare import Run, compare, default_group_by, run_from_log
from tui_irl.analysis.sweep import agent_steps_per_second, combinations, sweep_bytes
from tui_irl.analysis.sweep import sweep as run_sweep
from tui_irl.app.term import console, progress_bar
from tui_irl.base.errors import UserError
from tui_irl.base.limits import MAX_SEED, MAX_SWEEP_BYTES
from tui_irl.base.textsafe import shown
from tui_irl.cli.common import overrides, warn_unreachable
from tui_irl.cli.compare import check_outputs, emit
from tui_irl.cli.headless import INTERRUPTED, stop_signals, teach_to_end
from tui_irl.session.config import default_preset, preset_values
from tui_irl.session.log import read_log
from tui_irl.session.loop import Session
from tui_irl.session.teachers import load_teacher_spec
from tui_irl.session.writer import open_log


def sweep(args: argparse.Namespace) -> int:
    """``tui-irl sweep``: every algorithm × mode × teacher for every seed, then the comparison."""
    if args.seed_start + args.seeds - 1 > MAX_SEED:
        raise UserError(f"--seed-start {args.seed_start} with --seeds {args.seeds} goes past the largest "
                        f"seed, {MAX_SEED}")
    check_outputs(args)
    base = overrides(args, skip=("algo", "mode", "teacher", "name"))
    configs = combinations(base, args.algo, args.mode, args.teacher,
                           lambda algo: preset_values(args.preset or default_preset(algo)))
    for teacher in dict.fromkeys(args.teacher):  # a model teacher's logs, before any run starts
        load_teacher_spec(teacher)
    _check_sweep_memory(configs, args.seeds)
    warn_unreachable(configs[0].layout)
    seeds = list(range(args.seed_start, args.seed_start + args.seeds))
    err = console(stderr=True)
    with progress_bar(TextColumn("[bold]sweep[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("episodes"),
                      TimeElapsedColumn(), console=err, enabled=not args.no_progress) as bar:
        task = bar.add_task("sweep", total=sum(len(seeds) * c.episodes for c in configs))
        report = lambda n: bar.update(task, completed=n)  # noqa: E731
        interrupted = None
        if args.logs:
            runs, interrupted = _sweep_with_logs(configs, seeds, args.sessions_dir, report)
            rate = None
        else:
            runs, batches = run_sweep(configs, seeds, progress=report)
            rate = agent_steps_per_second(batches)
    if interrupted:
        print(f"tui-irl: {interrupted}", file=sys.stderr)
        return INTERRUPTED
    where = f" at {rate:,.0f} agent-steps/s" if rate else ", one log per run"
    err.print(f"{len(runs)} runs: {len(configs)} combinations × {len(seeds)} seeds{where}")
    group_by = default_group_by(runs)  # every setting in which the runs differ splits them, as compare does
    groups = compare(runs, group_by)
    return emit(groups, args, group_by, f"Sweep of {len(seeds)} seeds per combination", seed=0)


def _check_sweep_memory(configs, n_seeds: int) -> None:
    """Refuse a sweep whose memory would exceed :data:`~tui_irl.base.limits.MAX_SWEEP_BYTES`."""
    need = sweep_bytes(configs, n_seeds)
    if need > MAX_SWEEP_BYTES:
        raise UserError(f"a sweep of {len(configs)} combinations × {n_seeds} seeds × {configs[0].episodes} "
                        f"episodes would need about {need / 2**30:.1f} GiB of memory, more than the "
                        f"{MAX_SWEEP_BYTES / 2**30:.0f} GiB limit; use fewer seeds or episodes")


def _sweep_with_logs(configs, seeds, sessions_dir, report) -> tuple[list[Run], str | None]:
    """Each run by the one-session loop, with its own log (which replays and verifies).

    A stop signal ends the run under way at its next step, its log closed with reason
    ``interrupted``, and starts no other (as ``train --headless`` stops).

    Returns:
        The runs, and what was interrupted (None if nothing was).
    """
    runs: list[Run] = []
    done = 0
    total = len(configs) * len(seeds)
    with stop_signals() as stop:
        for number, (config, seed) in enumerate(itertools.product(configs, seeds), start=1):
            finished = f"; the {len(runs)} finished before {'it is' if len(runs) == 1 else 'are'} complete"
            if stop:  # between two runs
                return runs, f"interrupted before run {number} of {total}{finished}"
            c = config.replace(seed=seed)
            writer = open_log(c, sessions_dir)
            session = Session(c, sink=writer, undo_depth=0)

            def advanced(n: int, before: int = done) -> None:
                report(before + n)

            if teach_to_end(session, stop, advanced) == "interrupted":
                return runs, (f"interrupted in run {number} of {total} after {session.step_count} steps and "
                              f"{len(session.episodes)} episodes; its log {shown(writer.path)} is closed"
                              f"{finished if runs else ''}")
            runs.append(run_from_log(read_log(writer.path)))
            done += c.episodes
            report(done)
    return runs, None
