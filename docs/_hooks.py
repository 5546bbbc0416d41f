"""MkDocs hooks for the mustpass site.

Two jobs:

* The package's docstrings cross-reference with Sphinx roles (``:class:`~mustpass.Planner```),
  which Markdown renders as the role's name followed by a code span. ``on_page_content``
  drops the role and, for ``~``-prefixed targets, keeps only the last component, as Sphinx
  would.
* A study page (``docs/studies/<name>.md``) is the line ``--8<-- "studies/<name>/README.md"``.
  The README is written to be read in the repository, so its relative links name files
  there (``results/x.md``, ``../other/README.md``, ``../../results/...``). ``on_page_markdown``
  includes it with those links rewritten for the site: a link to another study's README
  goes to that study's page, a link to a page of ``docs/`` to that page, and a link to any
  other file of the repository to a copy of that file in the site (Markdown files become
  pages outside the navigation, with their own links rewritten the same way; a target that
  is not in the site then stays as its repository path in a code span). ``on_files`` adds
  those copies. A link to a file that does not exist is left alone, so the strict build
  reports it.
"""

from __future__ import annotations

import logging
import os
import posixpath
import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files, InclusionLevel

ROOT = Path(__file__).resolve().parents[1]

_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj|const):<code>(~?)([^<]+)</code>")
#: ``--8<-- "path"`` alone on a line: a study page's include.
_INCLUDE = re.compile(r'^--8<--\s+"([^"]+)"\s*$', re.MULTILINE)
#: Markdown links and images, ``[text](target)`` / ``![alt](target "title")``, outside code.
_LINK = re.compile(r'(!?)\[((?:[^\]`]|`[^`]*`)*)\]\(\s*<?([^)\s>]+)>?(\s+"[^"]*")?\s*\)')
_SCHEME = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)
log = logging.getLogger("mkdocs.hooks.mustpass")

#: Repository paths whose copies ``on_files`` added, for ``on_page_markdown``.
_COPIED: set[str] = set()


def _short(match: re.Match[str]) -> str:
    tilde, target = match.groups()
    return f"<code>{target.rsplit('.', 1)[-1] if tilde else target}</code>"


def on_page_content(html: str, **kwargs: Any) -> str:
    """Rewrite Sphinx roles left in rendered docstrings as plain code spans."""
    return _ROLE.sub(_short, html)


def _repo_target(source: str, target: str) -> tuple[str, str] | None:
    """``(repository path, '#anchor' or '')`` of a relative link in the repository file
    ``source``; ``None`` for URLs, pure anchors and paths outside the repository."""
    if _SCHEME.match(target) or target.startswith(("#", "/")):
        return None
    path, sep, anchor = target.partition("#")
    resolved = posixpath.normpath(posixpath.join(posixpath.dirname(source), path))
    if resolved.startswith("../"):
        return None
    return resolved, sep + anchor


def _site_uri(repo_path: str) -> str | None:
    """The site file that stands for ``repo_path``: a study's page for its README, a page
    of ``docs/`` for itself, the copy of any other file (``None`` when not copied)."""
    m = re.fullmatch(r"studies/([^/]+)/README\.md", repo_path)
    if m and (ROOT / "docs" / "studies" / f"{m.group(1)}.md").is_file():
        return f"studies/{m.group(1)}.md"
    if repo_path.startswith("docs/") and (ROOT / repo_path).is_file():
        return repo_path[len("docs/"):]
    return repo_path if repo_path in _COPIED else None


def _rewrite(text: str, source: str, page_uri: str) -> str:
    """``text`` of the repository file ``source`` with its relative links made to work
    from the site page ``page_uri``."""

    def one(match: re.Match[str]) -> str:
        bang, label, target, title = match.groups()
        hit = _repo_target(source, target)
        if hit is None or not (ROOT / hit[0]).exists():
            return match.group(0)  # a URL, an anchor, or a broken link for the build to report
        uri = _site_uri(hit[0])
        if uri is None:
            path = f"`{hit[0]}`"
            return path if label.strip("`") in (target, hit[0]) else f"{label} ({path})"
        link = posixpath.relpath(uri, posixpath.dirname(page_uri) or ".") + hit[1]
        return f"{bang}[{label}]({link}{title or ''})"

    return _LINK.sub(one, text)


def _linked_files(source: str) -> list[str]:
    """Repository files (not study READMEs or docs pages) linked from ``source``."""
    out = []
    for match in _LINK.finditer((ROOT / source).read_text(encoding="utf-8")):
        hit = _repo_target(source, match.group(3))
        if hit and (ROOT / hit[0]).is_file() and not re.fullmatch(r"studies/[^/]+/README\.md", hit[0]) \
                and not hit[0].startswith("docs/"):
            out.append(hit[0])
    return out


def on_files(files: Files, config: Any, **kwargs: Any) -> Files:
    """Copy into the site the repository files the study READMEs link to."""
    _COPIED.clear()
    wanted: list[str] = []
    for page in sorted((ROOT / "docs" / "studies").glob("*.md")):
        for include in _INCLUDE.findall(page.read_text(encoding="utf-8")):
            if (ROOT / include).is_file():
                wanted += _linked_files(include)
    for repo_path in dict.fromkeys(wanted):
        if files.get_file_from_path(repo_path) is None:
            _COPIED.add(repo_path)
    for repo_path in sorted(_COPIED):
        if repo_path.endswith(".md"):
            content = _rewrite((ROOT / repo_path).read_text(encoding="utf-8"), repo_path, repo_path)
            files.append(File.generated(config, repo_path, content=content, inclusion=InclusionLevel.NOT_IN_NAV))
        else:
            files.append(File.generated(config, repo_path, abs_src_path=os.fspath(ROOT / repo_path)))
    return files


def on_page_markdown(markdown: str, page: Any, **kwargs: Any) -> str:
    """Include a study's README in its page, with its links rewritten for the site."""
    uri = page.file.src_uri
    if not uri.startswith("studies/") or uri.count("/") != 1:
        return markdown

    def include(match: re.Match[str]) -> str:
        source = match.group(1)
        if not (ROOT / source).is_file():
            log.warning(f"{uri}: the included file {source} does not exist")  # fails a strict build
            return match.group(0)
        return _rewrite((ROOT / source).read_text(encoding="utf-8"), source, uri)

    return _INCLUDE.sub(include, markdown)
