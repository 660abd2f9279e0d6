"""Start-up, CPU, terminal bytes, auto-run rate and key latency of the Textual app in a pseudo-terminal.

Run:  python benchmarks/bench_app.py [--size WxH] [--launches N] [--steps N] [--auto-seconds S]

Every measurement starts ``python -m tui_irl train --seed 1 --teacher none --episodes 1000000
--sessions-dir DIR`` (the default paper-q config) in a fresh pseudo-terminal of the given size
(set with ``TIOCSWINSZ`` before the start; TERM=xterm-256color, COLORTERM=truecolor; the slave
is the app's controlling terminal, stdin, stdout and stderr). A reader thread drains the master
all the time and stamps every chunk with the time it arrived, so the app never blocks on a full
terminal and a text's arrival time is that of the chunk that completed it. Nothing answers the
app's terminal queries (as a terminal without those features would not).

* first screen — from spawning the app until the output holds the status text ``step 0`` and
  the grid's corner ``┌``; the median of ``--launches`` launches. Python's start-up is included.
* CPU per step — ``a`` accepts the waiting proposal, then the output must be quiet for
  ``--quiet-ms``; the app process's CPU time (``/proc/PID/task/*/schedstat``, summed over its
  threads; the log-writer child process is not counted) from sending one key to sending the next.
  The windows are contiguous, so a chart redraw that comes on the chart timer after the quiet
  gap is counted in the next step, and idle work (timers) in the gap is counted too; the idle
  CPU rate is printed for scale.
* bytes per step — what the master read in the same windows. An episode end redraws the
  charts, so those steps are large; the target is on the median.
* auto-run rate — a fresh app, ``>`` up to 5000/s, ``space`` to start, ``--auto-seconds`` later
  ``space`` to stop; decisions/s = step records in the log (read a second later, once the log's
  batched writes are in the file) / the time between the two keys. The app's CPU share over the run is
  printed beside it.
* key latency — in the same app, auto-running at 5000/s, ``]`` and ``[`` alternately (reward
  size 1 → 2 → 1 …); from writing the key until the output holds the new ``reward ±<size>``
  of the status line.

Targets (issue "Textual app"): first screen ≤ 400 ms; CPU per step ≤ 6 ms and bytes per step
≤ 6 KB (medians, at 120x40 with the charts on); auto-run ≥ 200 decisions/s; key latency during
auto-run ≤ 50 ms.
"""

from __future__ import annotations

import argparse
import bisect
import fcntl
import itertools
import json
import os
import re
import statistics
import struct
import subprocess
import sys
import tempfile
import termios
import threading
import time
from pathlib import Path

from tui_irl.app.controller import DEFAULT_SPEED, SPEEDS

CORNER = "┌".encode()
OVERLAP = 256
"""Bytes searched again when new output arrives: longer than any text waited for."""


class Hang(RuntimeError):
    """The app did not produce the expected output in time."""


def _controlling_tty() -> None:
    """In the child, after ``setsid``: make its stdin (the pty slave) the controlling terminal."""
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


def cpu_ns(pid: int) -> int:
    """CPU run time of process ``pid`` in ns, summed over its threads (first field of schedstat)."""
    total = 0
    task_dir = f"/proc/{pid}/task"
    for tid in os.listdir(task_dir):
        try:
            with open(f"{task_dir}/{tid}/schedstat") as f:
                total += int(f.read().split()[0])
        except (FileNotFoundError, ProcessLookupError):
            pass  # the thread ended between listing and reading
    return total


