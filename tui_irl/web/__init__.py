"""The web server: the app in a browser (``tui-irl serve``, ``tui-irl study serve``).

textual-serve runs the sessions; this package adds its pages and checks what a browser sends.
"""
