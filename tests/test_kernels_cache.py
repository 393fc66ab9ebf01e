"""Compilation of the kernels: where they are cached, the notice, and no compiling in runs."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

from conftest import random_cluttered_scene
from newtonapf.kernels import cache
from newtonapf.kernels import planar as kp
from newtonapf.solver import SolverSettings, solve

SCRIPT = textwrap.dedent(
    """
    import numpy as np
    from newtonapf.fields import Barrier, ObstacleRepulsion, PositionAttraction
    from newtonapf.geometry.obstacles import Spheres
    from newtonapf.geometry.proximity import World
    from newtonapf.kinematics import PlanarChain
    from newtonapf.problem import Problem
    from newtonapf.solver import SolverSettings, solve

    chain = PlanarChain(0.2, 6)
    world = World(chain, [Spheres(np.array([[0.3, 0.5]]), 0.05)])
    field = ObstacleRepulsion(Barrier(0.02, 0.15, 1e-3))
    p = Problem(chain, world, PositionAttraction(np.array([0.5, 0.6])), [field], 0.02)
    assert p._kernel is not None
    r = solve(p, np.full(6, 0.3), SolverSettings(max_iterations=5))
    print("iterations", r.iterations, float(r.potential[-1]))
    """
)


def run_script(env: dict, n: int = 1) -> list[subprocess.CompletedProcess]:
    """Run the script in n processes at once; their results."""
    procs = [
        subprocess.Popen([sys.executable, "-c", SCRIPT], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
        for _ in range(n)
    ]
    out = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=600)
        out.append(subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr))
    return out


def test_cold_cache_from_two_processes_at_once(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "OPENBLAS_NUM_THREADS": "1"}
    env.pop("NEWTONAPF_KERNELS", None)
    first = run_script(env, 2)
    for r in first:
        assert r.returncode == 0, r.stderr
        assert r.stdout.startswith("iterations ")
        notices = [line for line in r.stderr.splitlines() if "compiling" in line]
        assert len(notices) <= 1
    # Both started cold: at least one of them said it was compiling.
    assert any("newtonapf: compiling" in r.stderr for r in first)
    assert first[0].stdout == first[1].stdout
    assert any((tmp_path / "cache").rglob("*.nbi"))
    # Warm: loaded from the cache, no notice, same answer.
    (warm,) = run_script(env)
    assert warm.returncode == 0, warm.stderr
    assert "compiling" not in warm.stderr
    assert warm.stdout == first[0].stdout


def test_fallback_cache_dir_when_the_package_is_read_only(tmp_path, monkeypatch):
    blocker = tmp_path / "site"
    blocker.write_text("a file, so no directory can be created below it")
    monkeypatch.setattr(cache, "_PACKAGE_CACHE", blocker / "__pycache__")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.choose_cache_dir() == tmp_path / "xdg" / "newtonapf" / "numba"
    # The user cache is not writable either: a per-user temporary directory.
    (tmp_path / "xdg-file").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg-file"))
    chosen = cache.choose_cache_dir()
    assert chosen is not None and chosen.name.startswith("newtonapf-numba-")
    # A user's own choice always wins (numba reads it).
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert cache.choose_cache_dir() is None


def test_configure_points_numba_at_the_fallback(tmp_path, monkeypatch):
    blocker = tmp_path / "site"
    blocker.write_text("")
    monkeypatch.setattr(cache, "_PACKAGE_CACHE", blocker / "__pycache__")
    # configure() sets NUMBA_CACHE_DIR itself: set it here first, so that monkeypatch
    # puts the variable back as it was (unset) afterwards. Left behind, it pointed every
    # later test's subprocess at this empty cache, to compile every kernel again.
    monkeypatch.setenv("NUMBA_CACHE_DIR", "")
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    import numba.core.config as numba_config

    monkeypatch.setattr(numba_config, "CACHE_DIR", numba_config.CACHE_DIR)
    cache.configure()
    want = str(tmp_path / "xdg" / "newtonapf" / "numba")
    assert os.environ["NUMBA_CACHE_DIR"] == want and numba_config.CACHE_DIR == want
    assert Path(want).is_dir()


def test_runs_compile_nothing(rng):
    """Building the Problem compiled every kernel a run calls: solve adds no signature."""
    sc = random_cluttered_scene(rng, 8, 5)
    kernels = (kp.evaluate, kp.model, kp.step_check)
    before = [len(k.signatures) for k in kernels]
    assert all(before)
    for step in ("paper", "safeguarded"):
        for method in ("newton", "gd", "momentum"):
            settings = SolverSettings(method=method, step=step, max_iterations=5)
            solve(sc.problem, sc.q0, settings, check_goal=False)  # a random goal
    assert [len(k.signatures) for k in kernels] == before
    assert np.isfinite(sc.problem.evaluate(sc.q0).value)
