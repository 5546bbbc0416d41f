"""MkDocs hooks for the mustpass site.

The package's docstrings cross-reference with Sphinx roles (``:class:`~mustpass.Planner```),
which Markdown renders as the role's name followed by a code span. This hook drops the
role and, for ``~``-prefixed targets, keeps only the last component, as Sphinx would.
"""

from __future__ import annotations

import re

_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj|const):<code>(~?)([^<]+)</code>")


def _short(match: re.Match[str]) -> str:
    tilde, target = match.groups()
    return f"<code>{target.rsplit('.', 1)[-1] if tilde else target}</code>"


def on_page_content(html: str, **kwargs: object) -> str:
    """Rewrite Sphinx roles left in rendered docstrings as plain code spans."""
    return _ROLE.sub(_short, html)
