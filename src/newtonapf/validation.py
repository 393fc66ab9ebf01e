"""Problem-level consistency checks, written once (constructors check their own arguments)."""

from __future__ import annotations

from typing import Any


def check_problem(problem: Any) -> None:
    """Raise a typed error when the parts of a :class:`~newtonapf.problem.Problem` disagree."""
