"""The compile notice is true: it names the family it compiles, and a stale cache counts.

The planar and the spatial kernels are two families, each compiled the first time a
problem needs it. The notice says which, once per family and process; a cache index
left by another version of the source is stale (numba compiles again), and the notice
must then show too.
"""

from __future__ import annotations

import importlib
import sys
import textwrap

import numpy as np
import pytest

from newtonapf import kernels
from newtonapf.fields import Barrier, ObstacleRepulsion, PositionAttraction
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kernels import cache
from newtonapf.kinematics import PlanarChain
from newtonapf.problem import Problem


def _planar_problem() -> Problem:
    robot = PlanarChain(0.2, 4)
    world = World(robot, [Spheres(np.array([[0.3, 0.5]]), 0.05)])
    return Problem(robot, world, PositionAttraction(np.array([0.3, 0.6])),
                   [ObstacleRepulsion(Barrier(0.02, 0.1, 1e-3))])


def _spatial_problem() -> Problem:
    chain = pytest.importorskip("newtonapf.kinematics.chain")
    robot = chain.spatial_chain(3, 0.1, 0.02, np.zeros(3), np.eye(3))
    return Problem(robot, World(robot, [Spheres(np.array([[0.5, 0.5, 0.5]]), 0.05)]),
                   PositionAttraction(np.array([0.2, 0.1, 0.0])),
                   [ObstacleRepulsion(Barrier(0.02, 0.1, 1e-3))])


@pytest.fixture
def cold(monkeypatch):
    """This process as if it had compiled nothing, with every cache cold."""
    monkeypatch.setattr(cache, "_announced", set())
    monkeypatch.setattr(kernels, "_WARM", set())
    monkeypatch.setattr(kernels, "_WARM_NAMES", set())
    monkeypatch.setattr(cache, "is_cached", lambda _dispatcher: False)


def _notices(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if "compiling" in ln]


def test_each_family_says_it_compiles_once(cold, capsys):
    _planar_problem()  # the kernels are in memory already: nothing compiles for real
    (first,) = _notices(capsys)
    assert first.startswith("newtonapf: compiling the planar kernels, once for this install")
    assert "each kind of robot compiles its own on first use" in first
    _planar_problem()
    assert _notices(capsys) == []
    _spatial_problem()
    (second,) = _notices(capsys)
    assert second.startswith("newtonapf: compiling the spatial kernels, once for this install")
    _spatial_problem()
    _planar_problem()
    assert _notices(capsys) == []


def test_a_warm_cache_says_nothing(monkeypatch, capsys):
    monkeypatch.setattr(cache, "_announced", set())
    monkeypatch.setattr(kernels, "_WARM", set())
    monkeypatch.setattr(kernels, "_WARM_NAMES", set())
    _planar_problem()  # the suite has compiled it: the cache on disk is fresh
    assert _notices(capsys) == []


SOURCE = textwrap.dedent(
    """
    from numba import njit

    @njit(cache=True)
    def twice(x):
        return {factor} * x
    """
)


def _load(tmp_path, name: str, factor: int):
    (tmp_path / "probe_kernels.py").write_text(SOURCE.format(factor=factor))
    sys.modules.pop(name, None)
    spec = importlib.util.spec_from_file_location(name, tmp_path / "probe_kernels.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_stale_cache_is_not_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    import numba.core.config as numba_config

    monkeypatch.setattr(numba_config, "CACHE_DIR", str(tmp_path / "cache"))
    old = _load(tmp_path, "probe_kernels_v1", 2)
    assert not cache.is_cached(old.twice)  # never compiled
    assert old.twice(3) == 6
    assert cache.is_cached(old.twice)  # compiled and saved
    # The source changes (a new version of the package): the index on disk is the old
    # source's, and numba will compile again.
    new = _load(tmp_path, "probe_kernels_v2", 3)
    assert new.twice._cache._cache_file._index_path == old.twice._cache._cache_file._index_path
    assert not cache.is_cached(new.twice)
    assert new.twice(3) == 9
    assert cache.is_cached(new.twice)
