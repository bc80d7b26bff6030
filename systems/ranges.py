"""The documented range of every physical and numerical parameter, checked at load.

A config dataclass lists its ranges once, ``RANGES = {field: Range(low, high, why)}``;
``range_problems`` checks them (a list field element by element) with one-line messages,
and ``docs/scenarios.md`` renders them as a table (``range_rows``). A range says what the
simulation can resolve and what fits in memory and time, not what is sensible for one
experiment.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Range(NamedTuple):
    low: float
    high: float
    why: str
    open_low: bool = False  # low itself excluded


def range_problems(config, prefix: str) -> list[str]:
    """What in ``config`` lies outside its class's ``RANGES`` (or is not a finite number);
    an optional value left unset (None) is not checked."""
    problems = []
    for name, limits in type(config).RANGES.items():
        value = getattr(config, name)
        if value is None:
            continue
        values = np.atleast_1d(np.asarray(value, dtype=float)) if not isinstance(
            value, str) else np.array([np.nan])
        low_ok = values > limits.low if limits.open_low else values >= limits.low
        if values.size and not (np.all(np.isfinite(values) | np.isinf(limits.high))
                                and np.all(low_ok) and np.all(values <= limits.high)):
            bracket = "(" if limits.open_low else "["
            problems.append(f"{prefix}{name} must be in {bracket}{limits.low:g}, "
                            f"{limits.high:g}] ({limits.why}), got {value}")
    return problems


def range_rows(config_type: type, prefix: str) -> list[list[str]]:
    """The rows of the docs' ranges table for ``config_type``."""
    return [[f"`{prefix}{name}`", f"{'(' if r.open_low else '['}{r.low:g}, {r.high:g}]",
             r.why] for name, r in config_type.RANGES.items()]
