"""Small checks used by every configuration dataclass.

Each raises a ``ValueError`` (or ``TypeError``) that names the field, the offending value
and what would be accepted, so that a typo in a scenario YAML is fixed in one try.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence
from typing import Any


def check_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number.

    Any real number is accepted, numpy scalars (``np.float32``, ``np.int64``) included;
    bools are not (``np.bool_`` is no ``numbers.Real``). ``-0.0`` comes back as ``0.0``: it
    passes every ``>= 0`` check, but a generator's ``uniform(-x, x)`` reads the sign and
    refuses ``uniform(0.0, -0.0)``.
    """
    if type(value) is float:  # the common case, without the ABC check's cost
        if math.isfinite(value):
            return value + 0.0
        raise ValueError(f"{name} must be finite, got {value!r}")
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    try:
        value = float(value)
    except OverflowError:  # a Python int beyond float64
        raise ValueError(f"{name} must be finite, got an integer of {value.bit_length()} bits "
                         "(beyond float64)") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value + 0.0  # -0.0 + 0.0 is 0.0; every other value is unchanged


def check_range(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
) -> float:
    """Check that ``value`` is a finite number inside ``[low, high]`` (bounds optional)."""
    value = check_finite(name, value)
    too_low = low is not None and (value < low if low_inclusive else value <= low)
    too_high = high is not None and (value > high if high_inclusive else value >= high)
    if too_low or too_high:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        left = "[" if low_inclusive else "("
        right = "]" if high_inclusive else ")"
        raise ValueError(f"{name} must be in {left}{lo}, {hi}{right}, got {value:g}")
    return value


def check_positive(name: str, value: Any) -> float:
    """Check that ``value`` is a finite number strictly greater than zero."""
    return check_range(name, value, 0.0, None, low_inclusive=False)


def check_non_negative(name: str, value: Any) -> float:
    """Check that ``value`` is a finite number greater than or equal to zero."""
    return check_range(name, value, 0.0, None)


def check_int_range(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """Check that ``value`` is an integer (not a bool; numpy integers too) inside
    ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value}")
    return value


def check_choice(name: str, value: Any, choices: Iterable[str]) -> str:
    """Check that ``value`` is one of ``choices`` (strings)."""
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
    return value


def check_vector(
    name: str,
    value: Any,
    length: int,
    low: float | None = None,
    high: float | None = None,
) -> tuple[float, ...]:
    """Check that ``value`` is a sequence of ``length`` finite numbers, each in range."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise TypeError(f"{name} must be a list of {length} numbers, got {value!r}")
    if len(value) != length:
        raise ValueError(f"{name} must have {length} elements, got {len(value)}: {list(value)!r}")
    return tuple(check_range(f"{name}[{i}]", v, low, high) for i, v in enumerate(value))