class PtyApp:
    """The app running in a pseudo-terminal of ``cols`` x ``rows``, its output drained by a thread.

    Use as a context manager: leaving it quits the app with ``q`` (killing it if it does not end).
    ``argv`` runs another program in the same terminal instead (``bench_startup.py``'s bare app).
    ``pycache`` is a folder for the programs' bytecode (``PYTHONPYCACHEPREFIX``, written even if
    ``PYTHONDONTWRITEBYTECODE`` is set): launches after the first load compiled modules, as from
    an installed package, instead of compiling every source file again.
    """

    def __init__(self, cols: int, rows: int, sessions_dir: Path, argv: list[str] | None = None,
                 pycache: Path | None = None) -> None:
        self.sessions_dir = sessions_dir
        sessions_dir.mkdir(parents=True, exist_ok=True)
        if argv is None:
            argv = [sys.executable, "-m", "tui_irl", "train", "--seed", "1", "--teacher", "none",
                    "--episodes", "1000000", "--sessions-dir", str(sessions_dir)]
        env = dict(os.environ, TERM="xterm-256color", COLORTERM="truecolor")
        for name in ("NO_COLOR", "TEXTUAL", "TEXTUAL_DRIVER"):
            env.pop(name, None)
        if pycache is not None:  # compiled bytecode, as an installed package has; not in the checkout
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            env["PYTHONPYCACHEPREFIX"] = str(pycache)
        self.master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        self.buf = bytearray()
        self._ends: list[int] = []
        """End offset in :attr:`buf` of every chunk read, ..."""
        self._times: list[float] = []
        """... and the time it arrived."""
        self.eof = False
        self._cond = threading.Condition()
        self.started = time.perf_counter()
        self.last = self.started
        try:
            self.proc = subprocess.Popen(argv, stdin=slave, stdout=slave, stderr=slave, env=env,
                                         start_new_session=True, preexec_fn=_controlling_tty)
        finally:
            os.close(slave)
        self.pid = self.proc.pid
        self._reader = threading.Thread(target=self._read, name="pty-reader", daemon=True)
        self._reader.start()

    # --- output ---------------------------------------------------------------------------------
    def _read(self) -> None:
        while True:
            try:
                data = os.read(self.master, 1 << 16)
            except OSError:  # EIO: the slave's last holder is gone
                data = b""
            now = time.perf_counter()
            with self._cond:
                if not data:
                    self.eof = True
                    self._cond.notify_all()
                    return
                self.buf += data
                self._ends.append(len(self.buf))
                self._times.append(now)
                self.last = now
                self._cond.notify_all()

    def size(self) -> int:
        with self._cond:
            return len(self.buf)

    def wait_for(self, pattern: re.Pattern[bytes], start: int = 0, timeout: float = 5.0) -> float:
        """Wait until ``pattern`` matches the output after offset ``start``; returns when the match arrived.

        Only what arrived since the last look is searched (with a margin for a match split across
        chunks), so waiting costs little even while the app writes a lot.

        Raises:
            Hang: if there is no match within ``timeout`` seconds.
        """
        deadline = time.perf_counter() + timeout
        pos = start
        with self._cond:
            while True:
                match = pattern.search(self.buf, max(start, pos - OVERLAP))
                if match is not None:
                    return self._times[bisect.bisect_left(self._ends, match.end())]
                pos = len(self.buf)
                left = deadline - time.perf_counter()
                if left <= 0 or self.eof:
                    state = "ended" if self.eof else "still running"
                    raise Hang(f"{pattern.pattern!r} not seen within {timeout:.1f} s (the app {state})")
                self._cond.wait(left)

    def wait_text(self, *texts: bytes, start: int = 0, timeout: float = 5.0) -> float:
        """Wait until every one of ``texts`` is in the output after ``start``; returns when the last arrived."""
        return max(self.wait_for(re.compile(re.escape(t)), start, timeout) for t in texts)

    def wait_quiet(self, quiet: float, after: int | None = None, timeout: float = 5.0) -> None:
        """Wait (for output after offset ``after``, if given, then) for ``quiet`` seconds without any.

        Raises:
            Hang: if that does not happen within ``timeout`` seconds.
        """
        deadline = time.perf_counter() + timeout
        with self._cond:
            while True:
                now = time.perf_counter()
                seen = after is None or len(self.buf) > after
                if seen and now - self.last >= quiet:
                    return
                if now >= deadline or self.eof:
                    raise Hang(f"output not quiet after {timeout:.1f} s")
                wait = quiet - (now - self.last) if seen else deadline - now
                self._cond.wait(max(min(wait, deadline - now), 0.001))

    # --- input ----------------------------------------------------------------------------------
    def send(self, keys: bytes) -> float:
        """Write ``keys`` to the terminal; returns the time just before the write."""
        t = time.perf_counter()
        os.write(self.master, keys)
        return t

    def cpu_ns(self) -> int:
        return cpu_ns(self.pid)

    def log_steps(self) -> list[dict]:
        """The step records in the session's log file."""
        records = []
        for path in self.sessions_dir.glob("*.jsonl"):
            with open(path, encoding="utf-8") as f:
                for line in f:
                    if '"type":"step"' in line:
                        records.append(json.loads(line))
        return records

    # --- the end ----------------------------------------------------------------------------------
    def close(self) -> None:
        """Quit with ``q``; kill the app if it does not end within a few seconds."""
        if self.proc.poll() is None:
            try:
                self.send(b"q")
                self.proc.wait(5)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(5)
        self._reader.join(2)
        os.close(self.master)

    def __enter__(self) -> PtyApp:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def first_screen(app: PtyApp, timeout: float = 10.0) -> float:
    """Seconds from spawning ``app`` until its first full frame (``step 0`` and ``┌``) arrived."""
    return app.wait_text(b"step 0", CORNER, timeout=timeout) - app.started


