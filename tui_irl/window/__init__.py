"""The optional pygame window: the reference study's view of the warehouse, beside the app.

It runs in a process of its own (:mod:`tui_irl.window.process`), fed by the session through a
pipe (:mod:`tui_irl.window.client`), so that a slow, closed or crashed window never blocks the
terminal session. Pictures of logged states can be saved without pygame at all
(:mod:`tui_irl.analysis.snapshot`).
"""
