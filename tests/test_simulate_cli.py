"""``newtonapf simulate`` end to end, and the scene keys for motion and control."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from newtonapf.cli import main
from newtonapf.errors import InputError
from newtonapf.scene import load_scene, read_toml, scene_from_dict

SCENES = Path(__file__).resolve().parents[1] / "scenes"

SUMMARY_KEYS = {
    "converged", "reason", "final_error", "final_orientation_error", "min_clearance",
    "min_self_clearance", "time_to_goal", "violations", "recoveries", "ticks",
    "deadline_misses", "latency_us", "max_joint_speed",
}


@pytest.mark.parametrize("name", ["planar_dynamic", "panda_crossing", "iiwa_sweep"])
def test_shipped_dynamic_scenes_reach_the_goal_without_violations(name, tmp_path, capsys):
    out, js = tmp_path / "traj.csv", tmp_path / "s.json"
    code = main(["simulate", str(SCENES / f"{name}.toml"), "--out", str(out), "--json", str(js),
                 "--quiet"])
    s = json.loads(js.read_text())
    assert code == 0, s
    assert SUMMARY_KEYS <= set(s)
    assert s["converged"] and s["violations"] == 0 and s["recoveries"] == 0
    assert s["min_clearance"] > 0
    assert set(s["latency_us"]) == {"p50", "p99", "max"}
    rows = out.read_text().splitlines()
    nq = (len(rows[0].split(",")) - 1) // 3
    assert rows[0] == "t," + ",".join(f"{k}{i + 1}" for k in ("q", "qd", "qdd") for i in range(nq))
    assert len(rows) == s["ticks"] + 2
    t = np.array([float(r.split(",")[0]) for r in rows[1:]])
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), 1.0 / s["rate"], rtol=1e-9)


def test_flags_override_the_control_table(tmp_path):
    js = tmp_path / "s.json"
    code = main(["simulate", str(SCENES / "paper_test2.toml"), "--rate", "200", "--duration",
                 "0.5", "--max-joint-velocity", "0.3", "--json", str(js), "--quiet"])
    s = json.loads(js.read_text())
    assert code == 1 and s["reason"] == "duration"
    assert s["rate"] == 200.0 and s["ticks"] == 100
    assert s["max_joint_speed"] == pytest.approx(0.3, rel=1e-9)


def test_hold_runs_on_after_the_goal(tmp_path):
    # The arm waits for the crossing spheres and reaches the goal after about 5.2 s.
    js = tmp_path / "s.json"
    code = main(["simulate", str(SCENES / "panda_crossing.toml"), "--hold", "--duration", "6.5",
                 "--json", str(js), "--quiet"])
    s = json.loads(js.read_text())
    assert code == 0 and s["reason"] == "duration" and s["ticks"] == 6500
    assert s["time_to_goal"] < 6.5 and s["time_at_goal"] > 0 and s["violations"] == 0


def _with_obstacle(**keys):
    d = read_toml(SCENES / "paper_test2.toml")
    d["obstacles"][0] = {**d["obstacles"][0], **keys}
    return d


@pytest.mark.parametrize(
    ("keys", "where"),
    [
        ({"velocity": [0.1, 0.0], "path": [[0, 0.2, 0.3], [1, 0.3, 0.3]]}, "obstacles[0].path"),
        ({"loop": True}, "obstacles[0].loop"),
        ({"path": [[0, 0.2, 0.3], [1, 0.3, 0.3]]}, "obstacles[0].center"),
        ({"velocity": [0.1, 0.0, 0.0]}, "obstacles[0].velocity"),
        ({"velocity": [0.1, float("nan")]}, "obstacles[0].velocity[1]"),
    ],
)
def test_bad_motion_keys_name_the_key(keys, where):
    with pytest.raises(InputError) as info:
        scene_from_dict(_with_obstacle(**keys))
    assert info.value.field == where


@pytest.mark.parametrize(
    ("path", "loop", "words"),
    [
        ([[0.5, 0.2, 0.3], [1, 0.3, 0.3]], False, "must be 0"),
        ([[0, 0.2, 0.3], [0, 0.3, 0.3]], False, "strictly increase"),
        ([[0, 0.2, 0.3], [1, 0.3, 0.3]], True, "must equal the first"),
    ],
)
def test_bad_paths_name_the_path(path, loop, words):
    d = read_toml(SCENES / "paper_test2.toml")
    ob = dict(d["obstacles"][0])
    ob.pop("center")
    d["obstacles"][0] = {**ob, "path": path, "loop": loop}
    with pytest.raises(InputError, match=words) as info:
        scene_from_dict(d)
    assert info.value.field == "obstacles[0].path"


def test_a_path_replaces_the_centre_and_a_loop_repeats():
    d = read_toml(SCENES / "paper_test2.toml")
    ob = dict(d["obstacles"][5])
    ob.pop("center")
    d["obstacles"][5] = {**ob, "path": [[0, 0.5, 1.5], [2, 0.9, 1.5], [4, 0.5, 1.5]],
                         "loop": True}
    scene = scene_from_dict(d)
    world = scene.problem.world
    np.testing.assert_allclose(world.obstacle_positions()[5], [0.5, 1.5])
    scene.motion.apply(1.0)
    np.testing.assert_allclose(world.obstacle_positions()[5], [0.7, 1.5])
    np.testing.assert_allclose(world.obstacle_velocities[5], [0.2, 0.0])
    scene.motion.apply(5.0)
    np.testing.assert_allclose(world.obstacle_positions()[5], [0.7, 1.5])
    assert scene.config["obstacles"][5]["loop"] is True


def test_a_half_space_cannot_move():
    d = read_toml(SCENES / "iiwa_pose.toml")
    i = next(k for k, o in enumerate(d["obstacles"]) if o.get("type") == "halfspace")
    d["obstacles"][i] = {**d["obstacles"][i], "velocity": [0.0, 0.0, 0.1]}
    with pytest.raises(InputError, match="half-space cannot move"):
        scene_from_dict(d)


@pytest.mark.parametrize(
    ("control", "where"),
    [({"rate": 0}, "control.rate"), ({"duration": -1.0}, "control.duration"),
     ({"hold": "yes"}, "control.hold"), ({"max_joint_velocity": [1.0, 2.0]},
                                          "control.max_joint_velocity"),
     ({"speed": 1.0}, "control.speed")],
)
def test_bad_control_keys_exit_2_with_one_line(control, where, tmp_path, capsys):
    # JSON spells these values as TOML does.
    lines = [f"{k} = {json.dumps(v)}" for k, v in control.items()]
    text = (SCENES / "paper_test2.toml").read_text() + "\n[control]\n" + "\n".join(lines) + "\n"
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["simulate", str(path), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and where in err[0], err


def test_control_defaults():
    scene = load_scene(SCENES / "paper_test2.toml")
    assert (scene.control.rate, scene.control.duration, scene.control.hold) == (1000.0, 10.0,
                                                                                 False)
    assert scene.motion is None
