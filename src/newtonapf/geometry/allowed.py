"""Allowed collisions: link/obstacle pairs the engine ignores (MoveIt's allowed-collision matrix).

A robot's base standing on a floor or a table touches it by design; the pair is allowed,
and every part of the engine then skips it: the potential, the start check, the
continuous collision check, the controller's check and filter, and the minimum clearance
of every summary. :class:`~newtonapf.geometry.proximity.World` holds the (L, M) mask; this
module builds it from ``(link, obstacle)`` entries as a scene gives them.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Sequence

import numpy as np

from newtonapf.errors import InputError, UnknownNameError
from newtonapf.kinematics.base import Robot


def link_aliases(robot: Robot, i: int) -> tuple[str, ...]:
    """The names link capsule ``i`` answers to: its name, and its URDF link's name if any."""
    names = [robot.link_name(i)]
    frames = getattr(robot, "link_frames", ())
    if frames and frames[i] not in names:
        names.append(frames[i])
    return tuple(names)


def match_links(robot: Robot, pattern: str, key: str) -> np.ndarray:
    """(k,) the link capsules whose name or URDF link matches ``pattern`` (an fnmatch glob).

    Raises:
        UnknownNameError: When no link matches; it lists every link's names.
    """
    hits = [i for i in range(robot.n_links)
            if any(fnmatch.fnmatchcase(n, pattern) for n in link_aliases(robot, i))]
    if not hits:
        choices = sorted({n for i in range(robot.n_links) for n in link_aliases(robot, i)})
        raise UnknownNameError(key, pattern, choices)
    return np.array(hits, dtype=int)


def obstacle_index(obstacle: int | str, names: Sequence[str | None], key: str) -> int:
    """The index of ``obstacle``: itself if an index, else the obstacle of that ``name``.

    Args:
        obstacle: An index in ``[0, M)`` or an obstacle's name.
        names: (M,) every obstacle's name, None for one without.
        key: The dotted key for messages.

    Raises:
        InputError: On an index out of range or a value of another type.
        UnknownNameError: On a name no obstacle has; it lists the names.
    """
    m = len(names)
    if isinstance(obstacle, str):
        if obstacle not in names:
            raise UnknownNameError(key, obstacle, [n for n in names if n is not None])
        return list(names).index(obstacle)
    if isinstance(obstacle, (int, np.integer)) and not isinstance(obstacle, bool):
        if not 0 <= int(obstacle) < m:
            valid = f"an index in [0, {m - 1}]" if m else "no index (there are no obstacles)"
            raise InputError(key, f"must be {valid} or an obstacle's name, got {obstacle}")
        return int(obstacle)
    raise InputError(key, f"must be an obstacle's index or name, got {obstacle!r}")


def allowed_mask(
    robot: Robot,
    names: Sequence[str | None],
    entries: Sequence[tuple[str, int | str]],
    key: str = "allowed",
) -> np.ndarray:
    """(L, M) the pairs to ignore: True where link i may touch obstacle j.

    Args:
        robot: The robot (its link names).
        names: (M,) every obstacle's name, None for one without.
        entries: ``(link, obstacle)`` per entry: a link name or glob, and an obstacle
            index or name.
        key: The dotted key of the entries, for messages (``allowed[2].link``).

    Raises:
        InputError: On a link or obstacle that none matches (one line with the choices).
    """
    mask = np.zeros((robot.n_links, len(names)), dtype=bool)
    for k, (link, obstacle) in enumerate(entries):
        if not isinstance(link, str):
            raise InputError(f"{key}[{k}].link", f"must be a link name or glob, got {link!r}")
        links = match_links(robot, link, f"{key}[{k}].link")
        mask[links, obstacle_index(obstacle, names, f"{key}[{k}].obstacle")] = True
    return mask


def check_names(names: Sequence[str | None], key: str = "obstacles") -> None:
    """Refuse two obstacles of one name.

    Raises:
        InputError: Naming the second obstacle of a name given twice.
    """
    seen: dict[str, int] = {}
    for i, n in enumerate(names):
        if n is None:
            continue
        if n in seen:
            raise InputError(f"{key}[{i}].name", f"{n!r} is already the name of "
                             f"{key}[{seen[n]}]; names must be unique")
        seen[n] = i
