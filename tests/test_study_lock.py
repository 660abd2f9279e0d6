"""A participant's lock: one holder at a time, let go by the kernel when its holder ends.

The lock is ``flock`` on ``.locks/<participant>.lock``; the file holds the holder's pid, host
and start for the message that refuses a second process. Lock files left by the earlier scheme
(whose lock was the file's being there) hold nothing.
"""

from __future__ import annotations

import json
import mmap
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_study import _wait_running, cli

from tui_irl.session.study import Lock, LockHeld, Study, load_protocol

from conftest import BASE, write_protocol

RACER = r"""
import mmap, os, sys
from pathlib import Path
import tui_irl.base.locks as locks
import tui_irl.session.study as study

locks.BUSY_SECONDS = 0.0  # refuse at once: no process here looks at the lock without taking it
lock = study.Lock(Path(sys.argv[1]), "p1")
flag = mmap.mmap(os.open(sys.argv[2], os.O_RDWR), 1)
print("ready", flush=True)
trial = 0
while True:
    trial = trial % 255 + 1
    while flag[0] != trial:  # spin: both racers leave this loop within a microsecond of each other
        if flag[0] == 0:
            sys.exit(0)
    try:
        lock.acquire()
        print("held", flush=True)
    except study.LockHeld:
        print("refused", flush=True)
    sys.stdin.readline()  # hold it until both have tried
    lock.release()
    print("released", flush=True)
"""


def _stale_record(pid: int) -> str:
    return json.dumps({"pid": pid, "host": os.uname().nodename, "since": "2020-01-01T00:00:00Z"})


def test_two_processes_on_a_stale_lock_file_never_both_hold_it(tmp_path):
    """200 trials: two processes released at the same instant take a lock whose file a dead process left."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock, flag = tmp_path / "p1.lock", tmp_path / "flag"
    flag.write_bytes(b"\xff")
    go = mmap.mmap(os.open(flag, os.O_RDWR), 1)
    racers = [subprocess.Popen([sys.executable, "-c", RACER, str(lock), str(flag)], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outcomes = []
    try:
        assert [r.stdout.readline() for r in racers] == ["ready\n", "ready\n"]
        for trial in range(200):
            lock.write_text(_stale_record(dead.pid))  # the earlier scheme's lock of a process that is gone
            go[0] = trial % 255 + 1
            outcomes.append(tuple(r.stdout.readline().strip() for r in racers))
            for r in racers:
                r.stdin.write("release\n")
                r.stdin.flush()
            assert [r.stdout.readline() for r in racers] == ["released\n", "released\n"]
    finally:
        go[0] = 0
        for r in racers:
            r.stdin.close()
            r.wait(timeout=30)
    assert len(outcomes) == 200
    assert ("held", "held") not in outcomes, f"both held it in {outcomes.count(('held', 'held'))} of 200 trials"
    assert set(outcomes) <= {("held", "refused"), ("refused", "held")}  # and one of them always did


def test_a_second_study_run_is_refused_at_once_naming_the_first(tmp_path):
    """The first run holds the participant (mid-condition); the second ends while it still does."""
    long_first = BASE.replace('preset = "fast"\nepisodes = {episodes}', 'preset = "paper-q"\nepisodes = 1000000',
                              1).format(episodes=3)
    proto = write_protocol(tmp_path, long_first)
    env = {k: v for k, v in os.environ.items() if k != "TUI_IRL_STUDIES"}
    first = subprocess.Popen([sys.executable, "-m", "tui_irl", "study", "run", str(proto), "--participant", "p1",
                              "--headless", "--seed", "1", "--studies-dir", "studies", "--no-progress"],
                             cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _wait_running(tmp_path, "p1")
        second = cli("study", "run", str(proto), "--participant", "p1", "--headless", "--studies-dir", "studies",
                     "--no-progress", cwd=tmp_path)
        assert first.poll() is None  # the second did not wait for the first to let go: it still holds it
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    assert second.returncode == 2 and "Traceback" not in second.stderr
    assert second.stderr.strip().splitlines() == [
        f"tui-irl: error: participant p1 of study demo is running already (pid {first.pid} on "
        f"{os.uname().nodename}, since {second.stderr.split('since ')[1].strip()}"]
    assert first.returncode == 130  # as train --headless: whichever the stop signal
    assert not (tmp_path / "studies" / "demo" / ".locks" / "p1.lock").exists()  # let go and removed


def test_a_live_holder_is_refused_in_process_and_on_the_command_line(tmp_path):
    proto = write_protocol(tmp_path)
    study = Study(load_protocol(proto), tmp_path / "studies")
    lock = tmp_path / "studies" / "demo" / ".locks" / "p1.lock"
    with study.participant("p1"):
        with pytest.raises(LockHeld, match=f"participant p1 of study demo is running already \\(pid {os.getpid()} "):
            study.participant("p1")
        assert Lock(lock, "p1").holder()["pid"] == str(os.getpid())
        done = cli("study", "run", str(proto), "--participant", "p1", "--headless", "--studies-dir", "studies",
                   cwd=tmp_path)
        assert done.returncode == 2 and f"is running already (pid {os.getpid()} on" in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "studies" / "demo" / "p1").exists()  # not registered: nothing started
    assert not lock.exists() and Lock(lock, "p1").holder() is None


@pytest.mark.parametrize("left", ["dead", "alive", "empty", "garbage"])
def test_lock_files_of_the_earlier_scheme_hold_nothing(tmp_path, left):
    """A lock file nobody holds, whatever it says: a dead pid, a live one, nothing, garbage."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    proto = write_protocol(tmp_path)
    lock = tmp_path / "studies" / "demo" / ".locks" / "p1.lock"
    lock.parent.mkdir(parents=True)
    lock.write_text({"dead": _stale_record(dead.pid), "alive": _stale_record(os.getppid()), "empty": "",
                     "garbage": "\x00\xff{"}[left])
    assert Lock(lock, "p1").holder() is None
    with Study(load_protocol(proto), tmp_path / "studies").participant("p1") as person:
        assert json.loads(lock.read_text())["pid"] == os.getpid() and person.id == "p1"
    assert not lock.exists()


