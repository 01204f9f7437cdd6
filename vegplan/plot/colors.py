"""Colour validation as matplotlib reads colours: :func:`vegplan.colors.is_color`, re-exported
here where the plotting code and older imports find it."""

from __future__ import annotations

from ..colors import is_color

__all__ = ["is_color"]
