"""Re-exports of :mod:`vegplan.sim.base`, the simulator interface (this path keeps working)."""

from __future__ import annotations

from ..sim.base import Command, Proprioception, SimWorld, Simulator, limit_command, wrap_angle

__all__ = ["Command", "Proprioception", "SimWorld", "Simulator", "limit_command", "wrap_angle"]