HOLDER = """
import sys, time
from pathlib import Path
from tui_irl.session.study import Lock
Lock(Path(sys.argv[1]), "p1").acquire()
print("held", flush=True)
time.sleep(600)
"""


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="zombies are told apart through /proc")
def test_a_holder_killed_and_not_reaped_yet_holds_nothing(tmp_path):
    """SIGKILL: the kernel lets the lock go when the process ends, before its parent collects it."""
    lock = tmp_path / "p1.lock"
    child = subprocess.Popen([sys.executable, "-c", HOLDER, str(lock)], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline() == "held\n"
        assert Lock(lock, "p1").holder()["pid"] == str(child.pid)
        with pytest.raises(LockHeld, match=f"pid {child.pid} on "):
            Lock(lock, "p1").acquire()
        os.kill(child.pid, signal.SIGKILL)
        stat = Path(f"/proc/{child.pid}/stat")
        deadline = time.monotonic() + 30
        while stat.read_text().rsplit(")", 1)[1].split()[0] != "Z" and time.monotonic() < deadline:
            time.sleep(0.01)
        assert stat.read_text().rsplit(")", 1)[1].split()[0] == "Z"  # a zombie: not collected yet
        assert lock.exists() and Lock(lock, "p1").holder() is None
        taken = Lock(lock, "p1").acquire()
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        taken.release()
    finally:
        child.kill()
        child.wait()


def test_a_lock_let_go_between_opening_and_locking_its_file_is_taken_on_the_new_file(tmp_path, monkeypatch):
    """The holder removes the file as it lets go; one who had it open already must not lock the removed one."""
    import tui_irl.base.locks as locks

    path = tmp_path / "p1.lock"
    holder = Lock(path, "p1").acquire()
    real = locks._flock

    def let_go_first(fd: int) -> bool:  # the holder lets go after our open, before our flock
        if holder.held:
            holder.release()
        return real(fd)

    monkeypatch.setattr(locks, "_flock", let_go_first)
    second = Lock(path, "p1").acquire()
    monkeypatch.setattr(locks, "_flock", real)
    try:
        assert path.exists() and json.loads(path.read_text())["pid"] == os.getpid()
        with pytest.raises(LockHeld):  # a third finds the file the second holds
            Lock(path, "p1").acquire()
    finally:
        second.release()
