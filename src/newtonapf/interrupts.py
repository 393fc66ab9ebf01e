"""Telling an interrupt apart from an error, when C code wrapped it.

A Ctrl-C (or SIGTERM, which the CLI turns into one) raises KeyboardInterrupt in the
signal handler, between two bytecodes of whatever Python runs at that moment. When that
is a callback of numba's dispatcher (it unpickles a cached function's constants on its
first call), the dispatcher reports ``SystemError: ... returned a result with an
exception set``, with the KeyboardInterrupt as its cause. Every place that ends a run
cleanly on an interrupt asks :func:`is_interrupt` rather than only catching
KeyboardInterrupt.
"""

from __future__ import annotations


def is_interrupt(exc: BaseException | None) -> bool:
    """Whether ``exc`` is a KeyboardInterrupt or was raised because of one (its causes)."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False
