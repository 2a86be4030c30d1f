"""mkdocs hook: render the $...$ and $$...$$ math of the pages as MathML at build time.

pymdownx.arithmatex (generic mode) protects the TeX from Markdown and wraps it
in ``<span class="arithmatex">\\(...\\)</span>`` or ``<div class="arithmatex">\\[...\\]</div>``.
Here latex2mathml turns each into MathML, which browsers render natively: the
site needs no MathJax/KaTeX script, so neither the build nor a reader fetches
anything. TeX that latex2mathml cannot convert, or a command it does not know, is a
warning naming the page,
so ``mkdocs build --strict`` fails on it.
"""
from __future__ import annotations

import html
import logging
import re

from latex2mathml.converter import convert

# A child of mkdocs' logger, so that --strict counts its warnings.
log = logging.getLogger("mkdocs.hooks.mathml")

_MATH = re.compile(
    r'<span class="arithmatex">\\\((?P<inline>.*?)\\\)</span>'
    r'|<div class="arithmatex">\\\[(?P<block>.*?)\\\]</div>',
    re.S,
)
_UNKNOWN = re.compile(r">(\\[A-Za-z]+)")


def to_mathml(content: str, where: str = "?") -> str:
    """``content`` (HTML from arithmatex) with every math span replaced by MathML."""

    def replace(m: re.Match) -> str:
        block = m.group("block") is not None
        tex = html.unescape(m.group("block") if block else m.group("inline")).strip()
        try:
            out = convert(tex, display="block" if block else "inline")
        except Exception as exc:  # latex2mathml raises several unrelated types for bad TeX
            log.warning("mathml: %s: cannot render the math %r as MathML (%s: %s)", where, tex, type(exc).__name__, exc)
            return m.group(0)
        # latex2mathml passes a command it does not know through as text (<mi>\foo</mi>);
        # a backslash it does know is written as the entity &#x0005C;.
        unknown = _UNKNOWN.findall(out)
        if unknown:
            log.warning("mathml: %s: unknown TeX command(s) %s in %r", where, ", ".join(unknown), tex)
            return m.group(0)
        return out

    return _MATH.sub(replace, content)


def on_page_content(html_content, page, config, files):
    return to_mathml(html_content, page.file.src_uri)
