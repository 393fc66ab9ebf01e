"""Where a run's approach ends and its stall at a local minimum begins.

Test 1 has a local minimum beside obstacle 5 (``obstacles[4]``): both methods wrap round
the cluster in a few dozen iterations, then stay near that minimum for thousands. A
fixed normalised step (eqs. 7-9) cannot settle at a minimum, so in that second phase
every method's joints chatter. The paper's claim that Newton's joint 1 does not zig-zag
is a claim about the approach; these windows let the figures say so.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from newtonapf.errors import InputError
from newtonapf.solver.run import PlanResult
from newtonapf.summary import sign_flips

APPROACH_FRACTION = 0.9
"""Share of the run's largest error reduction that ends the approach."""

_NAMES = {"newton": "Newton", "gd": "gradient descent", "momentum": "momentum"}


@dataclass(frozen=True)
class Phases:
    """A run split into its approach and the stall that follows.

    Attributes:
        approach_end: Iterate that ends the approach: the first whose end-effector error
            has made :data:`APPROACH_FRACTION` of the run's largest reduction,
            ``e_k - e_min <= (1 - fraction) (e_0 - e_min)``; for a run that reached the
            goal, the iterate that reached it.
        iterations: Steps of the whole run.
        stalled: The run did not reach the goal, so iterates after ``approach_end`` are
            the stall at the local minimum.
        flips_approach: Joint-1 sign flips over iterates ``0 .. approach_end``.
        flips_stall: Joint-1 sign flips over ``approach_end .. iterations`` (0 when not
            stalled).
    """

    approach_end: int
    iterations: int
    stalled: bool
    flips_approach: int
    flips_stall: int

    @property
    def stall_length(self) -> int:
        """Iterations of the stall (0 when the run reached the goal)."""
        return self.iterations - self.approach_end if self.stalled else 0


def phases(result: PlanResult, fraction: float = APPROACH_FRACTION) -> Phases:
    """Split ``result`` into approach and stall (see :class:`Phases`).

    Args:
        result: A recorded run.
        fraction: Share in (0, 1) of the largest error reduction that ends the approach.

    Raises:
        InputError: If ``fraction`` is not in (0, 1).
    """
    if not 0.0 < fraction < 1.0:
        raise InputError("figure.fraction", f"must be in (0, 1), got {fraction}")
    q1 = result.q[:, 0]
    if result.goal_iteration >= 0:
        end = result.goal_iteration
        return Phases(end, result.iterations, False, sign_flips(q1[: end + 1]), 0)
    e = np.linalg.norm(result.p_ee - result.goal, axis=1)
    drop = e - e.min()
    end = int(np.argmax(drop <= (1.0 - fraction) * drop[0]))
    return Phases(end, result.iterations, True, sign_flips(q1[: end + 1]),
                  sign_flips(q1[end:]))


def caption(windows: Mapping[str, Phases]) -> str:
    """Two lines: each method's approach and stall windows with its joint-1 sign flips.

    Args:
        windows: Method key (``newton``, ``gd``, ...) to its phases.
    """
    def name(key: str) -> str:
        return _NAMES.get(key, key)

    approach = "; ".join(
        f"{name(k)} {p.flips_approach} in 0-{p.approach_end}" for k, p in windows.items()
    )
    lines = [f"Approach, joint-1 sign flips: {approach}"]
    stalls = [(k, p) for k, p in windows.items() if p.stalled]
    if stalls:
        stall = "; ".join(
            f"{name(k)} {p.flips_stall} in {p.approach_end}-{p.iterations}" for k, p in stalls
        )
        lines.append(f"Stall at the local minimum: {stall}")
    return "\n".join(lines)
