"""docs/scenes.md documents every key the scene loader accepts, and each one loads.

The loader's keys are read from the loader itself: a scene with one unknown key in a
table is refused with an UnknownNameError that lists the table's valid keys (that list
is what a user with a typo sees). Those sets are held against the code's own constants
(TOP_KEYS, SolverSettings' fields, CONTROL_KEYS, MOTION_KEYS) and against the docs'
tables, one row per key, each after a ``<!-- keys: TABLE -->`` comment. Every
documented key then has an example below that loads a scene using it and checks that
it took effect.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from newtonapf.errors import UnknownNameError
from newtonapf.scene import OBSTACLE_TYPES, ROBOT_TYPES, Scene, scene_from_dict
from newtonapf.scene.motion import CONTROL_KEYS, MOTION_KEYS, motion_keys
from newtonapf.scene.schema import TOP_KEYS, damping_keys, solver_keys

pytest.importorskip("pinocchio")
pytest.importorskip("coal")

from newtonapf.robots import DEFAULT_ALLOWED, urdf_path  # noqa: E402
from test_scene_spatial import write_cube_stl  # noqa: E402

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scenes.md"
PROBE = "not_a_key"

PLANAR = {"robot": {"type": "planar", "links": 3, "link_length": 0.3},
          "goal": {"position": [0.3, 0.5]}}
LIMITED = {"robot": {"type": "planar", "links": 3, "link_length": 0.3, "lower": -3.0,
                     "upper": 3.0}, "goal": {"position": [0.3, 0.5]}}
CHAIN = {"robot": {"type": "chain", "links": 4}, "goal": {"position": [0.25, 0.1, 0.1]}}
IIWA = {"robot": {"type": "urdf", "model": "iiwa14"}, "goal": {"position": [0.4, 0.0, 0.6]}}
IIWA_FILE = {"robot": {"type": "urdf", "urdf": urdf_path("iiwa14"), "q0": "middle",
                       "allowed_collisions": [list(p) for p in DEFAULT_ALLOWED["iiwa14"]]},
             "goal": {"position": [0.4, 0.0, 0.6]}}
ALLOWED = {**PLANAR, "obstacles": [{"center": [1.0, 1.0], "radius": 0.1, "name": "post"}],
           "allowed": [{"link": "link 3", "obstacle": 0}]}
ATTACHED = {  # one attachment of each shape type, on the chain's tip
    "sphere": {"type": "sphere", "frame": "tip", "radius": 0.02},
    "capsule": {"type": "capsule", "frame": "tip", "a": [0, 0, 0], "b": [0.1, 0, 0],
                "radius": 0.02},
    "box": {"type": "box", "frame": "tip", "size": [0.1, 0.04, 0.02]},
}
BASES = {"planar": PLANAR, "limited": LIMITED, "chain": CHAIN, "iiwa": IIWA,
         "iiwa_file": IIWA_FILE, "allowed": ALLOWED}


# ---------------------------------------------------------------- the docs' tables


def documented() -> dict[str, list[tuple[str, ...]]]:
    """Table name -> its rows: ``(key,)``, or ``(type, key)`` in ``obstacles[type]``."""
    lines = DOCS.read_text().splitlines()
    tables: dict[str, list[tuple[str, ...]]] = {}
    for i, line in enumerate(lines):
        m = re.fullmatch(r"<!-- keys: (\S+) -->", line.strip())
        if m is None:
            continue
        name = m.group(1)
        assert name not in tables, f"two tables for {name}"
        rows = []
        body = [ln for ln in _table_after(lines, i + 1)][2:]  # after the header and rule
        kind = None
        for row in body:
            cells = [c.strip() for c in row.strip().strip("|").split("|")]
            if name == "obstacles[type]":
                kind = _one_key(cells[0], name, row) if cells[0] else kind
                assert kind is not None, row
                rows.append((kind, _one_key(cells[1], name, row)))
            else:
                rows.append((_one_key(cells[0], name, row),))
        assert len(rows) == len(set(rows)), f"{name}: a key has two rows"
        tables[name] = rows
    return tables


def _table_after(lines: list[str], start: int) -> list[str]:
    out = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        out.append(line)
    assert len(out) >= 3, f"no table after line {start} of {DOCS.name}"
    return out


def _one_key(cell: str, table: str, row: str) -> str:
    m = re.fullmatch(r"`([a-z_0-9]+)`", cell)
    assert m, f"{table}: a row's key cell must be one key in backquotes: {row}"
    return m.group(1)


def doc_keys(tables: Mapping[str, list[tuple[str, ...]]], name: str) -> set[str]:
    return {r[-1] for r in tables[name]}


def doc_obstacle_keys(tables: Mapping[str, list[tuple[str, ...]]], kind: str) -> set[str]:
    own = {key for k, key in tables["obstacles[type]"] if k == kind}
    return doc_keys(tables, "obstacles") | own | (
        doc_keys(tables, "obstacles.motion") if motion_keys(kind) else set())


# ---------------------------------------------------------------- the loader's keys


def _insert(scene: dict, path: tuple[Any, ...], value: Any) -> dict:
    scene = copy.deepcopy(scene)
    t = scene
    for step in path:
        if isinstance(t, dict):
            t = t.setdefault(step, {})
        else:
            t = t[step]
    t[PROBE] = value
    return scene


def accepted(scene: dict, path: tuple[Any, ...] = ()) -> set[str]:
    """The keys the loader accepts in the table at ``path`` of ``scene``."""
    with pytest.raises(UnknownNameError) as info:
        scene_from_dict(_insert(scene, path, 0))
    assert info.value.name == PROBE, (path, str(info.value))
    return set(info.value.choices)


def obstacle_keys(kind: str) -> set[str]:
    """The keys the loader accepts in an obstacle of type ``kind``, tried on each robot."""
    errors = []
    for base in (PLANAR, CHAIN):
        scene = {**base, "obstacles": [{"type": kind, PROBE: 0}]}
        try:
            scene_from_dict(scene)
        except UnknownNameError as e:
            if e.name == PROBE:
                return set(e.choices)
            errors.append(str(e))
        except Exception as e:  # noqa: BLE001 - what the probe met instead, for the message
            errors.append(str(e))
    raise AssertionError(f"the probe of obstacle type {kind!r} met: {errors}")


TABLES: dict[str, Callable[[], set[str]]] = {
    "top": lambda: accepted(PLANAR),
    "goal.planar": lambda: accepted(PLANAR, ("goal",)),
    "goal.spatial": lambda: accepted(CHAIN, ("goal",)),
    "field": lambda: accepted(PLANAR, ("field",)),
    "field.self_collision": lambda: accepted(PLANAR, ("field", "self_collision")),
    "field.joint_limits": lambda: accepted(PLANAR, ("field", "joint_limits")),
    "solver": lambda: accepted(PLANAR, ("solver",)),
    "solver.damping": lambda: accepted(PLANAR, ("solver", "damping")),
    "control": lambda: accepted(PLANAR, ("control",)),
    "allowed": lambda: accepted(ALLOWED, ("allowed", 0)),
    "robot.attached": lambda: set().union(*(
        accepted(_merge(CHAIN, {"robot": {"attached": [entry]}}), ("robot", "attached", 0))
        for entry in ATTACHED.values())),
}
"""Every table the loader reads, but the robot and obstacle types (probed per type)."""


def test_the_loader_keys_are_the_codes_own():
    assert TABLES["top"]() == set(TOP_KEYS)
    assert TABLES["control"]() == set(CONTROL_KEYS)
    assert TABLES["solver"]() == {*solver_keys(), "damping"}
    assert TABLES["solver.damping"]() == set(damping_keys())
    assert accepted(IIWA, ("goal",)) == TABLES["goal.spatial"]()
    for kind in OBSTACLE_TYPES:
        assert set(motion_keys(kind)) <= obstacle_keys(kind), kind


@pytest.fixture(scope="module")
def tables() -> dict[str, list[tuple[str, ...]]]:
    return documented()


@pytest.mark.parametrize("name", sorted(TABLES))
def test_docs_table_lists_every_key_of(tables, name):
    assert name in tables, f"docs/scenes.md has no <!-- keys: {name} --> table"
    loader, docs = TABLES[name](), doc_keys(tables, name)
    assert loader - docs == set(), f"{name}: keys without a row in docs/scenes.md"
    assert docs - loader == set(), f"{name}: rows the loader does not accept"


@pytest.mark.parametrize("kind", sorted(ROBOT_TYPES))
def test_docs_table_lists_every_key_of_robot_type(tables, kind):
    name = f"robot.{kind}"
    assert name in tables, f"docs/scenes.md has no <!-- keys: {name} --> table"
    assert accepted({"robot": {"type": kind}, "goal": {"position": [0.0, 0.0]}},
                    ("robot",)) == doc_keys(tables, name)


@pytest.mark.parametrize("kind", sorted(OBSTACLE_TYPES))
def test_docs_tables_list_every_key_of_obstacle_type(tables, kind):
    assert obstacle_keys(kind) == doc_obstacle_keys(tables, kind)


def test_docs_have_no_table_the_loader_lacks(tables):
    robots = {f"robot.{k}" for k in ROBOT_TYPES}
    assert set(tables) == {*TABLES, *robots, "obstacles", "obstacles[type]", "obstacles.motion"}
    assert {k for k, _ in tables["obstacles[type]"]} == set(OBSTACLE_TYPES)
    assert doc_keys(tables, "obstacles.motion") == set(MOTION_KEYS)


def test_a_typo_in_a_sphere_lists_every_valid_key():
    scene = {**CHAIN, "obstacles": [{"type": "sphere", "center": [1.0, 1.0, 1.0],
                                     "raduis": 0.1}]}
    with pytest.raises(UnknownNameError) as info:
        scene_from_dict(scene)
    assert info.value.field == "obstacles[0].raduis"
    assert str(info.value).endswith(
        "valid choices: " + ", ".join(sorted(obstacle_keys("sphere"))))
    assert {"center", "radius", "type", "velocity", "path", "loop"} <= set(info.value.choices)
    # A half-space cannot move: its list has no motion key.
    scene["obstacles"] = [{"type": "halfspace", "normal": [0, 0, 1], "offset": -1, "vel": 1}]
    with pytest.raises(UnknownNameError) as info:
        scene_from_dict(scene)
    assert set(info.value.choices) == {"type", "normal", "offset", "point", "name"}


# ---------------------------------------------------------------- every key, loaded


def _merge(base: dict, patch: Mapping[str, Any]) -> dict:
    out = copy.deepcopy(base)
    for k, v in patch.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


Patch = Mapping[str, Any] | Callable[[Path], Mapping[str, Any]]
Check = Callable[[Scene], bool]
SPHERE = {"type": "sphere", "center": [0.6, -0.5, 0.3], "radius": 0.05}
CIRCLE = {"center": [1.0, 1.0], "radius": 0.1}


def _obstacle(base: str, entry: Mapping[str, Any]) -> tuple[str, Patch]:
    return base, {"obstacles": [dict(entry)]}


def _first(scene: Scene) -> dict:
    return scene.config["obstacles"][0]


def _mesh(tmp: Path, **extra: Any) -> dict:
    write_cube_stl(tmp / "cube.stl")
    return {"obstacles": [{"type": "mesh", "file": str(tmp / "cube.stl"),
                           "position": [0.6, -0.5, 0.3], **extra}]}


def _package_dirs(tmp: Path) -> dict:
    (tmp / "pkgs").mkdir(exist_ok=True)
    return {"robot": {"package_dirs": [str(tmp / "pkgs")]}}


EXAMPLES: dict[tuple[str, ...], tuple[str, Patch, Check]] = {
    ("top", "name"): ("planar", {"name": "my scene"}, lambda s: s.name == "my scene"),
    ("top", "robot"): ("planar", {}, lambda s: s.problem.nq == 3),
    ("top", "goal"): ("planar", {}, lambda s: list(s.problem.attraction.goal) == [0.3, 0.5]),
    ("top", "obstacles"): ("planar", {"obstacles": [CIRCLE]},
                           lambda s: s.problem.world.obstacles[0].count == 1),
    ("top", "field"): ("planar", {"field": {"rho0": 0.02}}, lambda s: s.problem.rho0 == 0.02),
    ("top", "solver"): ("planar", {"solver": {"max_iterations": 7}},
                        lambda s: s.settings.max_iterations == 7),
    ("top", "control"): ("planar", {"control": {"rate": 250.0}},
                         lambda s: s.control.rate == 250.0),
    ("robot.planar", "type"): ("planar", {}, lambda s: s.problem.robot.dim == 2),
    ("robot.planar", "links"): ("planar", {"robot": {"links": 4}},
                                lambda s: s.problem.nq == 4),
    ("robot.planar", "link_length"): (
        "planar", {"robot": {"link_length": [0.3, 0.2, 0.1]}},
        lambda s: list(s.problem.robot.link_lengths) == [0.3, 0.2, 0.1]),
    ("robot.planar", "base"): ("planar", {"robot": {"base": [0.1, 0.0]}},
                               lambda s: list(s.problem.robot.base) == [0.1, 0.0]),
    ("robot.planar", "q0"): ("planar", {"robot": {"q0": [1.5, 0.1, 0.0]}},
                             lambda s: list(s.q0) == [1.5, 0.1, 0.0]),
    ("robot.planar", "link_radius"): ("planar", {"robot": {"link_radius": 0.01}},
                                      lambda s: np.all(s.problem.robot.radii == 0.01)),
    ("robot.planar", "lower"): ("planar", {"robot": {"lower": -3.0}},
                                lambda s: np.all(s.problem.robot.lower == -3.0)),
    ("robot.planar", "upper"): ("planar", {"robot": {"upper": 3.0}},
                                lambda s: np.all(s.problem.robot.upper == 3.0)),
    ("robot.urdf", "type"): ("iiwa", {}, lambda s: s.problem.robot.nq == 7),
    ("robot.urdf", "model"): ("iiwa", {"robot": {"model": "panda"}},
                              lambda s: "panda_link1" in s.problem.robot.link_frames),
    ("robot.urdf", "urdf"): ("iiwa_file", {},
                             lambda s: s.config["robot"]["urdf"] == urdf_path("iiwa14")),
    ("robot.urdf", "package_dirs"): (
        "iiwa_file", _package_dirs, lambda s: len(s.config["robot"]["package_dirs"]) == 1),
    ("robot.urdf", "q0"): ("iiwa", {"robot": {"q0": "middle"}},
                           lambda s: np.allclose(s.q0, s.problem.robot.middle())),
    ("robot.urdf", "ee_frame"): ("iiwa", {"robot": {"ee_frame": "iiwa_link_7"}},
                                 lambda s: s.problem.robot.ee_frame == "iiwa_link_7"),
    ("robot.urdf", "allowed_collisions"): (
        "iiwa", {"robot": {"allowed_collisions": [["iiwa_link_1", "iiwa_link_3"]]}},
        lambda s: s.config["robot"]["allowed_collisions"] == [["iiwa_link_1", "iiwa_link_3"]]),
    ("robot.urdf", "attached"): (
        "iiwa", {"robot": {"attached": [{"type": "sphere", "frame": "iiwa_link_ee",
                                         "radius": 0.03}]}},
        lambda s: s.problem.robot.link_names[-1] == "attached_0"),
    ("robot.chain", "attached"): ("chain", {"robot": {"attached": [ATTACHED["sphere"]]}},
                                  lambda s: s.problem.robot.link_names[-1] == "attached_0"),
    ("robot.attached", "frame"): (
        "chain", {"robot": {"attached": [{**ATTACHED["sphere"], "frame": "link_2"}]}},
        lambda s: s.problem.robot.link_joint[-1] == 2),
    ("robot.attached", "type"): ("chain", {"robot": {"attached": [ATTACHED["capsule"]]}},
                                 lambda s: s.config["robot"]["attached"][0]["type"] == "capsule"),
    ("robot.attached", "name"): (
        "chain", {"robot": {"attached": [{**ATTACHED["sphere"], "name": "tool"}]}},
        lambda s: s.problem.robot.link_names[-1] == "tool"),
    ("robot.attached", "position"): (
        "chain", {"robot": {"attached": [{**ATTACHED["sphere"], "position": [0.05, 0, 0]}]}},
        lambda s: _attached_at(s, [0.05, 0.0, 0.0], [0.05, 0.0, 0.0])),
    ("robot.attached", "orientation"): (
        "chain", {"robot": {"attached": [{**ATTACHED["capsule"],
                                          "orientation": [0.7071068, 0, -0.7071068, 0]}]}},
        lambda s: _attached_at(s, [0.0, 0.0, 0.0], [0.0, 0.0, 0.1])),
    ("robot.attached", "radius"): ("chain", {"robot": {"attached": [ATTACHED["sphere"]]}},
                                   lambda s: s.problem.robot.radii[-1] == 0.02
                                   and s.problem.robot.n_links == 5),
    ("robot.attached", "a"): (
        "chain", {"robot": {"attached": [{**ATTACHED["capsule"], "a": [0.02, 0, 0]}]}},
        lambda s: _attached_at(s, [0.02, 0.0, 0.0], [0.1, 0.0, 0.0])),
    ("robot.attached", "b"): ("chain", {"robot": {"attached": [ATTACHED["capsule"]]}},
                              lambda s: _attached_at(s, [0.0, 0.0, 0.0], [0.1, 0.0, 0.0])),
    ("robot.attached", "size"): ("chain", {"robot": {"attached": [ATTACHED["box"]]}},
                                 lambda s: np.isclose(s.problem.robot.radii[-1],
                                                      np.hypot(0.02, 0.01))),
    ("robot.chain", "type"): ("chain", {}, lambda s: s.problem.robot.dim == 3),
    ("robot.chain", "links"): ("chain", {"robot": {"links": 5}}, lambda s: s.problem.nq == 5),
    ("robot.chain", "link_length"): ("chain", {"robot": {"link_length": 0.15}},
                                     lambda s: s.config["robot"]["link_length"] == 0.15),
    ("robot.chain", "link_radius"): ("chain", {"robot": {"link_radius": 0.01}},
                                     lambda s: np.all(s.problem.robot.radii == 0.01)),
    ("robot.chain", "base"): ("chain", {"robot": {"base": [0.0, 0.0, 0.1]}},
                              lambda s: s.config["robot"]["base"] == [0.0, 0.0, 0.1]),
    ("robot.chain", "base_orientation"): (
        "chain", {"robot": {"base_orientation": [0.7071068, 0, -0.7071068, 0]}},
        lambda s: np.allclose(s.problem.robot.state(np.zeros(4)).p_world_ee, [0, 0, 0.4])),
    ("robot.chain", "joint_limit"): ("chain", {"robot": {"joint_limit": 2.0}},
                                     lambda s: np.all(s.problem.robot.upper == 2.0)),
    ("robot.chain", "q0"): ("chain", {"robot": {"q0": [0.1, 0.0, 0.0, 0.0]}},
                            lambda s: list(s.q0) == [0.1, 0.0, 0.0, 0.0]),
    ("robot.chain", "ee_frame"): ("chain", {"robot": {"ee_frame": "link_4"}},
                                  lambda s: s.problem.robot.ee_frame == "link_4"),
    ("goal.planar", "position"): ("planar", {"goal": {"position": [0.2, 0.6]}},
                                  lambda s: list(s.problem.attraction.goal) == [0.2, 0.6]),
    ("goal.planar", "tolerance"): ("planar", {"goal": {"tolerance": 0.02}},
                                   lambda s: s.settings.tolerance == 0.02),
    ("goal.spatial", "frame"): ("chain", {"goal": {"frame": "link_4"}},
                                lambda s: s.problem.robot.ee_frame == "link_4"),
    ("goal.spatial", "position"): ("chain", {"goal": {"position": [0.2, 0.1, 0.2]}},
                                   lambda s: list(s.problem.attraction.goal) == [0.2, 0.1, 0.2]),
    ("goal.spatial", "orientation"): ("chain", {"goal": {"orientation": [1, 0, 0, 0]}},
                                      lambda s: len(s.problem.goal_fields) == 2),
    ("goal.spatial", "tolerance"): ("chain", {"goal": {"tolerance": 0.02}},
                                    lambda s: s.settings.tolerance == 0.02),
    ("goal.spatial", "orientation_tolerance"): (
        "chain", {"goal": {"orientation": [1, 0, 0, 0], "orientation_tolerance": 0.05}},
        lambda s: s.settings.orientation_tolerance == 0.05),
    ("goal.spatial", "k_ori"): ("chain", {"goal": {"orientation": [1, 0, 0, 0], "k_ori": 0.5}},
                                lambda s: s.problem.goal_fields[1].k_ori == 0.5),
    ("obstacles", "type"): ("planar", {"obstacles": [{"type": "circle", **CIRCLE}]},
                            lambda s: _first(s)["type"] == "circle"),
    ("obstacles", "name"): ("planar", {"obstacles": [{**CIRCLE, "name": "post"}]},
                            lambda s: s.problem.world.names == ["post"]),
    ("top", "allowed"): ("planar", {"obstacles": [CIRCLE],
                                    "allowed": [{"link": "link 3", "obstacle": 0}]},
                         lambda s: s.problem.world.allowed[:, 0].tolist() == [False, False,
                                                                                True]),
    ("allowed", "link"): ("allowed", {"allowed": [{"link": "link [12]", "obstacle": 0}]},
                          lambda s: s.problem.world.allowed[:, 0].tolist() == [True, True,
                                                                               False]),
    ("allowed", "obstacle"): (
        "allowed", {"obstacles": [CIRCLE, {**CIRCLE, "center": [-1.0, 1.0], "name": "b"}],
                    "allowed": [{"link": "link 3", "obstacle": "b"}]},
        lambda s: s.problem.world.allowed[2].tolist() == [False, True]),
    ("obstacles[circle]", "center"): ("planar", {"obstacles": [CIRCLE]},
                                      lambda s: _first(s)["center"] == [1.0, 1.0]),
    ("obstacles[circle]", "radius"): ("planar", {"obstacles": [CIRCLE]},
                                      lambda s: _first(s)["radius"] == 0.1),
    ("obstacles[sphere]", "center"): ("chain", {"obstacles": [SPHERE]},
                                      lambda s: _first(s)["center"] == [0.6, -0.5, 0.3]),
    ("obstacles[sphere]", "radius"): ("chain", {"obstacles": [SPHERE]},
                                      lambda s: _first(s)["radius"] == 0.05),
    ("obstacles[capsule]", "a"): (
        "chain", {"obstacles": [{"type": "capsule", "a": [0.6, -0.5, 0.0],
                                 "b": [0.6, -0.5, 0.5], "radius": 0.05}]},
        lambda s: _first(s)["a"] == [0.6, -0.5, 0.0]),
    ("obstacles[capsule]", "b"): (
        "chain", {"obstacles": [{"type": "capsule", "a": [0.6, -0.5, 0.0],
                                 "b": [0.6, -0.5, 0.5]}]},
        lambda s: _first(s)["b"] == [0.6, -0.5, 0.5]),
    ("obstacles[capsule]", "radius"): (
        "chain", {"obstacles": [{"type": "capsule", "a": [0.6, -0.5, 0.0],
                                 "b": [0.6, -0.5, 0.5], "radius": 0.05}]},
        lambda s: _first(s)["radius"] == 0.05),
    ("obstacles[box]", "center"): (
        "chain", {"obstacles": [{"type": "box", "center": [0.6, -0.5, 0.3],
                                 "size": [0.1, 0.2, 0.3]}]},
        lambda s: _first(s)["center"] == [0.6, -0.5, 0.3]),
    ("obstacles[box]", "size"): (
        "chain", {"obstacles": [{"type": "box", "center": [0.6, -0.5, 0.3],
                                 "size": [0.1, 0.2, 0.3]}]},
        lambda s: _first(s)["size"] == [0.1, 0.2, 0.3]),
    ("obstacles[box]", "orientation"): (
        "chain", {"obstacles": [{"type": "box", "center": [0.6, -0.5, 0.3],
                                 "size": [0.1, 0.2, 0.3], "orientation": [0, 0, 0, 2]}]},
        lambda s: _first(s)["orientation"] == [0.0, 0.0, 0.0, 1.0]),
    ("obstacles[halfspace]", "normal"): (
        "chain", {"obstacles": [{"type": "halfspace", "normal": [0, 0, 2], "offset": -0.2}]},
        lambda s: _first(s)["normal"] == [0.0, 0.0, 1.0]),
    ("obstacles[halfspace]", "offset"): (
        "chain", {"obstacles": [{"type": "halfspace", "normal": [0, 0, 1], "offset": -0.2}]},
        lambda s: _first(s)["offset"] == -0.2),
    ("obstacles[halfspace]", "point"): (
        "chain", {"obstacles": [{"type": "halfspace", "normal": [0, 0, 1],
                                 "point": [0.3, 0.3, -0.25]}]},
        lambda s: _first(s)["offset"] == -0.25),
    ("obstacles[mesh]", "file"): ("chain", _mesh, lambda s: _first(s)["file"].endswith(
        "cube.stl")),
    ("obstacles[mesh]", "position"): ("chain", _mesh,
                                      lambda s: _first(s)["position"] == [0.6, -0.5, 0.3]),
    ("obstacles[mesh]", "orientation"): (
        "chain", lambda t: _mesh(t, orientation=[0, 0, 0, 1]),
        lambda s: _first(s)["orientation"] == [0.0, 0.0, 0.0, 1.0]),
    ("obstacles[mesh]", "scale"): ("chain", lambda t: _mesh(t, scale=0.5),
                                   lambda s: _first(s)["scale"] == 0.5),
    ("obstacles.motion", "velocity"): (
        "planar", {"obstacles": [{**CIRCLE, "velocity": [0.1, 0.0]}]},
        lambda s: _moved(s, 2.0, [1.2, 1.0])),
    ("obstacles.motion", "path"): (
        "planar", {"obstacles": [{"radius": 0.1, "path": [[0, 1.0, 1.0], [1, 1.2, 1.0]]}]},
        lambda s: _moved(s, 5.0, [1.2, 1.0])),
    ("obstacles.motion", "loop"): (
        "planar", {"obstacles": [{"radius": 0.1, "loop": True, "path": [
            [0, 1.0, 1.0], [1, 1.2, 1.0], [2, 1.0, 1.0]]}]},
        lambda s: _moved(s, 3.0, [1.2, 1.0])),
    ("field", "rho0"): ("planar", {"field": {"rho0": 0.02}}, lambda s: s.problem.rho0 == 0.02),
    ("field", "rho1"): ("planar", {"field": {"rho1": 0.2}},
                        lambda s: s.problem.fields[1].barrier.rho1 == 0.2),
    ("field", "k_att"): ("planar", {"field": {"k_att": 2.0}},
                         lambda s: s.problem.attraction.k_att == 2.0),
    ("field", "k_rep"): ("planar", {"field": {"k_rep": 0.01}},
                         lambda s: s.problem.fields[1].barrier.gain == 0.01),
    ("field", "repulsion"): ("planar", {"field": {"repulsion": "khatib"}},
                             lambda s: s.problem.fields[1].barrier.profile == "khatib"),
    ("field", "hessian"): ("planar", {"field": {"hessian": "full"}},
                           lambda s: s.problem.full_hessian),
    ("field", "self_collision"): ("planar", {"field": {"self_collision": {"enabled": False}}},
                                  lambda s: len(s.problem.fields) == 2),
    ("field", "joint_limits"): ("limited", {"field": {"joint_limits": {"rho1": 0.2}}},
                                lambda s: s.problem.fields[-1].barrier.rho1 == 0.2),
    ("field.self_collision", "enabled"): (
        "planar", {"field": {"self_collision": {"enabled": False}}},
        lambda s: s.problem.world.pairs.shape[0] == 0),
    ("field.self_collision", "rho0"): ("planar", {"field": {"self_collision": {"rho0": 0.02}}},
                                       lambda s: s.problem.self_rho0 == 0.02),
    ("field.self_collision", "rho1"): (
        "planar", {"field": {"self_collision": {"rho1": 0.08}}},
        lambda s: s.problem.fields[2].barrier.rho1 == 0.08),
    ("field.self_collision", "k"): ("planar", {"field": {"self_collision": {"k": 0.01}}},
                                    lambda s: s.problem.fields[2].barrier.gain == 0.01),
    ("field.joint_limits", "enabled"): (
        "limited", {"field": {"joint_limits": {"enabled": False}}},
        lambda s: s.problem.joint_rho0 is None),
    ("field.joint_limits", "rho0"): ("limited", {"field": {"joint_limits": {"rho0": 0.05}}},
                                     lambda s: s.problem.joint_rho0 == 0.05),
    ("field.joint_limits", "rho1"): ("limited", {"field": {"joint_limits": {"rho1": 0.2}}},
                                     lambda s: s.problem.fields[-1].barrier.rho1 == 0.2),
    ("field.joint_limits", "k"): ("limited", {"field": {"joint_limits": {"k": 0.01}}},
                                  lambda s: s.problem.fields[-1].barrier.gain == 0.01),
    ("solver", "method"): ("planar", {"solver": {"method": "gd"}},
                           lambda s: s.settings.method == "gd"),
    ("solver", "step"): ("planar", {"solver": {"step": "paper"}},
                         lambda s: s.settings.step == "paper"),
    ("solver", "alpha"): ("planar", {"solver": {"alpha": 0.01}},
                          lambda s: s.settings.alpha == 0.01),
    ("solver", "max_step"): ("planar", {"solver": {"max_step": 0.1}},
                             lambda s: s.settings.max_step == 0.1),
    ("solver", "beta"): ("planar", {"solver": {"beta": 0.5}}, lambda s: s.settings.beta == 0.5),
    ("solver", "orientation_tolerance"): (
        "chain", {"goal": {"orientation": [1, 0, 0, 0]},
                  "solver": {"orientation_tolerance": 0.05}},
        lambda s: s.config["goal"]["orientation_tolerance"] == 0.05),
    ("solver", "max_iterations"): ("planar", {"solver": {"max_iterations": 7}},
                                   lambda s: s.settings.max_iterations == 7),
    ("solver", "stop_at_goal"): ("planar", {"solver": {"stop_at_goal": False}},
                                 lambda s: not s.settings.stop_at_goal),
    ("solver", "settle_step"): ("planar", {"solver": {"settle_step": 1e-6}},
                                lambda s: s.settings.settle_step == 1e-6),
    ("solver", "min_step"): ("planar", {"solver": {"min_step": 1e-9}},
                             lambda s: s.settings.min_step == 1e-9),
    ("solver", "stall_window"): ("planar", {"solver": {"stall_window": 50}},
                                 lambda s: s.settings.stall_window == 50),
    ("solver", "stall_tol"): ("planar", {"solver": {"stall_tol": 1e-4}},
                              lambda s: s.settings.stall_tol == 1e-4),
    ("solver", "damping"): ("planar", {"solver": {"damping": {"shift": 3.0}}},
                            lambda s: s.settings.damping.shift == 3.0),
    ("solver", "fallback"): ("planar", {"solver": {"fallback": "ompl"}},
                             lambda s: s.settings.fallback == "ompl"
                             and s.controller().fallback is not None),
    ("solver", "global_planner"): ("planar", {"solver": {"global_planner": "prm"}},
                                   lambda s: s.settings.global_planner == "prm"),
    ("solver", "global_time"): ("planar", {"solver": {"global_time": 2.5}},
                                lambda s: s.settings.global_time == 2.5),
    ("solver", "seed"): ("planar", {"solver": {"seed": 7}}, lambda s: s.settings.seed == 7),
    ("solver.damping", "shift"): ("planar", {"solver": {"damping": {"shift": 3.0}}},
                                  lambda s: s.settings.damping.shift == 3.0),
    ("solver.damping", "epsilon"): ("planar", {"solver": {"damping": {"epsilon": 0.2}}},
                                    lambda s: s.settings.damping.epsilon == 0.2),
    ("solver.damping", "lambda_max"): ("planar", {"solver": {"damping": {"lambda_max": 0.1}}},
                                       lambda s: s.settings.damping.lambda_max == 0.1),
    ("solver.damping", "floor"): ("planar", {"solver": {"damping": {"floor": 1e-6}}},
                                  lambda s: s.settings.damping.floor == 1e-6),
    ("control", "rate"): ("planar", {"control": {"rate": 250.0}},
                          lambda s: s.controller().rate == 250.0),
    ("control", "duration"): ("planar", {"control": {"duration": 2.5}},
                              lambda s: s.control.duration == 2.5),
    ("control", "max_joint_velocity"): (
        "planar", {"control": {"max_joint_velocity": [0.5, 0.6, 0.7]}},
        lambda s: list(s.controller().max_joint_velocity) == [0.5, 0.6, 0.7]),
    ("control", "max_joint_acceleration"): (
        "planar", {"control": {"max_joint_acceleration": 2.0}},
        lambda s: np.all(s.controller().max_joint_acceleration == 2.0)),
    ("control", "hold"): ("planar", {"control": {"hold": True}}, lambda s: s.control.hold),
    ("control", "max_joint_jerk"): (
        "planar", {"control": {"max_joint_jerk": [100.0, 200.0, 300.0]}},
        lambda s: list(s.controller().limits.jerk) == [100.0, 200.0, 300.0]),
    ("control", "gain"): ("planar", {"control": {"gain": 2.5}},
                          lambda s: s.controller().gain == 2.5),
    ("control", "horizon"): ("planar", {"control": {"horizon": 0.2}},
                             lambda s: s.controller().filter.horizon == 0.2),
    ("control", "law"): ("planar", {"control": {"law": "legacy"}},
                         lambda s: s.controller().law == "legacy"),
    ("control", "filter"): ("planar", {"control": {"filter": "none"}},
                            lambda s: s.controller().filter is None),
    ("control", "stall_time"): (
        "planar", {"control": {"stall_time": 0.5}, "solver": {"fallback": "ompl"}},
        lambda s: s.controller().fallback.stall_time == 0.5),
}
"""(table, key) -> (base scene, the keys to add, a check that the key took effect)."""


def _attached_at(scene: Scene, a: list[float], b: list[float]) -> bool:
    """Whether the last capsule's axis runs from ``a`` to ``b`` in the goal frame [m]."""
    robot = scene.problem.robot
    s = robot.state(scene.q0)
    ends = [s.R_world_ee.T @ (p[-1] - s.p_world_ee) for p in (s.seg_a, s.seg_b)]
    return robot.n_links == 5 and bool(np.allclose(ends, [a, b], atol=1e-6))


