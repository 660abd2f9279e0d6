"""Registers ``tui_irl/Warehouse-v0`` with Gymnasium when ``tui_irl`` is imported.

Gymnasium 1.x finds a third-party environment id only once the package that registers it has
been imported (``import tui_irl``, ``gym.register_envs(tui_irl)`` or the id
``tui_irl:tui_irl/Warehouse-v0``). ``tui_irl/__init__.py`` calls :func:`install`: if
Gymnasium's registry is loaded already, the warehouse is registered at once; otherwise a
one-shot finder on ``sys.meta_path`` waits for ``gymnasium.envs`` to be imported and registers
it then. Importing Gymnasium takes about 130 ms, which ``tui-irl --help`` and the app's first
screen do not need, so it is never imported here. The registration names the environment by a
string entry point (:data:`ENTRY_POINT`), so it loads nothing of tui-irl either.

This module imports only the standard library, and a failed registration never breaks
``import gymnasium``.
"""

from __future__ import annotations

import sys
from importlib.util import find_spec
from typing import TYPE_CHECKING, Any, cast

if TYPE_CHECKING:
    from importlib.abc import Loader

ENV_ID = "tui_irl/Warehouse-v0"
"""The id under which :class:`~tui_irl.core.env.WarehouseEnv` is registered with Gymnasium."""

ENTRY_POINT = "tui_irl.core.gym_env:WarehouseEnv"
"""The environment's constructor as Gymnasium's ``module:attribute`` string."""

MAX_EPISODE_STEPS = 120
"""The episode limit ``gym.make`` applies (Gymnasium's ``TimeLimit``): the reference study's."""

_TARGET = "gymnasium.envs"


def register_envs() -> None:
    """Register the warehouse with Gymnasium's registry, once (a second call changes nothing)."""
    from gymnasium.envs.registration import register, registry  # start-up time: Gymnasium loads only to register

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point=ENTRY_POINT, max_episode_steps=MAX_EPISODE_STEPS)


class _Loader:
    """Runs the real loader of ``gymnasium.envs``, then registers the warehouse."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def create_module(self, spec: Any) -> Any:
        return self._inner.create_module(spec)

    def exec_module(self, module: Any) -> None:
        self._inner.exec_module(module)
        try:
            register_envs()
        except Exception:  # noqa: BLE001 - a failed registration must never break `import gymnasium`
            pass

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


class _Finder:
    """A one-shot ``sys.meta_path`` finder that wraps the loader of ``gymnasium.envs``."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != _TARGET:
            return None
        uninstall()

        try:
            spec = find_spec(name)
        except Exception:  # noqa: BLE001 - leave the import to the normal machinery
            return None
        if spec is None or spec.loader is None:
            return None
        # typeshed types a spec's loader as importlib.abc.Loader; the import system needs only
        # create_module and exec_module, and importing importlib.abc here would cost start-up time.
        spec.loader = cast("Loader", _Loader(spec.loader))
        return spec


def install() -> None:
    """Register the warehouse as soon as Gymnasium is imported (now, if it already is)."""
    if _TARGET in sys.modules:
        try:
            register_envs()
        except Exception:  # noqa: BLE001
            pass
        return
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())


def uninstall() -> None:
    """Take the finder off ``sys.meta_path`` again."""
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _Finder)]
