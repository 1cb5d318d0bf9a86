"""MkDocs hook: drop the Sphinx roles (``:func:``, ``:class:``, ...) of the numpydoc
docstrings from the rendered pages, keeping the name they mark as code."""

import re

_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj):\s*(?=<code>)")


def on_page_content(html, **kwargs):
    """Remove each role written just before a ``<code>`` element."""
    return _ROLE.sub("", html)
