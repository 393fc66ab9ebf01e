"""Typed exceptions. Every user mistake raises a subclass of :class:`NewtonAPFError`.

The CLI prints ``str(error)`` as one line and exits with code 2; nothing here is meant
to surface as a traceback.
"""

from __future__ import annotations

from collections.abc import Iterable


class NewtonAPFError(Exception):
    """Base class of every error newtonapf raises on purpose."""


class InputError(NewtonAPFError, ValueError):
    """A user-supplied value is invalid.

    Attributes:
        field: Dotted name of the offending key, e.g. ``"field.rho1"``.
        reason: What is wrong with it, e.g. ``"must be greater than rho0 = 0.03"``.
    """

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


class UnknownNameError(InputError, KeyError):
    """A name (key, robot, frame, method) is not one of the valid choices.

    Attributes:
        name: The name that was given.
        choices: The valid names, sorted.
    """

    def __init__(self, field: str, name: str, choices: Iterable[str]) -> None:
        self.name = name
        self.choices = sorted(choices)
        shown = ", ".join(self.choices) if self.choices else "(none)"
        super().__init__(field, f"unknown {name!r}; valid choices: {shown}")

    def __str__(self) -> str:  # KeyError would quote the message otherwise.
        return f"{self.field}: {self.reason}"


class CollisionAtStartError(InputError):
    """The start configuration already violates a forbidden distance or a joint limit.

    Attributes:
        clearance: The most negative clearance ``rho - rho0`` found [m] (or [rad] for
            joint limits).
    """

    def __init__(self, field: str, reason: str, clearance: float) -> None:
        self.clearance = clearance
        super().__init__(field, reason)
