"""Baselines a learning mission is compared with (DESIGN "Simulation and the mission loop").

Each baseline says what the robot believes the obstacles cost when it sets off and whether it
learns from what it measures. They run in the same mission runner and simulator as vegplan's own
loop (``learning``), on the same hidden truth for a seed, so their times compare directly.

- ``learning``: vegplan's loop: instance costs drawn from the beliefs, every measurement fused
  into its type's belief, untouched instances of the type redrawn, replanned.
- ``obstacle-layer``: every obstacle lethal, as a perception-only planner (on ``field`` there is
  no path: the seed paper's Figure 2). Never learns.
- ``prior-only``: the same initial draw as ``learning``, never updated.
- ``oracle``: plans on the true costs (``254 x true slowdown``): the reference of regret (the cheapest
  plan; another mission's driven time can come out a hair below its through the follower's dynamics).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..beliefs import InstanceCosts
from ..costs import LETHAL
from ..errors import VegplanError
from ..sim.base import SimWorld

__all__ = ["Baseline", "BASELINES", "get_baseline", "UnknownBaselineError"]


class UnknownBaselineError(VegplanError, KeyError):
    """A baseline name that is not in :data:`BASELINES`."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


@dataclass(frozen=True)
class Baseline:
    """What the robot believes at the start of a mission, and whether it learns.

    Attributes
    ----------
    name : str
    summary : str
    learns : bool
        True when measurements update the beliefs and the costmap.
    initial : callable
        ``initial(drawn, world) -> costs``: the obstacle costs (costmap units) the first plan
        uses, from the instance costs drawn from the beliefs and the hidden world.
    """

    name: str
    summary: str
    learns: bool
    initial: Callable[[InstanceCosts, SimWorld], np.ndarray]


def _drawn(drawn: InstanceCosts, world: SimWorld) -> np.ndarray:
    return np.array(drawn.costs)


def _lethal(drawn: InstanceCosts, world: SimWorld) -> np.ndarray:
    return np.full(len(drawn.types), LETHAL)


def _truth(drawn: InstanceCosts, world: SimWorld) -> np.ndarray:
    return world.true_costs()


BASELINES: dict[str, Baseline] = {b.name: b for b in (
    Baseline("learning", "vegplan's loop: costs drawn from the beliefs, learned from proprioception", True, _drawn),
    Baseline("obstacle-layer", "every obstacle lethal, as a perception-only planner; never learns", False, _lethal),
    Baseline("prior-only", "plans on costs drawn from the priors; never learns", False, _drawn),
    Baseline("oracle", "plans on the true costs: the reference of regret", False, _truth),
)}
"""The baselines by name."""


def get_baseline(name: str) -> Baseline:
    """The baseline called ``name``.

    Raises
    ------
    UnknownBaselineError
        Naming the known baselines (and the closest match).
    """
    try:
        return BASELINES[name]
    except KeyError:
        close = difflib.get_close_matches(str(name), list(BASELINES), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise UnknownBaselineError(f"unknown baseline {name!r}{hint} known: {', '.join(BASELINES)}") from None
