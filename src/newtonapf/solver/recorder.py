"""What a run records at each iterate, for the result, the summary and the figures."""

from __future__ import annotations

import numpy as np

from newtonapf.problem import Evaluation


class Recorder:
    """Collects one row per iterate (row 0 is the start)."""

    def __init__(self) -> None:
        self.q: list[np.ndarray] = []
        self.p_ee: list[np.ndarray] = []
        self.potential: list[float] = []
        self.clearance_links: list[np.ndarray] = []
        self.clearance_last_link: list[np.ndarray] = []
        self.clearance_self: list[float] = []
        self.joint_margin: list[float] = []
        self.orientation_error: list[float] = []
        self.step_norm: list[float] = []
        self.damping: list[float] = []
        self.cuts: list[int] = []
        self.checks: list[int] = []

    def __len__(self) -> int:
        return len(self.q)

    def record(
        self, ev: Evaluation, angle: float, step_norm: float = 0.0, damping: float = 0.0,
        cuts: int = 0, checks: int = 0,
    ) -> None:
        """Add the iterate ``ev``.

        Args:
            ev: The evaluation at the iterate.
            angle: Orientation error of the goal frame there [rad].
            step_norm: Norm of the step that led to it [rad].
            damping: Newton's lambda of that step.
            cuts: Halvings of that step.
            checks: Continuous checks of trial steps made for that step.
        """
        c = ev.clearance
        self.q.append(np.array(ev.state.q))
        self.p_ee.append(np.array(ev.state.p_world_ee))
        self.potential.append(ev.value)
        self.clearance_links.append(c.links)
        self.clearance_last_link.append(c.pairs[-1].copy())
        self.clearance_self.append(float(c.self_pairs.min()) if c.self_pairs.size else np.inf)
        self.joint_margin.append(float(c.joints.min()) if c.joints.size else np.inf)
        self.orientation_error.append(angle)
        self.step_norm.append(step_norm)
        self.damping.append(damping)
        self.cuts.append(cuts)
        self.checks.append(checks)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every recorded series as an array, keyed by :class:`PlanResult` field name."""
        out = {k: np.array(v) for k, v in vars(self).items()}
        out["cuts"] = out["cuts"].astype(int)
        out["checks"] = out["checks"].astype(int)
        return out
