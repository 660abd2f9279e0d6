"""The documentation cannot drift from the code.

- ``mkdocs build --strict`` builds the site from ``docs/`` without a warning (a broken link, a
  page left out of the navigation, an API page whose object or docstring does not resolve);
- the generated reference pages (the command line, the log's fields, the bounds) are what
  ``tools/docs_pages.py`` renders from the parser and the declarations today;
- every example marked runnable — a fenced block right after an ``<!-- run -->`` comment — runs:
  shell blocks with ``bash -e``, Python blocks with this Python, each page's blocks in order in one
  fresh folder with its own sessions and studies folders; a fenced block right after an
  ``<!-- output -->`` comment is text the example before it must print.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import stat
import subprocess
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
RUN, OUTPUT = "<!-- run -->", "<!-- output -->"
FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<fence>```+)(?P<lang>[\w-]*)\s*$")
LANGUAGES = {"sh": "shell", "bash": "shell", "console": "shell", "python": "python", "py": "python"}


@dataclass
class Example:
    page: str
    line: int
    language: str
    code: str
    output: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        return f"{self.page}:{self.line}"


def fenced_after(lines: list[str], i: int) -> tuple[int, str, str] | None:
    """The fenced block that starts on the first non-blank line after line ``i``: (line, lang, text)."""
    j = i + 1
    while j < len(lines) and not lines[j].strip():
        j += 1
    m = FENCE.match(lines[j]) if j < len(lines) else None
    if m is None:
        return None
    indent, fence = m["indent"], m["fence"]
    body = []
    for k in range(j + 1, len(lines)):
        if lines[k].strip() == fence and lines[k].startswith(indent):
            return j + 1, m["lang"], textwrap.dedent("\n".join(body)) + "\n"
        body.append(lines[k])
    raise AssertionError(f"line {j + 1}: a fence that never closes")


def examples(page: Path, root: Path = DOCS) -> list[Example]:
    """The runnable examples of a page, each with the outputs it must print."""
    found: list[Example] = []
    lines = page.read_text(encoding="utf-8").splitlines()
    name = page.relative_to(root).as_posix()
    for i, line in enumerate(lines):
        marker = line.strip()
        if marker not in (RUN, OUTPUT):
            continue
        block = fenced_after(lines, i)
        assert block is not None, f"{name}:{i + 1}: {marker} is not followed by a fenced block"
        at, lang, text = block
        if marker == RUN:
            assert lang in LANGUAGES, f"{name}:{at}: a runnable block must be sh or python, not {lang!r}"
            found.append(Example(name, at, LANGUAGES[lang], text))
        else:
            assert found, f"{name}:{at}: an output block with no runnable example before it"
            found[-1].output.append(text.strip())
    return found


def pages() -> list[Path]:
    return sorted(DOCS.rglob("*.md"))


def shim(folder: Path) -> Path:
    """A folder whose ``tui-irl`` runs this checkout's tui-irl with this Python."""
    folder.mkdir()
    script = folder / "tui-irl"
    script.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m tui_irl "$@"\n')
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return folder


def test_every_runnable_example_runs_and_prints_what_it_says(tmp_path):
    bin_dir = shim(tmp_path / "bin")
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
           "COLUMNS": "100", "NO_COLOR": "1", "SDL_VIDEODRIVER": "dummy"}
    ran = 0
    for page in pages():
        found = examples(page)
        if not found:
            continue
        work = tmp_path / page.relative_to(DOCS).as_posix().replace("/", "-")
        work.mkdir()
        shutil.copytree(ROOT / "examples", work / "examples")
        page_env = {**env, "TUI_IRL_SESSIONS": str(work / "sessions"), "TUI_IRL_STUDIES": str(work / "studies")}
        for example in found:
            command = ["bash", "-e", "-c", example.code] if example.language == "shell" \
                else [sys.executable, "-c", example.code]
            done = subprocess.run(command, cwd=work, env=page_env, capture_output=True, text=True,
                                  stdin=subprocess.DEVNULL, timeout=120)
            assert done.returncode == 0, f"{example} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
            for text in example.output:
                assert text in done.stdout, f"{example} should print:\n{text}\nbut printed:\n{done.stdout}"
            ran += 1
    assert ran >= 10, f"only {ran} runnable examples found"


def test_the_output_of_an_example_is_checked(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("<!-- run -->\n```sh\necho hello\n```\n\n<!-- output -->\n```text\nhello\n```\n")
    (example,) = examples(page, tmp_path)
    assert (example.language, example.code, example.output) == ("shell", "echo hello\n", ["hello"])


def load_generator():
    spec = importlib.util.spec_from_file_location("docs_pages", ROOT / "tools" / "docs_pages.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generated_reference_pages_are_up_to_date():
    stale = [path for path, text in load_generator().rendered().items()
             if (ROOT / path).read_text(encoding="utf-8") != text]
    assert not stale, f"out of date: {stale}; run python tools/docs_pages.py"


def test_the_command_line_page_has_every_option_of_every_subcommand():
    generator = load_generator()
    page = (DOCS / "reference" / "cli.md").read_text(encoding="utf-8")
    for parser in generator.subcommands(generator.build_parser()):
        assert f"`{parser.prog}`" in page
        for action in generator.parser_actions(parser):
            for option in action.option_strings:
                assert f"`{option}`" in page, f"{parser.prog} {option}"


def test_mkdocs_builds_the_site_without_a_warning(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
                           "-d", str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"}, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "site" / "reference" / "cli" / "index.html").exists()
    api = (tmp_path / "site" / "reference" / "api" / "session" / "index.html").read_text(encoding="utf-8")
    assert "SessionConfig" in api and "open_log" in api


def test_the_readme_is_a_front_door():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 300
    for target in re.findall(r"\]\((docs/[^)#]+)", readme):
        assert (ROOT / target).exists(), target
