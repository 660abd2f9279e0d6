"""The distributions: the wheel carries what an installed tui-irl needs (licence, type marker, data,
the Gymnasium hook); the sdist, the sources without a test tree; both, the SPDX licence."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tarfile
import zipfile
from email.parser import Parser
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ["pyproject.toml", "MANIFEST.in", "README.md", "LICENSE", "CHANGELOG.md", "tui_irl", "docs", "examples",
           "tests", "benchmarks"]
"""What is copied to build from: the checkout's files that the sdist takes or leaves out."""
BUILD_FLOOR = (77, 0, 1)
"""pyproject.toml's build-system floor: the first setuptools that reads an SPDX ``license`` (76 refuses it)."""


def _can_build_offline() -> bool:
    """Whether this environment's setuptools can build the package (else the build fetches one)."""
    import setuptools

    parts = setuptools.__version__.split(".")[:3]
    return tuple(int(p) if p.isdigit() else 0 for p in parts) >= BUILD_FLOOR


@pytest.fixture(scope="module")
def dists(tmp_path_factory) -> Path:
    """The sdist, and the wheel built from that sdist (``python -m build``), in one folder."""
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:  # a copy, so the build leaves no build/ or egg-info in the checkout
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", ".pytest_cache"))
        elif path.exists():
            shutil.copy2(path, src / name)
    out = tmp_path_factory.mktemp("dist")
    cmd = [sys.executable, "-m", "build", "-o", str(out), str(src)]
    if _can_build_offline():
        cmd.insert(3, "--no-isolation")
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return out


@pytest.fixture(scope="module")
def wheel(dists) -> zipfile.ZipFile:
    (built,) = dists.glob("tui_irl-*.whl")
    return zipfile.ZipFile(built)


@pytest.fixture(scope="module")
def sdist(dists) -> tarfile.TarFile:
    (built,) = dists.glob("tui_irl-*.tar.gz")
    return tarfile.open(built)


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
    assert meta["License-Expression"] == "MIT" and meta.get_all("License-File") == ["LICENSE"]
    assert meta["License"] is None  # the deprecated free-text field: the SPDX expression replaces it
    assert not [c for c in classifiers if c.startswith("License ::")]  # setuptools refuses both


def test_the_sdist_ships_no_test_tree_but_the_package_docs_and_examples(sdist):
    names = {n.split("/", 1)[1] for n in sdist.getnames() if "/" in n}
    assert not [n for n in names if n.startswith(("tests/", "benchmarks/"))], sorted(names)
    for needed in ("pyproject.toml", "README.md", "LICENSE", "CHANGELOG.md", "PKG-INFO", "tui_irl/py.typed",
                   "tui_irl/core/registration.py", "tui_irl/layouts/paper.txt", "examples/q-vs-sarsa.toml",
                   "docs/log-schema.json"):
        assert needed in names, needed
    assert not [n for n in names if n.endswith((".pyc", ".pyo"))]
    top = sdist.getnames()[0].split("/")[0]
    meta = Parser().parsestr(sdist.extractfile(f"{top}/PKG-INFO").read().decode())
    assert meta["License-Expression"] == "MIT" and meta.get_all("License-File") == ["LICENSE"]


def test_the_build_system_floor_reads_an_spdx_licence():
    with open(ROOT / "pyproject.toml", "rb") as f:
        project = tomllib.load(f)
    assert project["build-system"]["requires"] == [f"setuptools>={'.'.join(map(str, BUILD_FLOOR))}"]
    assert project["project"]["license"] == "MIT" and project["project"]["license-files"] == ["LICENSE"]
