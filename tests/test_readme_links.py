"""Every relative link of README.md points to a file or folder of the repository."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Markdown links and images: ``[text](target)`` and ``![alt](target)``; the target
#: ends at the first space (an optional title follows) or closing parenthesis.
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def relative_targets(text: str) -> list[str]:
    """The link targets of ``text`` that name a path in the repository (no URL, no
    mail address, no pure ``#anchor``), without their ``#anchor`` or ``?query``."""
    out = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE) or target.startswith("#"):
            continue
        out.append(re.split(r"[#?]", target, maxsplit=1)[0])
    return out


def test_link_pattern_finds_links_and_skips_urls() -> None:
    text = ("see [docs](docs/index.md#top), ![pic](docs/console.png \"title\"), "
            "[site](https://example.org/a.md), [anchor](#layout) and [mail](mailto:a@b.c)")
    assert relative_targets(text) == ["docs/index.md", "docs/console.png"]


def test_readme_links_resolve() -> None:
    readme = ROOT / "README.md"
    targets = relative_targets(readme.read_text(encoding="utf-8"))
    assert targets, "README.md has no relative links: the pattern is broken"
    missing = [t for t in targets if not (ROOT / t).exists()]
    assert not missing, f"README.md links to files that do not exist: {missing}"
