"""argparse types for the command line's numbers: a bad value is a one-line usage error."""

from __future__ import annotations

import argparse
import math

__all__ = ["positive_int", "non_negative_int", "non_negative_float", "positive_float", "fraction"]


def _number(text: str, kind: type) -> float | int:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
    if isinstance(value, float) and math.isnan(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a number")
    return value


def _at_least(text: str, kind: type, low: int) -> float | int:
    value = _number(text, kind)
    if value < low:
        raise argparse.ArgumentTypeError(f"must be at least {low}, got {text}")
    return kind(value)


def positive_int(text: str) -> int:
    """An integer >= 1 (counts, workers)."""
    return _at_least(text, int, 1)


def non_negative_int(text: str) -> int:
    """An integer >= 0."""
    return _at_least(text, int, 0)


def non_negative_float(text: str) -> float:
    """A number >= 0 (seconds); ``inf`` allowed."""
    return _at_least(text, float, 0)


def positive_float(text: str) -> float:
    """A finite number > 0 (learning rates)."""
    value = _number(text, float)
    if not (0 < value < math.inf):
        raise argparse.ArgumentTypeError(f"must be a finite number above 0, got {text}")
    return float(value)


def fraction(text: str) -> float:
    """A number in [0, 1]."""
    value = _number(text, float)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must be between 0 and 1, got {text}")
    return float(value)
