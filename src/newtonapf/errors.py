"""Typed exceptions. Every user mistake raises a subclass of :class:`NewtonAPFError`.

The CLI prints ``str(error)`` as one line and exits with code 2; nothing here is meant
to surface as a traceback.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Iterator, Mapping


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

    def rekey(self, field: str) -> None:
        """Name the offending key ``field`` instead (the message follows)."""
        self.field = field
        self.args = (f"{field}: {self.reason}",)

    def __str__(self) -> str:
        return f"{self.field}: {self.reason}"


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


class UnreachableGoalError(InputError):
    """The goal is provably out of reach.

    It is beyond the arm's reach, or so near an obstacle that the goal frame's link
    would be inside that obstacle's forbidden zone there. Raised before anything is
    solved, by the scene loader and by :func:`newtonapf.solve`; see
    :func:`newtonapf.checks.check_goal_reachable`.
    """


class NewtonAPFWarning(UserWarning):
    """Base class of every warning newtonapf gives."""


class JointLimitWarning(NewtonAPFWarning):
    """A problem for a robot with joint limits has no joint-limit repulsion.

    The step check keeps every configuration within the limits anyway, so nothing
    unsafe follows; but nothing pushes a joint away from a limit before it arrives, and
    a run may stall there (``stall_cause = "joint_limit"``). Scene files add the field
    unless ``field.joint_limits.enabled = false``.
    """


def _renamed(field: str, names: Mapping[str, str]) -> str | None:
    """``field`` with its longest key in ``names`` replaced, or None when none matches.

    A key matches the field itself, or a prefix of it followed by ``.`` or ``[``. A field
    already under the replacement (``obstacles[6].file`` for ``obstacles`` ->
    ``obstacles[6]``) is left alone, so that renaming twice changes nothing.
    """
    def under(key: str) -> bool:
        return field == key or field.startswith((key + ".", key + "["))

    best = None
    for old in names:
        if under(old) and (best is None or len(old) > len(best)):
            best = old
    if best is None or under(names[best]):  # already named by the scene: keep it
        return None
    return names[best] + field[len(best):]


@contextlib.contextmanager
def keyed(names: Mapping[str, str]) -> Iterator[None]:
    """Re-raise the :class:`InputError` of a constructor under the scene key it came from.

    Every constructor checks its own arguments once and names them by a default key
    (``robot.link_length``, ``goal.position``, ``obstacles.normal``, a
    :class:`~newtonapf.fields.barrier.Barrier`'s ``<name>.gain``). The scene layer does
    not repeat those rules; it builds the object inside ``keyed`` with a map from default
    keys to its own, and the error names the key the user wrote:

    >>> from newtonapf.fields.barrier import Barrier
    >>> with keyed({"field.self_collision.gain": "field.self_collision.k"}):
    ...     Barrier(0.01, 0.05, -1.0, name="field.self_collision")
    Traceback (most recent call last):
    ...
    newtonapf.errors.InputError: field.self_collision.k: must be > 0, got -1

    Args:
        names: Default key -> scene key. The longest entry that is the error's key, or a
            prefix of it followed by ``.`` or ``[`` (``robot`` covers ``robot.lower[2]``),
            is replaced; errors no entry matches pass unchanged.
    """
    try:
        yield
    except InputError as err:
        new = _renamed(err.field, names)
        if new is not None and new != err.field:
            err.rekey(new)
        raise
