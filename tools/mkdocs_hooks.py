"""MkDocs hooks for the documentation site (``hooks:`` in mkdocs.yml).

The docstrings cross-reference with Sphinx roles (``:func:`read_log```, ``:class:`~.log.LogWriter```);
mkdocstrings renders them as the role's name before the code. On the API pages the role's name
is dropped and ``~`` shows the last part of the name only, as Sphinx shows them.
"""

from __future__ import annotations

import re

ROLE = re.compile(r":(?:mod|func|class|meth|attr|data|exc|obj):(?=<code>)")
TILDE = re.compile(r"<code>~(?:[\w.]*\.)?(\w+)</code>")


def on_page_content(html: str, **_) -> str:
    """The page's HTML with Sphinx roles shown as Sphinx shows them."""
    return TILDE.sub(r"<code>\1</code>", ROLE.sub("", html))
