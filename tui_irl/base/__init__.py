"""The bottom layer: helpers every other layer may use.

Errors, bounds, files and atomic writes, locks, safe text, lazy exports; it imports nothing else
of tui-irl.
"""
