"""Allowed collisions: ``[[allowed]]`` pairs are ignored by the potential, checks and reports.

The docs' floor and table examples load and plan for both robots (and are refused
without their entry); an allowed pair has no repulsion on both kernel paths (the
problem equals the one without that obstacle); the minimum clearance of a run skips it
(against a brute-force minimum over every other pair); link globs and obstacle names
resolve, and a wrong one is refused with the valid choices.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pytest
import tomllib

from newtonapf import solve
from newtonapf.errors import CollisionAtStartError, InputError, UnknownNameError
from newtonapf.geometry.proximity import World
from newtonapf.scene import scene_from_dict
from newtonapf.summary import closest_approach

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scenes.md"


def doc_example(name: str) -> dict:
    """The TOML block after ``<!-- example: name -->`` in docs/scenes.md."""
    text = DOCS.read_text()
    m = re.search(rf"<!-- example: {name} -->\n```toml\n(.*?)```", text, re.S)
    assert m, f"docs/scenes.md has no example {name}"
    return tomllib.loads(m.group(1))


def _for(robot: str, scene: dict) -> dict:
    """A docs example for the other robot, as the docs say to write it."""
    scene = copy.deepcopy(scene)
    scene["robot"]["model"] = robot
    scene["allowed"][0]["link"] = {"panda": "panda_link0", "iiwa14": "iiwa_link_0"}[robot]
    return scene


@pytest.fixture(params=["numba", "numpy"])
def backend(request, monkeypatch):
    monkeypatch.setenv("NEWTONAPF_KERNELS", request.param)
    return request.param


# ---------------------------------------------------------------- the docs' examples


@pytest.mark.parametrize("example", ["panda_floor", "iiwa_table"])
@pytest.mark.parametrize("robot", ["panda", "iiwa14"])
def test_docs_examples_load_and_plan_and_are_refused_without_their_entry(example, robot):
    pytest.importorskip("pinocchio")
    d = _for(robot, doc_example(example))
    scene = scene_from_dict(d)
    result = solve(scene.problem, scene.q0, scene.settings)
    assert result.reason == "goal"
    every, _ = closest_approach(result, scene.problem)
    base = d["allowed"][0]["link"]
    assert every.pair is not None and not every.pair.startswith(base), every
    assert every.clearance > 0
    del d["allowed"]
    with pytest.raises(CollisionAtStartError, match=rf"{base}_0 is .* from obstacles\[0\]"):
        scene_from_dict(d)


# ---------------------------------------------------------------- no repulsion


def _planar(allowed: list | None, obstacles: list | None = None) -> dict:
    # A 4-link arm along x; a circle near its tip is within rho1 of link 4 only.
    d = {"robot": {"type": "planar", "links": 4, "link_length": 0.25, "q0": [0, 0, 0, 0.3],
                   "link_radius": 0.01},
         "goal": {"position": [0.3, 0.6]},
         "obstacles": obstacles if obstacles is not None else [
             {"name": "post", "center": [1.0, 0.2], "radius": 0.05},
             {"center": [0.0, 0.6], "radius": 0.05}]}
    if allowed is not None:
        d["allowed"] = allowed
    return d


def _spatial(allowed: list | None, with_sphere: bool = True) -> dict:
    obstacles = [{"type": "halfspace", "normal": [0, 0, 1], "offset": -0.1}]
    if with_sphere:
        obstacles.append({"type": "sphere", "name": "ball", "center": [0.4, 0.0, 0.82],
                          "radius": 0.03})
    d = {"robot": {"type": "urdf", "model": "iiwa14", "q0": "home"},
         "goal": {"position": [0.4, 0.3, 0.5]}, "obstacles": obstacles}
    if allowed is not None:
        d["allowed"] = allowed
    return d


def _model(scene, q):
    ev = scene.problem.evaluate(q)
    m = scene.problem.model(ev)
    return ev.value, m.g, m.hessian


def _near(scene, q, j, reach):
    """The link names within ``reach`` [m] of obstacle ``j``, measured without any mask."""
    p = scene.problem
    bare = World(p.robot, p.world.obstacles, self_collision=False)
    rho = bare.proximity(p.robot.state(q), np.inf, np.inf).obstacle_rho[:, j]
    return [p.robot.link_name(i) for i in np.nonzero(rho < reach)[0]]


def _same(a, b):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-15)


def _differ(a, b):
    assert not np.allclose(a[1], b[1], rtol=1e-9, atol=0.0)


def test_an_allowed_circle_has_no_repulsion(backend):
    allowed = scene_from_dict(_planar([{"link": "link 4", "obstacle": "post"}]))
    assert (allowed.problem._kernel is None) == (backend == "numpy")
    plain = scene_from_dict(_planar(None))
    gone = scene_from_dict(_planar(None, [_planar(None)["obstacles"][1]]))
    rng = np.random.default_rng(3)
    for q in allowed.q0 + rng.normal(0.0, 0.01, (5, 4)):
        assert _near(plain, q, 0, 0.13) == ["link 4"]
        a, p, g = _model(allowed, q), _model(plain, q), _model(gone, q)
        _same(a, g)  # as if the post were not there
        _differ(a, p)  # and it was pushing link 4
        c = allowed.problem.evaluate(q).clearance
        assert np.isinf(c.pairs[3, 0]) and np.isfinite(c.pairs[:3, 0]).all()


def test_an_allowed_sphere_has_no_repulsion_on_the_spatial_paths(backend):
    pytest.importorskip("pinocchio")
    plain = scene_from_dict(_spatial(None))
    gone = scene_from_dict(_spatial(None, with_sphere=False))
    near = _near(plain, plain.q0, 1, 0.13)
    assert len(near) >= 2, near  # several capsules feel the ball
    allowed = scene_from_dict(_spatial([{"link": n, "obstacle": "ball"} for n in near]))
    assert (allowed.problem._kernel is None) == (backend == "numpy")
    rng = np.random.default_rng(4)
    for q in allowed.q0 + rng.normal(0.0, 0.02, (4, 7)):
        assert set(_near(plain, q, 1, 0.13)) <= set(near)
        a, p, g = _model(allowed, q), _model(plain, q), _model(gone, q)
        _same(a, g)
        _differ(a, p)
    # Allowing one of them leaves the others' repulsion: neither equal nor the plain one.
    one = scene_from_dict(_spatial([{"link": near[-1], "obstacle": 1}]))
    o = _model(one, one.q0)
    _differ(o, _model(gone, one.q0))
    _differ(o, _model(plain, one.q0))


# ---------------------------------------------------------------- reports


def test_min_clearance_skips_the_allowed_pair_against_brute_force():
    # The base touches the floor (allowed); every other pair counts.
    pytest.importorskip("pinocchio")
    d = doc_example("panda_floor")
    scene = scene_from_dict(d)
    problem = scene.problem
    result = solve(problem, scene.q0, scene.settings)
    every, _ = closest_approach(result, problem)
    bare = World(problem.robot, problem.world.obstacles)
    mask = problem.world.allowed
    best, best_all = np.inf, np.inf
    for q in result.q:
        prox = bare.proximity(problem.robot.state(q), np.inf, np.inf)
        rho = prox.obstacle_rho - problem.rho0
        own = prox.self_rho - problem.self_rho0
        best_all = min(best_all, rho.min(), own.min())
        best = min(best, rho[~mask].min(), own.min())
    assert best_all < 0.0 < best  # the base is inside rho0 of the floor, by design
    assert every.clearance == pytest.approx(best, abs=1e-12)


# ---------------------------------------------------------------- names and globs


def test_globs_match_urdf_links_and_capsules():
    pytest.importorskip("pinocchio")
    d = doc_example("panda_floor")
    robot = scene_from_dict(d).problem.robot
    for pattern, expect in (
        ("panda_link[67]", {"panda_link6", "panda_link7"}),
        ("panda_link1_0", {"panda_link1"}),
        ("*", set(robot.link_frames)),
        ("panda_*hand*", {f for f in robot.link_frames if "hand" in f}),
    ):
        d["allowed"] = [{"link": "panda_link0", "obstacle": 0},
                        {"link": pattern, "obstacle": "floor"}]
        mask = scene_from_dict(d).problem.world.allowed[:, 0]
        got = {robot.link_frames[i] for i in np.nonzero(mask)[0]}
        assert got == expect | {"panda_link0"}, pattern


@pytest.mark.parametrize(("entry", "error", "field", "text"), [
    ({"link": "panda_lnk*", "obstacle": 0}, UnknownNameError, "allowed[1].link",
     "panda_link0_0, panda_link1"),
    ({"link": "panda_link3", "obstacle": "flor"}, UnknownNameError, "allowed[1].obstacle",
     "valid choices: floor"),
    ({"link": "panda_link3", "obstacle": 1}, InputError, "allowed[1].obstacle",
     "an index in [0, 0]"),
    ({"link": "panda_link3", "obstacle": 0.0}, InputError, "allowed[1].obstacle", "float"),
    ({"link": 3, "obstacle": 0}, InputError, "allowed[1].link", "integer 3"),
    ({"link": "panda_link3"}, InputError, "allowed[1].obstacle", "is required"),
    ({"link": "panda_link3", "obstacle": 0, "obstcle": 1}, UnknownNameError,
     "allowed[1].obstcle", "valid choices: link, obstacle"),
])
def test_bad_entries_are_refused_in_one_line(entry, error, field, text):
    pytest.importorskip("pinocchio")
    d = doc_example("panda_floor")
    d["allowed"].append(entry)
    with pytest.raises(error) as info:
        scene_from_dict(d)
    assert info.value.field == field
    assert text in str(info.value) and "\n" not in str(info.value)


def test_obstacle_names_are_unique_strings():
    d = _planar(None)
    d["obstacles"][1]["name"] = "post"
    with pytest.raises(InputError, match=r"obstacles\[1\]\.name: 'post' is already the name "
                                         r"of obstacles\[0\]"):
        scene_from_dict(d)
    d["obstacles"][1]["name"] = 7
    with pytest.raises(InputError, match=r"obstacles\[1\]\.name: must be a string"):
        scene_from_dict(d)


def test_world_allow_in_python_resyncs_the_kernel(backend):
    scene = scene_from_dict(_planar(None))
    gone = scene_from_dict(_planar(None, [_planar(None)["obstacles"][1]]))
    before = _model(scene, scene.q0)
    scene.problem.world.allow("link 4", "post")
    _same(_model(scene, scene.q0), _model(gone, scene.q0))
    _differ(before, _model(gone, scene.q0))
    with pytest.raises(UnknownNameError, match="World.allow.obstacle"):
        scene.problem.world.allow("link 4", "pole")
