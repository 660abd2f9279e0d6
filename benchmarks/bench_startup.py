"""Start-up of the app's first usable screen against a bare Textual app, launched alternately.

Run:  python benchmarks/bench_startup.py [--launches N] [--size WxH]

Both programs start in a fresh pseudo-terminal of the given size (``bench_app.PtyApp``: the real
terminal driver, TERM=xterm-256color, a reader thread stamping every chunk of output):

* the bare app — a Textual ``App`` with a ``Static`` and a ``Footer`` (one binding, ``q`` quit),
  written to a temporary file and run with the same Python; usable once the output holds the
  Static's text and the footer's ``quit``.
* tui-irl — ``python -m tui_irl train --seed 1 --teacher none`` (the default paper-q preset);
  usable once the output holds the footer's ``accept`` and ``quit``, the status bar's ``step 0``
  and the grid's corner ``┌``: the person can read the proposal and press a key.

The time is from spawning the process (Python's start-up included) until that text arrived;
beside it the CPU time the process had used by then (``/proc/PID/task/*/schedstat``), which a
busy machine disturbs less. Both load compiled bytecode, as an installed package does
(a temporary ``PYTHONPYCACHEPREFIX`` that the warm-up launches fill, even where
``PYTHONDONTWRITEBYTECODE`` is set), not every source file compiled again. The launches
alternate (bare, tui-irl, bare, …) so both see the
same machine load; the medians and their ratios are printed. Target (issue "Fit the
ecosystem", part 5): time ratio ≤ 1.5.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_app import CORNER, PtyApp  # noqa: E402

BARE_APP = '''
from textual.app import App
from textual.widgets import Footer, Static


class Bare(App):
    BINDINGS = [("q", "quit", "quit")]

    def compose(self):
        yield Static("bare textual app")
        yield Footer()


Bare().run()
'''
TARGET = 1.5


def launch(argv: list[str] | None, texts: tuple[bytes, ...], cols: int, rows: int,
           folder: Path) -> tuple[float, float]:
    """Seconds from spawning the program until every one of ``texts`` arrived, and the CPU
    seconds the program's process had used when they had (read right after)."""
    with PtyApp(cols, rows, folder, argv=argv, pycache=folder.parent / "pycache") as app:
        wall = app.wait_text(*texts, timeout=20.0) - app.started
        return wall, app.cpu_ns() / 1e9


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--launches", type=int, default=9, help="launches of each program (medians reported)")
    parser.add_argument("--size", default="120x40", help="terminal size WxH")
    args = parser.parse_args()
    cols, rows = (int(v) for v in args.size.lower().split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        script = root / "bare_app.py"
        script.write_text(BARE_APP)
        bare_argv = [sys.executable, str(script)]
        launch(bare_argv, (b"bare textual app", b"quit"), cols, rows, root / "warm")  # fill the OS file cache
        launch(None, (b"accept", b"quit", b"step 0", CORNER), cols, rows, root / "warm")
        bare, app = [], []
        for i in range(args.launches):
            bare.append(launch(bare_argv, (b"bare textual app", b"quit"), cols, rows, root / f"bare{i}"))
            app.append(launch(None, (b"accept", b"quit", b"step 0", CORNER), cols, rows, root / f"app{i}"))
    print(f"terminal {cols}x{rows}, {args.launches} alternate launches each, Python {sys.version.split()[0]}")
    for k, what in ((0, "time to the screen"), (1, "CPU time of the process by then")):
        b = statistics.median(r[k] for r in bare)
        a = statistics.median(r[k] for r in app)
        print(f"{what}: bare Textual app (Static + Footer) {b * 1000:.0f} ms, tui-irl train {a * 1000:.0f} ms "
              f"(medians); ratio {a / b:.2f}x  (target <= {TARGET}x: {'met' if a / b <= TARGET else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
