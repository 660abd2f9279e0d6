"""The layout shows the architecture: layers in folders, imports pointing down, no import circle.

Read from the source (every ``import`` of every module, those inside functions included), so a
module loaded only on first use cannot hide an upward import or a circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "tui_irl"

LAYERS = ("base", "core", "session", "analysis", "window", "web", "app", "cli")
"""The sub-packages from the bottom up: a module may import its own layer and those below it."""


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str) -> int:
    """A module's layer: its sub-package's rank (the package's own ``__init__``/``__main__``: the top)."""
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 2 or (len(parts) == 2 and parts[1] in LAYERS) else len(LAYERS)


def _resolve(name: str) -> str | None:
    """The tui_irl module ``name`` loads (a name imported from a module: that module)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def imports(module: str) -> list[tuple[str, int, bool, str, int]]:
    """(imported module, line, inside a function?, source line, last line) for every import of ``module``."""
    path = MODULES[module]
    source = path.read_text()
    lines = source.splitlines()
    tree = ast.parse(source, str(path))
    found: list[tuple[str, int, bool, str, int]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue  # for type checkers only: never run
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                if isinstance(child, ast.Import):
                    names = [a.name for a in child.names]
                else:
                    assert child.level == 0, f"{path}:{child.lineno}: relative import"
                    base = child.module or ""
                    names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in child.names]
                for name in names:
                    target = _resolve(name) if name.startswith("tui_irl") else None
                    found.append((target or name, child.lineno, in_function, lines[child.lineno - 1],
                                  child.end_lineno or child.lineno))
            visit(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)))

    visit(tree, False)
    return found


def test_the_layers_are_folders_and_nothing_is_loose_at_the_top():
    loose = sorted(m for m in MODULES if m.count(".") == 1 and m.split(".")[1] not in LAYERS
                   and m != "tui_irl.__main__")
    assert loose == []
    assert {m.split(".")[1] for m in MODULES if m.count(".") >= 1} - {"__main__"} == set(LAYERS)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_higher_layer(module):
    upward = [f"line {line}: {target}" for target, line, *_ in imports(module)
              if target.startswith("tui_irl") and layer_of(target) > layer_of(module)]
    assert upward == [], f"{module} ({LAYERS[layer_of(module)] if layer_of(module) < len(LAYERS) else 'top'})"


def test_no_import_circle_even_through_imports_inside_functions():
    graph = {m: {t for t, *_ in imports(m) if t in MODULES and t != m and not m.startswith(t + ".")}
             for m in MODULES}
    circles: list[list[str]] = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def walk(m: str) -> None:
        state[m] = 1
        path.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                circles.append(path[path.index(t):] + [t])
            elif t not in state:
                walk(t)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            walk(m)
    assert circles == []


def test_an_import_inside_a_function_says_why():
    """Imports inside functions are kept for start-up time (or an optional library): a comment says so."""
    silent = []
    for module, path in MODULES.items():
        lines = path.read_text().splitlines()
        for _target, line, in_function, text, last in imports(module):
            if in_function and not said_why(lines, line, last):
                silent.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {text.strip()}")
    assert silent == []


def said_why(lines: list[str], first: int, last: int) -> bool:
    """Whether the import on lines ``first``..``last`` (1-based), or the imports just above it, has a comment."""
    if any("#" in lines[k] for k in range(first - 1, last)):
        return True
    j = first - 2
    while j >= 0 and lines[j].strip().startswith(("from ", "import ")):  # the block of imports it follows
        if "#" in lines[j]:
            return True
        j -= 1
    return j >= 0 and lines[j].strip().startswith("#")
