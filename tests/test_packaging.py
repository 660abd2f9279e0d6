"""The wheel carries what an installed tui-irl needs: licence, type marker, data, the Gymnasium hook."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
import zipfile
from email.parser import Parser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ["pyproject.toml", "MANIFEST.in", "README.md", "LICENSE", "tui_irl"]


def _can_build_offline() -> bool:
    """setuptools builds wheels itself from 70.1 on; before that it needs the wheel package."""
    import setuptools

    major, minor = (int(p) for p in setuptools.__version__.split(".")[:2])
    return (major, minor) >= (70, 1) or importlib.util.find_spec("wheel") is not None


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:  # a copy, so the build leaves no build/ or egg-info in the checkout
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(path, src / name)
    out = tmp_path_factory.mktemp("wheel")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(src)]
    if _can_build_offline():
        cmd.insert(4, "--no-build-isolation")
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (built,) = out.glob("tui_irl-*.whl")
    return zipfile.ZipFile(built)


def test_the_wheel_carries_licence_marker_and_data_and_no_start_up_hook(wheel):
    names = set(wheel.namelist())
    licences = [n for n in names if n.endswith("/LICENSE") and ".dist-info/" in n]
    assert licences, sorted(names)
    assert "MIT License" in wheel.read(licences[0]).decode()
    assert "tui_irl/py.typed" in names
    for data in ["tui_irl/layouts/paper.txt", "tui_irl/layouts/aisle-5x8.txt", "tui_irl/layouts/shelves-6x6.txt",
                 "tui_irl/app/app.tcss"]:
        assert data in names
    # nothing outside the package: no start-up hook (.pth) runs in every interpreter of the environment
    assert [n for n in names if not n.startswith(("tui_irl/", "tui_irl-"))] == []
    assert "tui_irl/core/registration.py" in names
    assert not [n for n in names if n.startswith(("tests/", "benchmarks/"))]


def test_the_wheel_metadata_names_licence_and_python_versions(wheel):
    (meta_name,) = [n for n in wheel.namelist() if n.endswith(".dist-info/METADATA")]
    meta = Parser().parsestr(wheel.read(meta_name).decode())
    assert meta["Requires-Python"] == ">=3.10"
    classifiers = meta.get_all("Classifier")
    for version in ("3.10", "3.11", "3.12", "3.13"):
        assert f"Programming Language :: Python :: {version}" in classifiers
    assert "Typing :: Typed" in classifiers
    assert "MIT" in (meta["License"] or meta["License-Expression"] or "")
