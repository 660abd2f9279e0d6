"""tui-irl: a terminal laboratory for interactive reinforcement learning.

The package is layered (imports point downward only)::

    cli ─ ui (Textual) ─ window (pygame) ─ analysis ─ session ─ core

``tui_irl.core``, ``tui_irl.session`` and ``tui_irl.analysis`` need only numpy and Gymnasium;
importing this top-level package imports nothing heavy at all, so ``tui-irl --help`` stays fast.
"""

__version__ = "0.1.0"
