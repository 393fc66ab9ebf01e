"""Reused memory for the large task-row arrays B and D B of long chains.

A chain of 200 links with hundreds of active pairs has B of about 1000 x 200: 1.6 MB.
Fresh memory of that size comes from the operating system, and touching it page by page
costs milliseconds, far more than filling it. A :class:`RowPool` hands out zeroed views of
buffers that no live array still uses (CPython's reference count says so), so a model's
arrays are never shared with another live model, and memory is reused once they are gone.
"""

from __future__ import annotations

import sys
import threading

import numpy as np

SMALL = 1 << 15
"""Arrays of fewer elements than this come from ``np.zeros``: small allocations are cheap."""


class RowPool:
    """Zeroed (k, n) float arrays, reusing buffers that nothing references any more."""

    def __init__(self) -> None:  # noqa: D107
        self._buffers: list[np.ndarray] = []
        self._lock = threading.Lock()

    def zeros(self, k: int, n: int) -> np.ndarray:
        """A (k, n) array of zeros that no other live array shares memory with."""
        size = k * n
        if size < SMALL:
            return np.zeros((k, n))
        with self._lock:
            for buf in self._buffers:
                # Referenced by the list, the loop variable and getrefcount's argument
                # only: no model's view is alive.
                if buf.size >= size and sys.getrefcount(buf) <= 3:
                    out = buf[:size].reshape(k, n)
                    break
            else:
                buf = np.empty(max(size, 2 * SMALL))
                self._buffers.append(buf)
                if len(self._buffers) > 8:  # never hoard: drop the oldest free buffer
                    self._drop_one()
                out = buf[:size].reshape(k, n)
        out.fill(0.0)
        return out

    def _drop_one(self) -> None:
        for i, buf in enumerate(self._buffers[:-1]):
            if sys.getrefcount(buf) <= 3:
                del self._buffers[i]
                return
