"""What a valid value is, for every check in the package: the agent's config, the run config and the env's.

A :class:`Rule` is a test and the words that name it; the config fields carry one each, their errors say
``<name> must be <description>, got <value>``, and ``docs/CONFIG.md`` prints the same words.

>>> number_in(0, 1, low_open=True).check("learning_rate", 0)
Traceback (most recent call last):
ValueError: learning_rate must be in (0, 1], got 0
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable
from typing import Any

import numpy as np


def is_number(value: Any, *, finite: bool = False) -> bool:
    """A real number (NumPy's included), not a bool; with ``finite``, neither NaN nor infinite."""
    if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
        return False
    return not finite or math.isfinite(value)


def is_int(value: Any) -> bool:
    """An integer (NumPy's included), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


@dataclasses.dataclass(frozen=True)
class Rule:
    """A test of a value, and what it asks for in words (``"in [0, 1]"``)."""

    test: Callable[[Any], bool]
    description: str

    def __call__(self, value: Any) -> bool:
        return bool(self.test(value))

    def check(self, name: str, value: Any) -> None:
        """Raise ``ValueError("<name> must be <description>, got <value>")`` unless ``value`` passes."""
        if not self(value):
            raise ValueError(f"{name} must be {self.description}, got {value!r}")


def number_in(low: float, high: float, *, low_open: bool = False, high_open: bool = False) -> Rule:
    """A number in ``[low, high]``, each end left out if open."""

    def test(value: Any) -> bool:
        if not is_number(value):
            return False
        above = value > low if low_open else value >= low
        below = value < high if high_open else value <= high
        return above and below

    return Rule(test, f"in {'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}")


def int_in(low: int, high: int | None = None) -> Rule:
    """An int ``>= low`` (and ``<= high`` if given)."""
    words = f"an int >= {low}" if high is None else f"an int in [{low}, {high}]"
    return Rule(lambda value: is_int(value) and value >= low and (high is None or value <= high), words)


def one_of(*choices: Any) -> Rule:
    """One of ``choices``."""
    return Rule(lambda value: value in choices, f"one of {choices}")


NON_NEGATIVE = Rule(lambda value: is_number(value) and value >= 0, ">= 0")
NON_POSITIVE = Rule(lambda value: is_number(value) and value <= 0, "<= 0")
POSITIVE_INT = Rule(lambda value: is_int(value) and value > 0, "a positive int")
NON_NEGATIVE_INT = Rule(lambda value: is_int(value) and value >= 0, "a non-negative int")
BOOLEAN = Rule(lambda value: isinstance(value, (bool, np.bool_)), "True or False")
