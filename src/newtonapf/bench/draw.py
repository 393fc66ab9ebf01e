"""Drawing a suite's scenes: seeded, checked by the scene loader, redrawn when refused.

Scene ``i`` of a suite with seed ``s`` is drawn from
``np.random.Generator(PCG64(SeedSequence([s, i, attempt])))``, attempt 0 first. NumPy
fixes both the seed sequence and PCG64 across platforms, so the same suite gives the
same scenes on any machine. A draw the loader refuses (a start in collision, a goal out
of reach, ...) is drawn again with the next attempt; the number of redraws is kept
with the scene and reported.

A fixed family (:attr:`~newtonapf.bench.families.Family.fixed`, named scene files) has
nothing to draw: scene ``i`` is its ``i``-th, and a refusal is an error.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from newtonapf.bench.families import Family
from newtonapf.errors import InputError
from newtonapf.scene.build import scene_from_dict

MAX_ATTEMPTS = 100
"""Draws of one scene before the family is declared unable to make it."""


def scene_rng(seed: int, index: int, attempt: int) -> np.random.Generator:
    """The generator of draw ``attempt`` of scene ``index`` in a suite seeded ``seed``."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, index, attempt])))


@dataclass(frozen=True)
class DrawnScene:
    """A scene the loader accepted.

    Attributes:
        index: Its index in the suite.
        scene: The scene table (plain Python, as TOML would parse it).
        meta: The generator's description of it (``n_links``, ``hard``, ...).
        redraws: Draws refused before this one.
        refusals: The loader's message for each refused draw.
    """

    index: int
    scene: dict[str, Any]
    meta: dict[str, Any]
    redraws: int
    refusals: tuple[str, ...] = ()


def draw_scene(family: Family, params: Mapping[str, Any], seed: int, index: int) -> DrawnScene:
    """Draw scene ``index`` until the loader accepts it.

    Raises:
        InputError: Naming ``family_params`` when :data:`MAX_ATTEMPTS` draws in a row
            were refused (the parameters cannot make a valid scene), with the last
            refusal; for a fixed family, naming ``family_params`` when the loader
            refuses its scene.
    """
    if family.pick is not None:
        d = family.pick(index, params)
        try:
            scene_from_dict(d.scene, source=f"scene {index}")
        except InputError as e:
            raise InputError("family_params", f"scene {index} is refused: {e}") from None
        return DrawnScene(index, d.scene, dict(d.meta), 0)
    refusals: list[str] = []
    for attempt in range(MAX_ATTEMPTS):
        d = family.draw(scene_rng(seed, index, attempt), params)
        try:
            scene_from_dict(d.scene, source=f"scene {index}")
        except InputError as e:
            refusals.append(str(e))
            continue
        return DrawnScene(index, d.scene, dict(d.meta), attempt, tuple(refusals))
    raise InputError(
        "family_params",
        f"scene {index}: {MAX_ATTEMPTS} draws in a row were refused; last: {refusals[-1]}",
    )
