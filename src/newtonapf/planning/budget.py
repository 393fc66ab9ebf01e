"""The fallback's budget: seconds of CPU time of the thread that plans.

``solver.global_time`` is counted on the planning thread's own clock
(:func:`time.thread_time`), not the wall clock: on a machine shared with other work
the planner gets the same computation whatever the load, and a plan in a background
thread is not charged for the time the caller holds the GIL. Wall times are still what
the summary reports (``global_planning_time``).
"""

from __future__ import annotations

import time


class Budget:
    """CPU seconds of the current thread, counted from now.

    Args:
        seconds: The budget [s]; must be read on the thread that made it.
    """

    def __init__(self, seconds: float) -> None:
        self.seconds = float(seconds)
        self._end = time.thread_time() + self.seconds

    def remaining(self) -> float:
        """CPU seconds left (negative once spent) [s]."""
        return self._end - time.thread_time()

    def spent(self) -> bool:
        """Whether the budget is used up."""
        return time.thread_time() > self._end
