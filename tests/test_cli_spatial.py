"""``newtonapf plan`` on spatial scenes: outputs, and bad input in one line with exit code 2."""

from __future__ import annotations

import copy
import csv
import json
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("coal")

from newtonapf.cli import main  # noqa: E402
from newtonapf.robots import HOME, load_robot  # noqa: E402
from newtonapf.scene import read_toml  # noqa: E402
from test_cli import REQUIRED_KEYS, assert_one_line_error, run_cli, write_scene  # noqa: E402
from test_scene import ROOT, SCENES  # noqa: E402


def load_json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"JSON has {c}"))


def test_plan_pose_scene_writes_csv_and_json(tmp_path: Path) -> None:
    traj, summ = tmp_path / "traj.csv", tmp_path / "summary.json"
    proc = run_cli("plan", "scenes/iiwa_pose.toml", "--out", str(traj), "--json", str(summ),
                   "--timing", "none")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "converged (goal)" in proc.stdout
    for word in ("final error", "orientation", "min clearance", "joint margin"):
        assert word in proc.stdout

    doc = load_json(summ)
    assert REQUIRED_KEYS | {"final_orientation_error"} <= doc.keys()
    assert doc["converged"] is True and doc["reason"] == "goal"
    assert doc["min_clearance"] > 0 and doc["joint_limit_margin"] > 0
    assert doc["final_error"] < 0.01 and doc["final_orientation_error"] < 0.02
    p = doc["parameters"]
    assert (p["method"], p["step"]) == ("newton", "safeguarded")
    assert p["orientation_tolerance"] == 0.02 and p["k_ori"] == pytest.approx(0.25)

    with traj.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["iteration", "q1", "q2", "q3", "q4", "q5", "q6", "q7"]
    assert len(rows) == doc["iterations"] + 2
    assert [float(x) for x in rows[1][1:]] == list(HOME["iiwa14"])
    q = np.array([[float(x) for x in r[1:]] for r in rows[1:]])
    robot = load_robot("iiwa14")
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
    margin = np.minimum(q - robot.lower, robot.upper - q).min()
    assert doc["joint_limit_margin"] == pytest.approx(margin, rel=1e-12)

    # The last row, through pinocchio directly: the flange is at the goal pose.
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q[-1])
    pose = pin.updateFramePlacement(model, data, model.getFrameId("iiwa_link_ee"))
    goal = read_toml(SCENES / "iiwa_pose.toml")["goal"]
    assert np.linalg.norm(pose.translation - goal["position"]) == pytest.approx(
        doc["final_error"], abs=1e-9)
    w, x, y, z = np.array(goal["orientation"]) / np.linalg.norm(goal["orientation"])
    R_goal = pin.Quaternion(w, x, y, z).toRotationMatrix()
    angle = np.linalg.norm(pin.log3(pose.rotation @ R_goal.T))
    assert angle == pytest.approx(doc["final_orientation_error"], abs=1e-9)


def test_plan_chain50_through_the_command(tmp_path: Path) -> None:
    summ = tmp_path / "summary.json"
    proc = run_cli("plan", "scenes/chain50_spheres.toml", "--json", str(summ))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = load_json(summ)
    assert doc["converged"] is True and doc["reason"] == "goal"
    assert doc["final_error"] < 0.01
    assert 0 < doc["min_clearance"] < 0.1  # it came within rho1 of a sphere
    assert 0 < doc["joint_limit_margin"] <= 2.0
    assert doc["final_orientation_error"] is None


def test_plot_writes_the_figures(tmp_path: Path) -> None:
    pytest.importorskip("newtonapf.plotting")
    out = tmp_path / "figs"
    assert main(["plan", str(SCENES / "iiwa_spheres.toml"), "--plot", str(out)]) == 0
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs, "no figure written"
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_planar_scene_needs_no_pinocchio_and_urdf_says_so_in_one_line() -> None:
    code = (
        "import sys\n"
        "sys.modules['pinocchio'] = None\n"  # makes 'import pinocchio' fail
        "sys.modules['coal'] = None\n"
        "from newtonapf.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", code, *args], capture_output=True,
                              text=True, timeout=60, cwd=ROOT)

    planar = run("plan", "scenes/paper_test2.toml")
    assert planar.returncode == 0, planar.stderr
    for scene, kind in (("iiwa_spheres", "urdf"), ("chain20_spheres", "chain")):
        proc = run("plan", f"scenes/{scene}.toml")
        assert proc.returncode == 2
        assert_one_line_error(proc.stderr, "robot.type", f"'{kind}'", "pinocchio",
                              "pip install")


