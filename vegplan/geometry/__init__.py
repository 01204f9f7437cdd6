"""Geometry: polygon rasters (numpy/shapely) and oriented footprint queries (python-fcl).

This package is the only place in vegplan that imports ``fcl``; the FCL parts load on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .footprint import HUSKY, Footprint
from .raster import obstacle_cells

__all__ = ["obstacle_cells", "Footprint", "HUSKY", "CollisionWorld", "ContactSensor"]

if TYPE_CHECKING:
    from .collision import CollisionWorld
    from .contact import ContactSensor


def __getattr__(name: str):
    if name == "CollisionWorld":
        from . import collision

        return getattr(collision, name)
    if name == "ContactSensor":
        from . import contact

        return contact.ContactSensor
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