def p90(values: list[float]) -> float:
    return statistics.quantiles(values, n=10, method="inclusive")[8] if len(values) > 1 else values[0]


def measure_launches(cols: int, rows: int, root: Path, n: int) -> list[float]:
    times = []
    for i in range(n):
        with PtyApp(cols, rows, root / f"launch{i}") as app:
            times.append(first_screen(app))
    return times


def measure_steps(cols: int, rows: int, root: Path, n: int, quiet: float,
                  dump: Path | None) -> dict[str, object]:
    """Accept ``n`` proposals one by one; CPU ns and bytes of each step's window."""
    with PtyApp(cols, rows, root / "steps") as app:
        first_screen(app)
        app.wait_quiet(0.3)
        idle_from, idle_cpu = time.perf_counter(), app.cpu_ns()
        time.sleep(1.0)
        idle_rate = (app.cpu_ns() - idle_cpu) / (time.perf_counter() - idle_from)  # ns per s
        marks = []
        for _ in range(n):
            offset, cpu = app.size(), app.cpu_ns()
            marks.append((offset, cpu))
            app.send(b"a")
            app.wait_quiet(quiet, after=offset)
        marks.append((app.size(), app.cpu_ns()))
        tail = bytes(app.buf[marks[-2][0]:])
        last_ok = f"step {n}".encode() in tail
        chunks = [bytes(app.buf[a[0]:b[0]]) for a, b in itertools.pairwise(marks)]
        cpu = [(b[1] - a[1]) / 1e6 for a, b in itertools.pairwise(marks)]
        time.sleep(0.6)  # the controller flushes the log every 0.5 s
        steps = app.log_steps()
    ends = {r["step"] for r in steps if r.get("terminated") or r.get("truncated")}
    sizes = [len(c) for c in chunks]
    if dump is not None:
        order = sorted(range(n), key=lambda i: sizes[i])
        median_step = order[n // 2]
        dump.write_bytes(chunks[median_step])
        biggest = order[-1]
        dump.with_name(dump.stem + "-largest" + dump.suffix).write_bytes(chunks[biggest])
    return {"cpu": cpu, "bytes": sizes, "idle_ms_per_s": idle_rate / 1e6, "last_ok": last_ok,
            "log_steps": len(steps), "episode_ends": len(ends)}


def measure_auto(cols: int, rows: int, root: Path, seconds: float, samples: int) -> dict[str, object]:
    """Auto-run at 5000/s: decisions per second and CPU, then key latency while it runs."""
    with PtyApp(cols, rows, root / "auto") as app:
        first_screen(app)
        app.wait_quiet(0.3)
        top = SPEEDS[-1]
        offset = app.size()
        app.send(b">" * (len(SPEEDS) - 1 - SPEEDS.index(DEFAULT_SPEED)))
        try:
            app.wait_text(f"{top}/s".encode(), start=offset, timeout=1.0)
            speed_shown = True
        except Hang:  # a narrow status line is cut off before "auto ⏸ 5000/s"
            speed_shown = False
        app.wait_quiet(0.2, after=offset)
        cpu0, start = app.cpu_ns(), app.size()
        t0 = app.send(b" ")
        time.sleep(seconds)
        t1 = app.send(b" ")
        cpu1, end = app.cpu_ns(), app.size()
        repaints = len(re.findall(rb"step \d+", app.buf[start:end]))
        time.sleep(1.0)  # the log is written in batches; give them time
        decisions = len(app.log_steps())
        elapsed = t1 - t0
        # key latency while auto-running
        app.wait_quiet(0.2)
        app.send(b" ")
        time.sleep(0.3)
        latencies = []
        for i in range(samples):
            key, size_next = (b"]", 2.0) if i % 2 == 0 else (b"[", 1.0)  # from 1: 2, 1, 2, ...
            pattern = re.compile(f"reward ±{size_next:g}".encode() + rb"(?![0-9.])")
            offset = app.size()
            sent = app.send(key)
            arrived = app.wait_for(pattern, start=offset, timeout=2.0)
            latencies.append(arrived - sent)
            time.sleep(0.15 + 0.05 * (i % 3))  # not in step with the 30 Hz auto-run frames
        app.send(b" ")
        app.wait_quiet(0.2, timeout=3.0)  # auto-run stopped
    return {"rate": decisions / elapsed, "decisions": decisions, "elapsed": elapsed,
            "cpu_share": (cpu1 - cpu0) / 1e9 / elapsed,
            "repaints": repaints / elapsed, "bytes": (end - start) / elapsed,
            "latency": latencies, "speed_shown": speed_shown}


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="120x40", help="terminal size WxH (default 120x40)")
    parser.add_argument("--launches", type=int, default=5, help="launches for the first screen (median reported)")
    parser.add_argument("--steps", type=int, default=60, help="accepted steps for CPU and bytes per step")
    parser.add_argument("--quiet-ms", type=float, default=150.0, help="output silence that ends a step")
    parser.add_argument("--auto-seconds", type=float, default=3.0, help="length of the auto-run")
    parser.add_argument("--samples", type=int, default=10, help="key-latency samples during auto-run")
    parser.add_argument("--dump", type=Path, metavar="FILE",
                        help="save the raw output of the median-sized step to FILE (and the largest step's beside it)")
    args = parser.parse_args()
    match = re.fullmatch(r"(\d+)x(\d+)", args.size)
    if match is None:
        parser.error(f"--size wants WxH, e.g. 120x40, not {args.size!r}")
    cols, rows = int(match[1]), int(match[2])
    started = time.perf_counter()
    results: list[tuple[str, str, str, str]] = []
    notes: list[str] = []
    with tempfile.TemporaryDirectory(prefix="bench-app-") as tmp:
        root = Path(tmp)
        try:
            launches = measure_launches(cols, rows, root, args.launches)
            med = statistics.median(launches) * 1000
            results.append(("first screen (median)", f"{med:.0f} ms", "<= 400 ms", verdict(med <= 400)))
            notes.append("launches: " + ", ".join(f"{t * 1000:.0f}" for t in launches) + " ms")
        except Hang as exc:
            results.append(("first screen", "failed", "<= 400 ms", f"NOT met ({exc})"))
        try:
            s = measure_steps(cols, rows, root, args.steps, args.quiet_ms / 1000, args.dump)
            cpu, sizes = s["cpu"], s["bytes"]
            med_cpu, med_bytes = statistics.median(cpu), statistics.median(sizes)
            results.append(("CPU per step (median)", f"{med_cpu:.2f} ms", "<= 6 ms", verdict(med_cpu <= 6)))
            results.append(("CPU per step (p90)", f"{p90(cpu):.2f} ms", "", ""))
            results.append(("bytes per step (median)", f"{med_bytes:,.0f} B", "<= 6,144 B", verdict(med_bytes <= 6144)))
            results.append(("bytes per step (p90)", f"{p90(sizes):,.0f} B", "", ""))
            notes.append(f"steps: {args.steps} accepted, {s['log_steps']} step records logged, "
                         f"{s['episode_ends']} ended an episode; status showed 'step {args.steps}': "
                         f"{s['last_ok']}; idle CPU {s['idle_ms_per_s']:.1f} ms/s "
                         f"(~{s['idle_ms_per_s'] * args.quiet_ms / 1000:.2f} ms per quiet gap)")
            notes.append(f"CPU per step min/max {min(cpu):.2f}/{max(cpu):.2f} ms; "
                         f"bytes min/max {min(sizes):,}/{max(sizes):,} B")
        except Hang as exc:
            results.append(("CPU / bytes per step", "failed", "", f"NOT met ({exc})"))
        try:
            a = measure_auto(cols, rows, root, args.auto_seconds, args.samples)
            results.append(("auto-run at 5000/s", f"{a['rate']:,.0f} /s", ">= 200 /s", verdict(a["rate"] >= 200)))
            lat = [x * 1000 for x in a["latency"]]
            med_lat, max_lat = statistics.median(lat), max(lat)
            results.append(("key latency (median)", f"{med_lat:.1f} ms", "<= 50 ms", verdict(med_lat <= 50)))
            results.append(("key latency (max)", f"{max_lat:.1f} ms", "<= 50 ms", verdict(max_lat <= 50)))
            shown = "" if a["speed_shown"] else " (the status line, cut off, did not show the speed)"
            notes.append(f"auto-run{shown}: {a['decisions']:,} decisions in {a['elapsed']:.2f} s, "
                         f"app CPU {100 * a['cpu_share']:.0f} % of a core, "
                         f"status line repainted {a['repaints']:.1f} times/s, {a['bytes'] / 1000:,.0f} KB/s written")
            notes.append("latencies: " + ", ".join(f"{x:.1f}" for x in lat) + " ms")
        except Hang as exc:
            results.append(("auto-run / key latency", "failed", "", f"NOT met ({exc})"))
    print(f"tui-irl app in a {cols}x{rows} pseudo-terminal (truecolor), paper-q, teacher none, seed 1; "
          f"{time.perf_counter() - started:.0f} s")
    print(f"{'measure':<26} {'value':>12}  {'target':<11} verdict")
    for name, value, target, result in results:
        print(f"{name:<26} {value:>12}  {target:<11} {result}")
    for note in notes:
        print(f"  {note}")


if __name__ == "__main__":
    main()
