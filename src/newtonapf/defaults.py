"""Default gains, derived from the scene's distances so that nothing needs tuning.

Newton's method is invariant to a common scale of all gains, and the normalised steps
of eqs. 7-9 are too, so only the ratio ``k_rep / k_att`` matters. It is fixed by one
statement about forces rather than by tuning:

    A pair half-way into its influence band, ``rho - rho0 = (rho1 - rho0) / 2``, is
    pushed (eq. 6: ``|du/drho| = k_rep / (rho - rho0)^2``) exactly as hard as the goal
    pulls the end effector from ``BALANCE_DISTANCE`` away (eq. 5: ``k_att * d``).

That gives ``k_rep = k_att * BALANCE_DISTANCE * (rho1 - rho0)^2 / 4``. With one metre,
an obstacle dominates only when it is well inside its zone, while an arm a metre or more
from its goal (the paper's scenes start 1.9 m and 2.8 m away) still reaches past it.
The same rule gives the self-collision and joint-limit gains from their own bands.
"""

from __future__ import annotations

K_ATT = 1.0
"""Default attraction gain [J/m^2]."""

BALANCE_DISTANCE = 1.0
"""Goal distance whose pull equals the push at mid-band [m]."""


def default_k_rep(k_att: float, rho0: float, rho1: float) -> float:
    """Default repulsion gain for a band ``(rho0, rho1)``, by the rule above.

    Args:
        k_att: Attraction gain [J/m^2].
        rho0: Forbidden distance [m] (or [rad] for joint limits).
        rho1: Influence distance [m] (or [rad]).

    Returns:
        k_rep [J m] (or [J rad] for joint limits).
    """
    return k_att * BALANCE_DISTANCE * (rho1 - rho0) ** 2 / 4.0
