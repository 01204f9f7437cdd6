"""Who set the speed: what one sample of several overlapped, unmeasured obstacles says of them.

When the robot's footprint overlaps several unmeasured obstacles at once, the worst of them sets
the speed, so the sample (``u``, costmap units, std ``noise``) is an upper bound of every one of
them and, most likely, a draw of one. The functions here are pure: they take the beliefs
(:class:`~vegplan.conjugate.NIG` per type) and return what :class:`~vegplan.learners.explore.
ExploreLearner` fuses.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from ..conjugate import NIG, _inverse_mills
from ..costs import FREE, LETHAL

__all__ = ["EMAX", "p_worst", "attribute", "expected_given_max"]

EMAX = (0.0, 0.0, 0.5642, 0.8463, 1.0294, 1.1630, 1.2672, 1.3522, 1.4236)
"""E[max of n standard normals], n = 0..8 (beyond: ``sqrt(2 ln n)``)."""

Draw = tuple[str, float, float]
"""A sample taken as a draw of a type: (type, value in costmap units, weight)."""


def _phi_cdf(z: float) -> float:
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


def p_worst(means: Sequence[float], stds: Sequence[float], u: float) -> list[float]:
    """For overlapped instances ``N(means[j], stds[j]^2)`` (costmap units) of which the worst cost
    ``u``: each one's chance of being that worst, proportional to its density at ``u`` times the
    others' chance of being below it (computed in logs)."""
    zs = [(u - m) / s for m, s in zip(means, stds)]
    below = [math.log(max(_phi_cdf(z), 1e-300)) for z in zs]
    logs = [-0.5 * z * z - math.log(s) + sum(b for k, b in enumerate(below) if k != j)
            for j, (z, s) in enumerate(zip(zs, stds))]
    top = max(logs)
    w = [math.exp(v - top) for v in logs]
    norm = sum(w)
    return [x / norm for x in w]


def _expected_max(n: int) -> float:
    return EMAX[n] if n < len(EMAX) else math.sqrt(2.0 * math.log(n))


def _likeliest_worst(nig: Mapping[str, NIG], types: Sequence[str], open_: list[int], u: float,
                     noise: float) -> tuple[int, float]:
    """The instance of ``open_`` most likely to have set the speed, and that probability."""
    p = dict(zip(open_, p_worst([nig[types[j]].mu for j in open_],
                                [math.hypot(nig[types[j]].predictive_std, noise) for j in open_], u)))
    best = max(open_, key=lambda j: (p[j], -j))
    return best, p[best]


def attribute(nig: Mapping[str, NIG], types: Sequence[str], open_: list[int], u: float, noise: float
              ) -> tuple[Draw | None, list[str], dict[str, Any]]:
    """What one overlapped sample of the unmeasured instances ``open_`` at ``u`` (costmap units,
    std ``noise``) says of their types, given the beliefs ``nig``.

    Instances of one type: the worst of them set the speed, so the sample is the type's largest
    of ``n`` draws, fused as one draw of the type less the expected excess of a maximum (without
    it, "each at most" alone biases the type low, bound after bound). Of several types, one of
    them set the speed: the one most likely to (its density at the sample times the others'
    chance of being below it) takes the sample as a draw of its type, weighted by that
    probability, when it is at least 0.5; the other types are bounded by the sample.

    Returns
    -------
    draw : (type, value, weight) or None
        A draw of the type that most likely set the speed.
    capped : list of str
        The other types, each bounded above by ``u``.
    info : dict
        ``max_type`` and ``max_probability`` when a type of several took the draw.
    """
    kinds = {types[j] for j in open_}
    if len(kinds) == 1 and len(open_) >= 2:
        (t,) = kinds
        return (t, u - nig[t].spread * _expected_max(len(open_)), 1.0), [], {}
    draw = None
    info: dict[str, Any] = {}
    rest = list(open_)
    if len(open_) >= 2:
        best, p_best = _likeliest_worst(nig, types, open_, u, noise)
        if p_best >= 0.5:
            t = types[best]
            draw = (t, u, p_best)
            rest = [j for j in open_ if types[j] != t]
            info = {"max_type": t, "max_probability": p_best}
    return draw, list(dict.fromkeys(types[j] for j in rest)), info


def expected_given_max(nig: Mapping[str, NIG], types: Sequence[str], open_: list[int], u: float, noise: float,
                       guess: np.ndarray | None) -> np.ndarray:
    """Each overlapped instance's expected cost given that the worst of them cost ``u``.

    Instance ``j`` (``N(m_j, s_j^2)``: its earlier guess or its type's mean, the type's
    predictive std) is the worst with probability ``P_j``, proportional to its density at
    ``u`` times the others' chance of being below it; otherwise it is below ``u``. So
    ``E[c_j] = P_j u + (1 - P_j) E[c_j | c_j <= u]`` (a truncated Gaussian's mean).

    Parameters
    ----------
    guess : numpy.ndarray or None
        Every instance's earlier guess (NaN: none); written in place and returned. None starts
        a new array of NaN.
    """
    out = np.full(len(types), np.nan) if guess is None else guess
    ms, ss = [], []
    for j in open_:
        n = nig[types[j]]
        ms.append(n.mu if np.isnan(out[j]) else float(out[j]))
        ss.append(math.hypot(n.predictive_std, noise))
    for j, m, s, p in zip(open_, ms, ss, p_worst(ms, ss, u)):
        below = m - s * _inverse_mills((u - m) / s)
        out[j] = min(max(p * u + (1.0 - p) * below, FREE), LETHAL - 1.0)
    return out
