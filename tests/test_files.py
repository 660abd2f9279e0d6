"""Every file the tool writes gets the user's umask: logs, exports, figures and snapshots."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")


def run(umask: int, cwd: Path, *args: str) -> None:
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, "-m", "tui_irl", *args], cwd=cwd, env=env, umask=umask,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_every_written_file_follows_the_umask(tmp_path, umask):
    run(umask, tmp_path, "train", "--headless", "--no-progress", "--teacher", "oracle", "--episodes", "3",
        "--seed", "1", "--sessions-dir", "logs")
    (log,) = (tmp_path / "logs").glob("*.jsonl")
    run(umask, tmp_path, "compare", "logs", "--format", "csv", "-o", "out/table.csv", "--figures", "out/figs")
    run(umask, tmp_path, "compare", "logs", "--format", "json", "-o", "out/table.json")
    run(umask, tmp_path, "compare", "logs", "--format", "md", "-o", "out/table.md")
    run(umask, tmp_path, "window", str(log), "--snapshot", "out/robot.png")
    files = [log, *sorted((tmp_path / "out").rglob("*.*"))]
    names = {p.suffix for p in files}
    assert {".jsonl", ".csv", ".json", ".md", ".png", ".svg"} <= names
    expected = 0o666 & ~umask
    modes = {p.relative_to(tmp_path).as_posix(): oct(stat.S_IMODE(p.stat().st_mode)) for p in files}
    assert modes == {name: oct(expected) for name in modes}
    assert not list(tmp_path.rglob("*.tmp"))  # no temporary file left behind
