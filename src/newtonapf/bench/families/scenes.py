"""``scenes``: scene files shipped with newtonapf, run as they are written.

A fixed family (no randomness): scene ``i`` of a suite is the ``i``-th name of
``files``, a path under the package's ``scenes/`` folder such as
``paper/test2_gd.toml`` (the files ``newtonapf plan scenes/...`` reads in a clone). The
suite's ``count`` must be the number of files, and its ``seed`` changes nothing. Each
scene keeps every setting of its file, ``[solver]`` included; variants and the grid
override them as for any family. So a sweep of the paper's row scenes runs exactly the
reproduction's rows at other gains (``suites/paper_table4.toml``).

Rows carry the file's name as ``scene.file`` and its robot type as ``scene.robot``.
A relative file name inside a scene (a URDF path) resolves against the working
directory, as for every drawn table; the shipped scenes name their robots instead.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from newtonapf.bench.families import base
from newtonapf.bench.families.base import Draw, Family
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.scene.load import read_toml

DEFAULTS: dict[str, Any] = {"files": ["paper_test1.toml", "paper_test2.toml"]}
"""The paper's two scenes (Tables 1 and 3)."""


def scene_folder() -> Path:
    """The package's ``scenes/`` folder."""
    return Path(str(resources.files("newtonapf").joinpath("scenes")))


def shipped_names() -> list[str]:
    """Every shipped scene file, as its path under :func:`scene_folder` (``/``-separated)."""
    root = scene_folder()
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*.toml"))


def _files(value: Any, key: str) -> list[str]:
    """Checker of ``files``: a non-empty array of shipped scene names, each at most once."""
    if not isinstance(value, (list, tuple)) or not value:
        raise InputError(key, "must be a non-empty array of scene files, e.g. "
                              '["paper/test2_gd.toml"]')
    known = shipped_names()
    out: list[str] = []
    for i, name in enumerate(value):
        if not isinstance(name, str) or name not in known:
            raise UnknownNameError(f"{key}[{i}]", str(name), known)
        if name in out:
            raise InputError(f"{key}[{i}]", f"{name!r} is listed twice")
        out.append(name)
    return out


CHECKS: dict[str, base.Checker] = {"files": _files}


def pick(index: int, params: Mapping[str, Any]) -> Draw:
    """Scene ``index``: the table of ``files[index]`` as TOML parses it.

    Raises:
        InputError: Naming ``family_params.files`` when ``index`` is past its end.
    """
    p = SCENES.check(params)
    files = p["files"]
    if not 0 <= index < len(files):
        raise InputError("family_params.files", f"has {len(files)} scenes; no scene {index}")
    table = read_toml(scene_folder() / files[index])
    robot = table.get("robot", {})
    kind = robot.get("type", "") if isinstance(robot, Mapping) else ""
    return Draw(base.plain(table), {"file": files[index], "robot": str(kind)})


def size(params: Mapping[str, Any]) -> int:
    """The number of scenes: the length of ``files``."""
    return len(params["files"])


SCENES = Family("scenes", DEFAULTS, "plan", None, CHECKS, pick=pick, size=size)
