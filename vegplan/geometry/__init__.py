"""Geometry: polygon rasters (numpy/shapely) and oriented footprint queries (python-fcl).

This package is the only place in vegplan that imports ``fcl``; the FCL parts and the compiled
(numba) raster load on first use, so that importing vegplan stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .footprint import HUSKY, Footprint

__all__ = ["obstacle_cells", "Footprint", "HUSKY", "CollisionWorld", "ContactSensor"]

if TYPE_CHECKING:
    from .collision import CollisionWorld
    from .raster import obstacle_cells
    from .contact import ContactSensor


def __getattr__(name: str):
    if name == "obstacle_cells":
        from . import raster

        return raster.obstacle_cells
    if name == "CollisionWorld":
        from . import collision

        return getattr(collision, name)
    if name == "ContactSensor":
        from . import contact

        return contact.ContactSensor
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
