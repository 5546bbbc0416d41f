"""Reading the project's own JSON files (manifests, cards, model configs)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from mustpass.errors import MustpassError


def read_json(path: str | os.PathLike[str], error: type[MustpassError] = MustpassError) -> Any:
    """The parsed content of ``path``; a file that is not UTF-8 JSON raises ``error``
    naming the file and the parser's complaint (never a traceback)."""
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{p}: not valid JSON ({exc})") from None
