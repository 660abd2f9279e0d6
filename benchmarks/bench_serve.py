"""How many concurrent browser sessions ``tui-irl serve`` holds, at what CPU and memory.

Run:  python benchmarks/bench_serve.py [--sessions N ...] [--seconds S]

For each N: a server (``tui-irl serve --port 0 --max-sessions N --episodes 1000000``), and N tabs
of Debian's chromium (Playwright, 1200×720 pages, as the browser tests open them) that each wait
for their session's training screen. Then three phases of ``--seconds`` each:

* idle — nobody presses a key (the app's timers and the websocket heartbeat only);
* keys — every tab accepts twice a second (a brisk person's pace; with many tabs the one
  Playwright thread presses them more slowly, so the decisions made per second are printed too);
* auto-run — every tab presses ``space``: its session's teacher decides at the app's default
  10 decisions/s, the screen redrawn as it goes.

CPU is the user+system time (``/proc/PID/stat``) of the server and all its descendants — the
session processes and their log writers — over the phase, as a share of one core, beside the
decisions per second all sessions made (step records added to the logs); the browser
is not counted (it runs on the visitors' machines). Memory is the resident set of the same
processes at the end. The first line says how long a tab took from opening the page until the
app was drawn (median and max over the N tabs).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-quic"]
TICK = os.sysconf("SC_CLK_TCK")
STEP = re.compile(rb'"type": ?"step"')


def tree(root: int) -> list[int]:
    """``root`` and every process below it."""
    parents: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            parents.setdefault(ppid, []).append(int(entry))
    found, todo = [], [root]
    while todo:
        pid = todo.pop()
        found.append(pid)
        todo += parents.get(pid, [])
    return found


def cpu_seconds(pids: list[int]) -> float:
    total = 0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])
    return total / TICK


def rss_mb(pids: list[int]) -> float:
    total = 0
    for pid in pids:
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
        except OSError:
            continue
    return total / 1024


def measure(browser, n: int, seconds: float) -> dict:
    folder = tempfile.mkdtemp(prefix="bench-serve-")
    server = subprocess.Popen([sys.executable, "-m", "tui_irl", "serve", "--port", "0", "--max-sessions", str(n),
                               "--episodes", "1000000", "--sessions-dir", folder],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    url = server.stdout.readline().split()[3]
    pages, starts = [], []
    try:
        for _ in range(n):
            page = browser.new_page(viewport={"width": 1200, "height": 720})
            screen = bytearray()
            page.on("websocket", lambda ws, s=screen: ws.on("framereceived", lambda f, s=s: s.extend(
                f if isinstance(f, bytes) else f.encode())))
            t0 = time.perf_counter()
            page.goto(url)
            while b"episode 1" not in screen:
                page.wait_for_timeout(20)
            starts.append(time.perf_counter() - t0)
            pages.append(page)
        pids = tree(server.pid)
        result = {"sessions": n, "start_median": statistics.median(starts), "start_max": max(starts)}

        def decisions() -> int:
            return sum(len(STEP.findall(f.read_bytes())) for f in Path(folder).glob("*.jsonl"))

        def phase(name: str, key: str | None, every: float) -> None:
            pids[:] = tree(server.pid)
            steps, before, t0 = decisions(), cpu_seconds(pids), time.perf_counter()
            next_key = t0
            while time.perf_counter() - t0 < seconds:
                if key is not None and time.perf_counter() >= next_key:
                    for page in pages:
                        page.keyboard.press(key)
                    next_key += every
                pages[0].wait_for_timeout(20)
            elapsed = time.perf_counter() - t0
            result[name] = (cpu_seconds(tree(server.pid)) - before) / elapsed
            pages[0].wait_for_timeout(1000)  # the writers catch up
            result[name + "_rate"] = (decisions() - steps) / elapsed

        phase("idle", None, 0)
        phase("people", "a", 0.5)
        for page in pages:
            page.keyboard.press("Space")
        phase("auto", None, 0)
        result["rss_mb"] = rss_mb(tree(server.pid))
        return result
    finally:
        for page in pages:
            page.close()
        server.send_signal(2)
        server.wait(timeout=60)
        shutil.rmtree(folder, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, nargs="+", default=[1, 8, 16])
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores; CPU as a share of one core, server + sessions (browser not counted)")
    print(f"{'sessions':>8} {'start med/max s':>16} {'idle':>6} {'keys: CPU':>10} {'decisions/s':>12} "
          f"{'auto: CPU':>10} {'decisions/s':>12} {'RSS MB':>7}")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
        for n in args.sessions:
            r = measure(browser, n, args.seconds)
            print(f"{n:>8} {r['start_median']:>8.2f} / {r['start_max']:<5.2f} {r['idle']:>6.0%} "
                  f"{r['people']:>10.0%} {r['people_rate']:>12.1f} {r['auto']:>10.0%} {r['auto_rate']:>12.1f} "
                  f"{r['rss_mb']:>7.0f}", flush=True)
        browser.close()


if __name__ == "__main__":
    main()
