"""Tell an absent pygame from a broken one, and say how to repair the broken one.

pygame and pygame-ce are different distributions that install into the same ``pygame/``
folder. With both installed (``gymnasium[toy-text]`` pulls in pygame, a user may have added
pygame-ce), uninstalling either removes files the other one still needs: ``import pygame`` then
fails half-way, or imports an empty namespace package with no ``display``. This module turns
that into one clear sentence with the fix, for the window to report.
"""

from __future__ import annotations

import importlib.util
from types import ModuleType

FIX = "pip uninstall -y pygame pygame-ce && pip install pygame"
"""The repair: remove both distributions' files, then install one of them again."""


def broken(detail: str) -> str:
    """The message for a pygame installation that is present but does not work."""
    return (f"pygame is installed but broken ({detail}); pygame and pygame-ce share the pygame/ folder, "
            f"so uninstalling one breaks the other. Repair it with: {FIX}")


def spec_problem(spec) -> str | None:
    """A broken install visible without importing: ``pygame/`` without its ``__init__.py``."""
    if spec is not None and spec.origin in (None, "namespace") and spec.submodule_search_locations is not None:
        return broken("the pygame folder has no __init__.py")
    return None


def module_problem(module: ModuleType) -> str | None:
    """A broken install visible after importing: a module without pygame's parts."""
    if getattr(module, "__file__", None) is None or not hasattr(module, "display"):
        return broken("import pygame gives a module without pygame.display")
    return None


def import_pygame() -> tuple[ModuleType | None, str | None]:
    """Import pygame: ``(pygame, None)``, or ``(None, why it cannot be used)``."""
    try:
        spec = importlib.util.find_spec("pygame")
    except (ImportError, ValueError) as exc:
        return None, broken(f"{type(exc).__name__}: {exc}")
    if spec is None:
        return None, "pygame is not installed (pip install pygame)"
    problem = spec_problem(spec)
    if problem:
        return None, problem
    try:
        import pygame  # optional: pygame may be missing; checked here
    except Exception as exc:  # noqa: BLE001 - whatever a half-removed package raises
        return None, broken(f"import pygame failed: {type(exc).__name__}: {exc}")
    problem = module_problem(pygame)
    return (None, problem) if problem else (pygame, None)
