"""mkdocs hook: Sphinx roles in the docstrings (:func:`relax`) shown as plain code.

The docstrings follow numpydoc and name other objects with Sphinx roles;
mkdocstrings renders the role's name as text before the code span
(":func:<code>relax</code>"). The role says nothing a reader needs, so it is
dropped and the code span kept.
"""
from __future__ import annotations

import re

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|attr|mod|data|exc|obj|const):(?=<code>)")


def strip_roles(html: str) -> str:
    """``html`` without the Sphinx role prefixes of its code spans."""
    return _ROLE.sub("", html)


def on_page_content(html, page, config, files):
    return strip_roles(html)