# --------------------------------------------------------------------------------------
# Bad input.
# --------------------------------------------------------------------------------------

BAD_URDF = '<robot name="x"><link name="a"/><joint name="j" type="revolute">\n'


@dataclass(frozen=True)
class Bad:
    """An edit of the iiwa_spheres scene, the key its error names and text it must hold."""

    id: str
    edit: Callable[[dict[str, Any], Path], None]
    key: str
    says: tuple[str, ...] = ()


def _set(section: str, key: str, value: Any) -> Callable[[dict[str, Any], Path], None]:
    def edit(d: dict[str, Any], tmp: Path) -> None:
        d[section][key] = value

    return edit


def _obstacle(i: int | None, **items: Any) -> Callable[[dict[str, Any], Path], None]:
    def edit(d: dict[str, Any], tmp: Path) -> None:
        if i is None:
            d["obstacles"].append(items)
        else:
            d["obstacles"][i].update(items)

    return edit


def _malformed_urdf(d: dict[str, Any], tmp: Path) -> None:
    (tmp / "broken.urdf").write_text(BAD_URDF)
    robot = d["robot"]
    del robot["model"]
    robot.pop("allowed_collisions", None)
    robot["urdf"] = "broken.urdf"  # relative to the scene file's folder
    robot["q0"] = "middle"


