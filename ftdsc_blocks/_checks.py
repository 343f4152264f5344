"""Argument checks shared by the block factories.

Every check raises at build time with a message that names the parameter
and says what was expected, so a bad value never reaches a simulation.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np


def _real(name: str, value) -> float:
    """Return ``value`` as a finite float or raise ``TypeError``/``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def _positive(name: str, value) -> float:
    """A real number > 0."""
    value = _real(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be positive, got {value}")
    return value


def _nonnegative(name: str, value) -> float:
    """A real number >= 0."""
    value = _real(name, value)
    if value < 0:
        raise ValueError(f"{name} must be non-negative, got {value}")
    return value


def _open_unit(name: str, value) -> float:
    """A real number in the open interval (0, 1)."""
    value = _real(name, value)
    if not 0.0 < value < 1.0:
        raise ValueError(f"{name} must lie in the open interval (0, 1), got {value}")
    return value


def _per_step(name: str, value, length: int, first: int, check) -> list:
    """Broadcast a scalar or check a sequence of ``length`` entries.

    Entries are numbered from ``first`` in error messages, following the
    paper's indices (``K1``, ``tau2``, ...). ``check(label, entry)``
    validates one entry and returns it converted.
    """
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        values = [value] * length
    else:
        values = list(value)
        if len(values) != length:
            raise ValueError(
                f"{name} must have {length} entries "
                f"({name}{first}..{name}{first + length - 1}), got {len(values)}"
            )
    return [check(f"{name}{first + k}", v) for k, v in enumerate(values)]


def _finite_at(label: str, fun, arg, where: str) -> None:
    """Evaluate a user's function once; it must give a finite real number."""
    try:
        value = fun(arg)
    except Exception as exc:  # report the user's error with its place
        raise ValueError(f"{label} failed when evaluated {where}: {exc!r}") from exc
    if np.ndim(value) != 0 or not np.isfinite(value):
        raise ValueError(f"{label} must return a finite real number; {where} it gave {value!r}")
