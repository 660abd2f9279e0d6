"""The command line: ``tui-irl`` and its subcommands, one module each.

``main`` runs them; ``parser`` declares their options.
"""
