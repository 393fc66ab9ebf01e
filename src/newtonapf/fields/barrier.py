"""Scalar repulsion profiles u(rho): zero beyond rho1, infinite at rho0.

Four profiles, each with its value and first two derivatives in closed form:

- ``paper``: eq. 6 of Safeea et al., ``k (1/(rho - rho0) - 1/(rho1 - rho0))``. Continuous
  at rho1, but its slope jumps there by ``k / (rho1 - rho0)^2``.
- ``paper_c1``: eq. 6 plus ``k (rho - rho1) / (rho1 - rho0)^2``, which cancels that jump,
  so the potential is C1 everywhere. Same k, rho0 and rho1 as ``paper``.
- ``paper_c2``: eq. 6 plus ``k c^2 (rho - rho1) - k c^3 (rho - rho1)^2`` with
  ``c = 1 / (rho1 - rho0)``, which also cancels the jump of the second derivative at rho1
  (``2 k c^3``): C2 everywhere, still positive, decreasing and convex on (rho0, rho1).
  The default: the joint-space Hessian then has no jump where a pair enters the influence
  zone, so Newton's direction is continuous there, and a controller that follows it does
  not chatter at the zone's edge (``paper_c1``'s Hessian jumps by ``2 k c^3 J^T n n^T J``).
- ``khatib``: Khatib's original ``0.5 k (1/(rho - rho0) - 1/(rho1 - rho0))^2``, C1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from newtonapf.errors import InputError, UnknownNameError
from newtonapf.validation import real

PROFILES = ("paper", "paper_c1", "khatib", "paper_c2")


def check_band(rho0: float, rho1: float, name: str = "field", unit: str = "") -> None:
    """The rule on a barrier's distances, ``0 <= rho0 < rho1``, both finite.

    The scene layer checks its tables with this same function (under
    :func:`newtonapf.errors.keyed`), before the gains that depend on the band are filled.

    Args:
        rho0: Forbidden distance [m] (or [rad]).
        rho1: Influence distance [m] (or [rad]).
        name: Key prefix of the two, e.g. ``"field.self_collision"``.
        unit: Unit shown in messages.

    Raises:
        InputError: ``<name>.rho0`` or ``<name>.rho1``.
    """
    rho0 = real(rho0, f"{name}.rho0", unit, ge=0)
    rho1 = real(rho1, f"{name}.rho1", unit)
    if not rho1 > rho0:
        u = f" [{unit}]" if unit else ""
        raise InputError(
            f"{name}.rho1", f"must be greater than {name}.rho0 = {rho0:g}{u}, got {rho1:g}"
        )


@dataclass(frozen=True)
class Barrier:
    """A repulsion profile.

    Attributes:
        rho0: Forbidden distance [m] (or [rad] for joint limits).
        rho1: Influence distance [m] (or [rad]); ``rho1 > rho0``.
        gain: k_rep [J m] for ``paper``/``paper_c1``, eta [J m^2] for ``khatib``.
        profile: One of :data:`PROFILES`.
        name: Key prefix used in error messages.
    """

    rho0: float
    rho1: float
    gain: float
    profile: str = "paper_c2"
    name: str = "field"

    def __post_init__(self) -> None:
        check_band(self.rho0, self.rho1, self.name)
        real(self.gain, f"{self.name}.gain", gt=0)
        if not isinstance(self.profile, str) or self.profile not in PROFILES:
            raise UnknownNameError(f"{self.name}.repulsion", str(self.profile), PROFILES)

    def value(self, rho: np.ndarray) -> np.ndarray:
        """u(rho), elementwise; 0 at or beyond rho1 and +inf at or inside rho0."""
        rho = np.asarray(rho, dtype=float)
        out = np.zeros_like(rho)
        inside = rho < self.rho1
        if inside.any():
            out[inside] = self.near_value(rho[inside])
        return out

    def near_value(self, rho: np.ndarray) -> np.ndarray:
        """u(rho) for pairs already known to be inside rho1; +inf at or inside rho0."""
        x = rho - self.rho0
        if np.any(x <= 0.0):
            out = np.full_like(x, np.inf)
            ok = x > 0.0
            out[ok] = self._from_excess(x[ok], rho[ok])[0]
            return out
        return self._from_excess(x, rho)[0]

    def derivatives(self, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u, du/drho, d2u/drho2) for ``rho0 < rho < rho1``, elementwise.

        Callers pass only pairs within the influence distance; the engine never lets a
        pair reach rho0.
        """
        rho = np.asarray(rho, dtype=float)
        x = rho - self.rho0
        bad = x <= 0.0
        if np.any(bad):
            # Inside the forbidden zone: infinite potential, undefined slopes.
            u, du, d2u = self._from_excess(np.where(bad, 1.0, x), rho)
            return np.where(bad, np.inf, u), np.where(bad, np.nan, du), np.where(bad, np.nan, d2u)
        return self._from_excess(x, rho)

    def _from_excess(
        self, x: np.ndarray, rho: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Profile and derivatives from ``x = rho - rho0 > 0``."""
        k = self.gain
        c = 1.0 / (self.rho1 - self.rho0)
        inv = 1.0 / x
        inv2 = inv * inv
        if self.profile == "khatib":
            a = inv - c
            return 0.5 * k * a * a, -k * a * inv2, k * inv2 * inv * (inv + 2.0 * a)
        u = k * (inv - c)
        du = -k * inv2
        d2u = 2.0 * k * inv2 * inv
        if self.profile == "paper_c1":
            u = u + (k * c * c) * (rho - self.rho1)
            du = du + k * c * c
        elif self.profile == "paper_c2":
            y = rho - self.rho1
            c3 = k * c * c * c
            u = u + (k * c * c) * y - c3 * y * y
            du = du + k * c * c - 2.0 * c3 * y
            d2u = d2u - 2.0 * c3
        return u, du, d2u
