"""Registry of scene families (see :mod:`newtonapf.bench.families.base`)."""

from __future__ import annotations

from newtonapf.bench.families.base import Draw, Family
from newtonapf.bench.families.dynamic import DYNAMIC
from newtonapf.bench.families.dynamic_fast import DYNAMIC_FAST
from newtonapf.bench.families.hyper import HYPER_REDUNDANT
from newtonapf.bench.families.planar import PLANAR_RANDOM
from newtonapf.bench.families.scenes import SCENES
from newtonapf.bench.families.spatial import SPATIAL_RANDOM
from newtonapf.errors import UnknownNameError

FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (PLANAR_RANDOM, SPATIAL_RANDOM, HYPER_REDUNDANT, DYNAMIC, DYNAMIC_FAST, SCENES)
}
"""Family name -> family."""


def get_family(name: str, key: str = "family") -> Family:
    """The family called ``name``.

    Args:
        name: A family's name.
        key: The dotted key that gave it, for the message.

    Raises:
        UnknownNameError: When there is no such family (lists the valid names).
    """
    if not isinstance(name, str) or name not in FAMILIES:
        raise UnknownNameError(key, str(name), FAMILIES)
    return FAMILIES[name]


__all__ = ["FAMILIES", "Draw", "Family", "get_family"]
