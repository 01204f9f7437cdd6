"""One check for the numeric options of vegplan's parts (simulators, meter, follower, learner,
mission), so that every part refuses a bad value alike: a bool, a string, NaN or infinity, or a
number out of range, with a message naming the option and the value."""

from __future__ import annotations

import math
from numbers import Real
from typing import Any, Iterable


def check_numbers(options: Iterable[tuple[str, Any]], *, lo: float = 0.0, strict: bool = False,
                  prefix: str = "") -> None:
    """Raise ``ValueError`` for the first ``(name, value)`` whose value is not a finite real number
    at least ``lo`` (above ``lo`` when ``strict``).

    Parameters
    ----------
    options : iterable of (str, object)
        Option names and values.
    lo : float
        The lower limit.
    strict : bool
        Whether the value must exceed ``lo`` rather than reach it.
    prefix : str
        Put before the option's name in the message (for example ``"explore learner option "``).

    Examples
    --------
    >>> check_numbers([("speed_mps", 0.5)], strict=True)
    >>> check_numbers([("speed_mps", True)], strict=True)
    Traceback (most recent call last):
    ...
    ValueError: speed_mps must be a finite number > 0, got True
    """
    for name, v in options:
        try:
            x = float(v) if isinstance(v, Real) and not isinstance(v, bool) else math.nan
        except OverflowError:  # an int beyond a float (10**400)
            x = math.nan
        if not (math.isfinite(x) and (x > lo if strict else x >= lo)):
            raise ValueError(f"{prefix}{name} must be a finite number {'>' if strict else '>='} {lo:g}, got {v!r}")
