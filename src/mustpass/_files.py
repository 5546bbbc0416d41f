"""Writing the files that mustpass produces (datasets, cards, models) safely.

This module imports nothing of mustpass beyond :mod:`mustpass._version`, so any
module may use it.
"""

from __future__ import annotations

import os
from pathlib import Path

from mustpass._version import __version__

__all__ = ["write_atomic", "package_version"]


def write_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` all at once: a reader sees the old file or
    the new one, never a part. The text goes to a temporary file beside ``path``,
    is flushed to disk, then renamed over ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def package_version() -> str:
    """The mustpass version recorded in the files it writes (``mustpass.__version__``).

    >>> import mustpass
    >>> from mustpass._files import package_version
    >>> package_version() == mustpass.__version__
    True
    """
    return __version__