def _moved(scene: Scene, t: float, where: list[float]) -> bool:
    scene.motion.apply(t)
    return bool(np.allclose(scene.problem.world.obstacle_positions()[0], where))


def _rows(tables: Mapping[str, list[tuple[str, ...]]]) -> list[tuple[str, ...]]:
    out = []
    for name, rows in tables.items():
        for row in rows:
            out.append((f"obstacles[{row[0]}]", row[1]) if len(row) == 2 else (name, row[0]))
    return out


ROWS = _rows(documented())


def test_every_documented_key_has_an_example():
    missing = [row for row in ROWS if row not in EXAMPLES]
    assert not missing, f"add an example to EXAMPLES for: {missing}"
    assert set(EXAMPLES) <= set(ROWS), "examples of keys the docs do not list"


@pytest.mark.parametrize("row", ROWS, ids=[".".join(r) for r in ROWS])
def test_documented_key_loads_and_takes_effect(row, tmp_path):
    if row not in EXAMPLES:
        pytest.fail(f"no example for {row}: add one to EXAMPLES")
    base, patch, check = EXAMPLES[row]
    patch = patch(tmp_path) if callable(patch) else patch
    scene = scene_from_dict(_merge(BASES[base], patch), path=tmp_path / "scene.toml")
    assert check(scene), (row, patch)
    if not patch:
        return  # the base scene uses the key itself (a robot's type, a required table)
    # The key made the difference: the base scene alone fails the check.
    plain = scene_from_dict(copy.deepcopy(BASES[base]), path=tmp_path / "scene.toml")
    try:
        passed = check(plain)
    except (AttributeError, IndexError, KeyError, TypeError):
        passed = False
    assert not passed, f"{row}: the check passes without the key"
