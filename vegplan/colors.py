"""Colour validation for scenario files, exactly as matplotlib reads colours, without importing
matplotlib for the common case.

Hex colours (``#rgb``, ``#rgba``, ``#rrggbb``, ``#rrggbbaa``) are checked here directly; any other
string (a CSS4 or X11 name such as ``"olivedrab"``, ``"tab:green"``, ``"xkcd:moss green"``,
``"C3"``, a grey level ``"0.4"``) is asked of ``matplotlib.colors.is_color_like``, imported only
then. The scenario loader calls :func:`is_color` so that a colour matplotlib cannot read is
refused at load, not after planning; this module imports nothing of vegplan, so it sits in the
bottom layer beside the other values (:mod:`vegplan.plot.colors` re-exports it).
"""

from __future__ import annotations

import re

__all__ = ["is_color"]

_HEX = re.compile(r"#(?:[0-9a-fA-F]{3,4}|[0-9a-fA-F]{6}|[0-9a-fA-F]{8})")


def is_color(value: object) -> bool:
    """True when matplotlib reads ``value`` (a string) as a colour.

    Examples
    --------
    >>> is_color("#7cb342"), is_color("#7cb34"), is_color(3)
    (True, False, False)
    """
    if not isinstance(value, str) or not value or len(value) > 100 or "\0" in value:
        return False
    if _HEX.fullmatch(value):
        return True
    if value.startswith("#"):
        return False
    from matplotlib.colors import is_color_like

    try:
        return bool(is_color_like(value))
    except Exception:  # matplotlib's parser on a string it has no rule for
        return False
