"""tui-irl: a terminal laboratory for interactive reinforcement learning.

The package is layered; imports point downward only::

    cli (the command line) ─ app (Textual) ─ web (textual-serve) ─ window (pygame)
        ─ analysis ─ session ─ core ─ base

``tui_irl.core``, ``tui_irl.session`` and ``tui_irl.analysis`` need only numpy (and scipy for
the analysis); importing this top-level package imports nothing heavy, so ``tui-irl --help``
stays fast.

Importing it registers the warehouse with Gymnasium as ``tui_irl/Warehouse-v0``: at once if
Gymnasium is imported already, otherwise the moment it is (see :mod:`tui_irl.core.registration`).
So ``import tui_irl`` then ``gym.make("tui_irl/Warehouse-v0")``, ``gym.register_envs(tui_irl)``
and ``gym.make("tui_irl:tui_irl/Warehouse-v0")`` all work.
"""

from tui_irl.base.version import __version__
from tui_irl.core.registration import install as _register_with_gymnasium

__all__ = ["__version__"]

_register_with_gymnasium()
