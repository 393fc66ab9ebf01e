"""Installing newtonapf's extras changes none of the core install's packages.

pip installs the core first and the extras later; a package the core allows in a
version that an extra's dependency then caps would be downgraded when the extra comes.
For every package the core names, each requirement on it that the extras bring (in the
installed closure of ``newtonapf[dev]``, every extra, and not in the core's own closure)
must admit every version the core would take: the installed one and those above it
that the core's own closure admits (numba, a core dependency, already caps numpy).
"""

from __future__ import annotations

from importlib import metadata

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version


def _requirements(dist: str, extras: set[str]) -> list[Requirement]:
    out = []
    for text in metadata.requires(dist) or []:
        req = Requirement(text)
        if req.marker is None or any(req.marker.evaluate({"extra": e}) for e in extras | {""}):
            out.append(req)
    return out


def closure(extras: set[str]) -> list[tuple[str, str]]:
    """(who requires, requirement) over the installed closure of ``newtonapf[extras]``."""
    todo, seen, out = [("newtonapf", extras)], set(), []
    while todo:
        dist, wanted = todo.pop()
        if dist in seen:
            continue
        seen.add(dist)
        for req in _requirements(dist, wanted):
            out.append((dist, str(req)))
            name = canonicalize_name(req.name)
            if name == "newtonapf":
                continue
            try:
                metadata.distribution(name)
            except metadata.PackageNotFoundError:
                continue
            todo.append((name, set(req.extras)))
    return out


def _candidates(installed: Version) -> list[Version]:
    """The installed version and later ones a core install might take."""
    major = installed.major
    return [installed, Version(f"{major}.999"), Version(f"{major + 1}.0.0"),
            Version(f"{major + 2}.0.0")]


EXTRAS = set(metadata.metadata("newtonapf").get_all("Provides-Extra") or [])
CORE_CLOSURE = set(closure(set()))
BROUGHT = sorted(set(closure(EXTRAS)) - CORE_CLOSURE)
"""What the extras require beyond the core's own closure."""


def _core_admits(name: str, v: Version) -> bool:
    """Whether every requirement on ``name`` in the core's closure admits ``v``."""
    reqs = [Requirement(t) for _, t in CORE_CLOSURE]
    return all(r.specifier.contains(v) for r in reqs
               if canonicalize_name(r.name) == canonicalize_name(name))


CORE = [r for r in _requirements("newtonapf", set()) if r.marker is None]


@pytest.mark.parametrize("core", CORE, ids=[r.name for r in CORE])
def test_no_extra_narrows_a_core_dependency(core):
    try:
        installed = Version(metadata.version(core.name))
    except metadata.PackageNotFoundError:
        pytest.fail(f"{core.name} is a core dependency and is not installed")
    allowed = [v for v in _candidates(installed) if _core_admits(core.name, v)]
    assert allowed, (core, installed)
    for who, text in BROUGHT:
        req = Requirement(text)
        if canonicalize_name(req.name) != canonicalize_name(core.name) or who == "newtonapf":
            continue
        refused = [str(v) for v in allowed if not req.specifier.contains(v)]
        assert not refused, (f"{who} requires {req}, so installing it would change the core's "
                             f"{core} (it refuses {', '.join(refused)}): narrow the core's range")
