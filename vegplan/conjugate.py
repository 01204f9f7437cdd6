"""A type's cost belief that keeps what is unknown apart from what varies: Normal-Inverse-Gamma.

Model, for one obstacle type (costmap units): the type's mean cost ``theta`` is unknown, the
instances vary about it, ``c_i ~ N(theta, sigma^2)``, and the spread ``sigma^2`` is unknown too:

    sigma^2 ~ InvGamma(alpha, beta),     theta | sigma^2 ~ N(mu, sigma^2 / kappa)

(the conjugate prior of a Gaussian with unknown mean and variance). A measurement of one instance
is a draw ``c_i`` and updates all four numbers in closed form (:meth:`NIG.updated`); the spread is
learnt from how the measurements scatter, so it does not collapse to the measurement noise as a
single Gaussian belief's sigma does after a few observations (seed equations 1 to 3).

- :attr:`NIG.mean_std`: how uncertain the type's mean is; it shrinks as ``1 / sqrt(kappa)``;
- :attr:`NIG.spread`: the expected spread between instances, ``sqrt(E[sigma^2])``;
- :attr:`NIG.predictive_std`: the uncertainty of an unmeasured instance, from both.

An *upper bound* (the worst of several overlapped obstacles set the speed, so each costs at most
what was felt) is not conjugate; :meth:`NIG.bounded` fuses it by assumed-density filtering: the
Gaussian approximation of ``theta`` is multiplied by the bound's likelihood
``Phi((u - theta) / s)`` and moment-matched (the truncated-Gaussian update), and the result is
mapped back to ``mu`` and ``kappa`` with the spread kept.

Pure functions over small immutable values; no randomness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["NIG", "probit_moments"]

_SQRT2 = math.sqrt(2.0)
_SQRT2PI = math.sqrt(2.0 * math.pi)


def _inverse_mills(z: float) -> float:
    """``phi(z) / Phi(z)``, stable for very negative ``z``."""
    if z < -30.0:  # asymptotic series: Phi underflows long before the ratio misbehaves
        iz2 = 1.0 / (z * z)
        return -z / (1.0 - iz2 + 3.0 * iz2 * iz2)
    phi = math.exp(-0.5 * z * z) / _SQRT2PI
    cdf = 0.5 * math.erfc(-z / _SQRT2)
    return phi / cdf


def probit_moments(mean: float, var: float, upper: float, noise_var: float) -> tuple[float, float]:
    """Mean and variance of ``x ~ N(mean, var)`` given ``x + e <= upper``, ``e ~ N(0, noise_var)``.

    The exact moments of the posterior ``N(x; mean, var) Phi((upper - x) / sqrt(noise_var))``
    (the truncated-Gaussian, or probit, update).

    Examples
    --------
    A bound far above the belief says nothing; one at the mean halves nothing but cuts the top:

    >>> m, v = probit_moments(20.0, 100.0, 1e6, 1.0)
    >>> round(m, 9), round(v, 9)
    (20.0, 100.0)
    >>> m, v = probit_moments(0.0, 1.0, 0.0, 1e-12)
    >>> round(m, 4), round(v, 4)  # the half-normal: -sqrt(2/pi), 1 - 2/pi
    (-0.7979, 0.3634)
    """
    s = math.sqrt(var + noise_var)
    z = (upper - mean) / s
    lam = _inverse_mills(z)
    m = mean - var / s * lam
    v = var * (1.0 - var / (s * s) * lam * (lam + z))
    return m, max(v, 1e-12 * var)


@dataclass(frozen=True, slots=True)
class NIG:
    """A Normal-Inverse-Gamma belief of a type's cost (costmap units).

    Attributes
    ----------
    mu : float
        Location of the type's mean cost.
    kappa : float
        Pseudo-count of the mean (> 0): its variance is ``sigma^2 / kappa``.
    alpha, beta : float
        Inverse-gamma shape (> 1) and scale (> 0) of the instances' spread ``sigma^2``.

    Examples
    --------
    Seeded from a Gaussian prior N(20, 15) worth one observation, then one measurement at 30:

    >>> b = NIG.from_gaussian(20.0, 15.0)
    >>> round(b.mean_std, 6), round(b.spread, 6)
    (15.0, 15.0)
    >>> u = b.updated(30.0)
    >>> u.mu, u.kappa, u.alpha, u.beta
    (25.0, 2.0, 2.5, 250.0)
    """

    mu: float
    kappa: float
    alpha: float
    beta: float

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.mu, self.kappa, self.alpha, self.beta)):
            raise ValueError(f"a NIG belief needs finite parameters, got {self}")
        if self.kappa <= 0 or self.alpha <= 1 or self.beta <= 0:
            raise ValueError(f"a NIG belief needs kappa > 0, alpha > 1 and beta > 0, got {self}")

    @classmethod
    def from_gaussian(cls, mean: float, std: float, weight: float = 1.0, alpha: float = 2.0,
                      min_std: float = 0.5) -> "NIG":
        """The NIG belief of a Gaussian prior ``N(mean, std)`` (a scenario's prior, a paper belief).

        Parameters
        ----------
        mean, std : float
            Costmap units. Both the mean's uncertainty and the expected spread between instances
            start at ``std`` (at least ``min_std``), at ``weight`` = 1.
        weight : float
            What the prior is worth, in measurements (``kappa``): the mean's std is
            ``std / sqrt(weight)``.
        alpha : float
            Shape of the spread's prior (> 1; 2, the default, is the weakest with a finite mean).
        """
        s = max(float(std), float(min_std))
        return cls(float(mean), float(weight), float(alpha), s * s * (float(alpha) - 1.0))

    # -- summaries --------------------------------------------------------------------------
    @property
    def spread(self) -> float:
        """Expected spread between the type's instances, ``sqrt(E[sigma^2])`` (costmap units)."""
        return math.sqrt(self.beta / (self.alpha - 1.0))

    @property
    def mean_std(self) -> float:
        """Standard deviation of the type's mean cost (costmap units)."""
        return self.spread / math.sqrt(self.kappa)

    @property
    def predictive_std(self) -> float:
        """Standard deviation of an unmeasured instance's cost (costmap units)."""
        return self.spread * math.sqrt(1.0 + 1.0 / self.kappa)

    def lower_bound(self, k: float) -> float:
        """``mu - k * mean_std``: a lower confidence bound of the type's mean (costmap units)."""
        return self.mu - k * self.mean_std

    # -- updates ----------------------------------------------------------------------------
    def updated(self, y: float, weight: float = 1.0) -> "NIG":
        """The posterior after measuring one instance at ``y`` (costmap units).

        ``weight`` < 1 fuses the measurement as a fraction of one (a gated outlier); 1 is the
        conjugate update: ``kappa' = kappa + 1``, ``mu' = (kappa mu + y) / kappa'``,
        ``alpha' = alpha + 1/2``, ``beta' = beta + kappa (y - mu)^2 / (2 kappa')``.
        """
        w = float(weight)
        if not (math.isfinite(w) and w > 0):
            raise ValueError(f"a measurement's weight must be > 0, got {weight!r}")
        k1 = self.kappa + w
        return NIG((self.kappa * self.mu + w * y) / k1, k1, self.alpha + 0.5 * w,
                   self.beta + w * self.kappa * (y - self.mu) ** 2 / (2.0 * k1))

    def posterior(self, ys: "list[float] | tuple[float, ...]", weights: "list[float] | tuple[float, ...] | None" = None,
                  conflict: float = 1.0) -> "NIG":
        """The posterior after measurements ``ys`` (costmap units) with ``weights``, in one go.

        With ``conflict = 1`` this is the conjugate update, equal to :meth:`updated` applied to
        each measurement in turn. The conjugate model puts the distance between the prior's mean
        and the data's into the spread (``beta`` grows by ``kappa n (ybar - mu)^2 / (2 (kappa +
        n))``): a wrong prior then looks like a type whose instances vary widely, for many
        measurements. ``conflict`` scales that term (0: the spread is learnt from the
        measurements' scatter about their own mean alone, as with a prior on the mean
        independent of the spread).
        """
        w = [1.0] * len(ys) if weights is None else [float(v) for v in weights]
        n = sum(w)
        if n <= 0:
            return self
        ybar = sum(wi * yi for wi, yi in zip(w, ys)) / n
        scatter = sum(wi * (yi - ybar) ** 2 for wi, yi in zip(w, ys))
        k1 = self.kappa + n
        return NIG((self.kappa * self.mu + n * ybar) / k1, k1, self.alpha + 0.5 * n,
                   self.beta + 0.5 * scatter + float(conflict) * self.kappa * n * (ybar - self.mu) ** 2 / (2.0 * k1))

    def bounded(self, upper: float, noise_std: float = 0.0) -> "NIG":
        """The belief after learning that one instance costs at most ``upper`` (costmap units).

        The instance is ``theta + d`` with ``d`` of the type's spread, and the bound is known to
        ``noise_std``; the mean ``theta`` (its Gaussian approximation, ``N(mu, mean_std^2)``) is
        updated by :func:`probit_moments` and ``kappa`` set from its new variance. The spread is
        kept: a bound says little about it.
        """
        var = self.mean_std ** 2
        m, v = probit_moments(self.mu, var, float(upper), self.spread ** 2 + float(noise_std) ** 2)
        kappa = self.spread ** 2 / v
        return NIG(m, kappa, self.alpha, self.beta)