LINKS = tuple(f"iiwa_link_{i}" for i in range(8))
CASES = [
    Bad("unknown-frame", _set("goal", "frame", "tool0"), "goal.frame",
        ("unknown 'tool0'", "valid choices", *LINKS, "iiwa_link_ee")),
    Bad("unknown-ee-frame", _set("robot", "ee_frame", "flange"), "robot.ee_frame",
        ("unknown 'flange'", "iiwa_link_ee")),
    Bad("unknown-model", _set("robot", "model", "ur5"), "robot.model",
        ("unknown 'ur5'", "valid choices", "iiwa14", "panda")),
    Bad("model-and-urdf", _set("robot", "urdf", "x.urdf"), "robot.model",
        ("exactly one of", "iiwa14")),
    Bad("malformed-urdf", _malformed_urdf, "robot.urdf", ("broken.urdf", "not a valid URDF")),
    Bad("zero-quaternion", _set("goal", "orientation", [0.0, 0.0, 0.0, 0.0]),
        "goal.orientation", ("zero norm", "(w, x, y, z)")),
    Bad("short-quaternion", _set("goal", "orientation", [1.0, 0.0, 0.0]),
        "goal.orientation", ("4 numbers",)),
    Bad("missing-mesh", _obstacle(None, type="mesh", file="meshes/part.stl"),
        "obstacles[6].file", ("mesh file not found", "part.stl")),
    Bad("unknown-obstacle-type", _obstacle(2, type="cone"), "obstacles[2].type",
        ("unknown 'cone'", "box", "capsule", "halfspace", "mesh", "sphere")),
    Bad("zero-box-size", _obstacle(None, type="box", center=[1, 1, 1], size=[0.1, 0.0, 0.1]),
        "obstacles[6].size[1]", ("> 0",)),
    Bad("negative-box-size", _obstacle(None, type="box", center=[1, 1, 1],
                                       size=[-0.1, 0.1, 0.1]), "obstacles[6].size[0]",
        ("> 0",)),
    Bad("negative-sphere-radius", _obstacle(1, radius=-0.01), "obstacles[1].radius",
        (">= 0",)),
    Bad("zero-normal", _obstacle(None, type="halfspace", normal=[0, 0, 0], offset=0.0),
        "obstacles[6].normal", ("non-zero",)),
    Bad("q0-length", _set("robot", "q0", [0.0] * 6), "robot.q0", ("7 numbers",)),
    Bad("q0-name", _set("robot", "q0", "candle"), "robot.q0", ('"home"', '"middle"', "7")),
    Bad("start-in-collision", _obstacle(0, center=[0.5, 0.0, 0.45]), "robot.q0",
        ("collision", "iiwa_link_", "obstacles[0]", "rho0")),
    Bad("start-outside-limits", _set("robot", "q0", [0.0, 2.2, 0.0, -1.0, 0.0, 0.5, 0.0]),
        "robot.q0", ("joint 2", "limits")),
    Bad("allowed-unknown-link", _set("robot", "allowed_collisions", [["iiwa_link_1", "arm"]]),
        "robot.allowed_collisions[0][1]", ("unknown 'arm'", "iiwa_link_1_0")),
    Bad("k-ori-without-orientation", _set("goal", "k_ori", 1.0), "goal.k_ori",
        ("goal.orientation",)),
    Bad("goal-2d", _set("goal", "position", [0.1, 0.2]), "goal.position", ("3 numbers",)),
    Bad("unknown-robot-key", _set("robot", "links", 7), "robot.links",
        ("unknown 'links'", "model", "urdf", "q0")),
    Bad("circle-in-3d", _obstacle(0, type="circle", center=[0.0, 0.0]), "obstacles[0].type",
        ("'circle' needs a planar robot",)),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_bad_spatial_scene_exits_2_with_one_line(
    case: Bad, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = copy.deepcopy(read_toml(SCENES / "iiwa_spheres.toml"))
    case.edit(d, tmp_path)
    path = write_scene(tmp_path / "bad.toml", d)
    out_csv = tmp_path / "traj.csv"
    assert main(["plan", str(path), "--out", str(out_csv)]) == 2
    captured = capsys.readouterr()
    assert_one_line_error(captured.err, f"newtonapf: error: {case.key}: ", *case.says)
    assert captured.out == ""
    assert not out_csv.exists()


def test_bad_chain_keys(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = read_toml(SCENES / "chain20_spheres.toml")
    for key, value, says in (
        ("link_radius", 0.05, "below link_length / 2"),
        ("links", 1, ">= 2"),
        ("base_orientation", [0, 0, 0, 0], "zero norm"),
        ("q0", [0.0] * 19, "20 numbers"),
        ("joint_limit", 0.0, "> 0"),
    ):
        d = copy.deepcopy(base)
        d["robot"][key] = value
        path = write_scene(tmp_path / "bad.toml", d)
        assert main(["plan", str(path)]) == 2
        assert_one_line_error(capsys.readouterr().err, f"robot.{key}: ", says)


def test_malformed_urdf_through_the_command(tmp_path: Path) -> None:
    # The real process: pinocchio's parser messages must not leak to stderr.
    (tmp_path / "broken.urdf").write_text(BAD_URDF)
    d = {"robot": {"type": "urdf", "urdf": "broken.urdf", "q0": "middle"},
         "goal": {"position": [0.5, 0.0, 0.5]}}
    path = write_scene(tmp_path / "s.toml", d)
    proc = run_cli("plan", str(path))
    assert proc.returncode == 2
    assert_one_line_error(proc.stderr, "robot.urdf: ", "not a valid URDF")


def test_start_in_self_collision(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Shoulder tilted back, elbow folded forward, wrist bent: the flange onto the base.
    d = copy.deepcopy(read_toml(SCENES / "iiwa_spheres.toml"))
    d["robot"]["q0"] = [0.0, -1.5, 0.0, 2.0, 0.0, -1.5, 0.0]
    path = write_scene(tmp_path / "s.toml", d)
    assert main(["plan", str(path)]) == 2
    assert_one_line_error(capsys.readouterr().err, "robot.q0: ", "self-collision",
                          "iiwa_link_0_0", "iiwa_link_7_0", "self_collision.rho0")


def test_scene_folder_resolves_mesh_files(tmp_path: Path) -> None:
    # The same relative name is found from the scene's folder, not the working directory.
    from test_scene_spatial import write_cube_stl

    (tmp_path / "meshes").mkdir()
    write_cube_stl(tmp_path / "meshes" / "part.stl")
    d = copy.deepcopy(read_toml(SCENES / "iiwa_spheres.toml"))
    d["obstacles"].append({"type": "mesh", "file": "meshes/part.stl",
                           "position": [-0.5, -0.5, 0.3], "orientation": [1.0, 0.0, 0.0, 0.0],
                           "scale": 0.5})
    path = write_scene(tmp_path / "s.toml", d)
    summ = tmp_path / "s.json"
    proc = run_cli("plan", str(path), "--json", str(summ))  # run from the repository root
    assert proc.returncode == 0, proc.stderr
    assert load_json(summ)["converged"] is True
