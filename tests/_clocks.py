"""A stand-in for the ``time`` module in tests of time limits."""

from __future__ import annotations

__all__ = ["Ticks"]


class Ticks:
    """A clock that advances one unit each time it is read: a deadline in ticks stops a search
    after a fixed amount of work, whatever the machine's load."""

    def __init__(self, start: float = 0.0) -> None:
        self.now = start

    def perf_counter(self) -> float:
        self.now += 1.0
        return self.now
