"""``plan --out`` as a robot would read it: the CSV, the ROS JSON, and the flags.

Each check reads the files the command wrote: finite differences from the CSV's own
``t`` and ``q`` columns, the distance of its positions to the iterates that ``--timing
none`` writes for the same run, and the continuous check on each of its segments.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from newtonapf.cli import main
from newtonapf.scene import load_scene
from newtonapf.solver import solve
from newtonapf.summary import write_trajectory_csv
from newtonapf.trajectory import PATH_TOLERANCE, resolve_limits
from newtonapf.trajectory.formats import duration_msg
from newtonapf.viewer.replay import read_trajectory
from test_cli import assert_one_line_error
from test_trajectory import (
    SCENES,
    assert_every_segment_safe,
    assert_time_optimal,
    assert_within_limits,
)
from test_trajectory_path import polyline_distance


def scene_file(tmp_path: Path, name: str, control: str = "") -> Path:
    """A shipped scene, with a ``[control]`` table appended."""
    path = tmp_path / f"{name}.toml"
    path.write_text((SCENES / f"{name}.toml").read_text() + "\n[control]\n" + control)
    return path


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def plan_both(tmp_path: Path, scene: Path) -> tuple[list[str], np.ndarray, np.ndarray]:
    """``plan --out`` timed and ``--timing none`` on one scene: header, rows, iterates."""
    timed, bare = tmp_path / "timed.csv", tmp_path / "bare.csv"
    assert main(["plan", str(scene), "--out", str(timed), "--quiet"]) == 0
    assert main(["plan", str(scene), "--out", str(bare), "--timing", "none", "--quiet"]) == 0
    head, rows = read_csv(timed)
    _, iterates = read_csv(bare)
    return head, rows, iterates[:, 1:]


@pytest.mark.parametrize(("name", "control", "nq"), [
    ("paper_test2", "", 15),                                                   # 1 kHz
    ("paper_test2", "rate = 250\nmax_joint_velocity = 0.4\nmax_joint_acceleration = 3\n", 15),
    ("panda_shelf", "rate = 100\n", 7),
], ids=["planar", "planar-scene-limits", "panda"])
def test_the_timed_csv_keeps_the_limits_the_path_and_the_clearance(
    tmp_path: Path, name: str, control: str, nq: int
) -> None:
    path = scene_file(tmp_path, name, control)
    head, rows, iterates = plan_both(tmp_path, path)
    assert head == ["t", *(f"{p}{i + 1}" for p in ("q", "qd", "qdd") for i in range(nq))]
    t, q, qd, qdd = rows[:, 0], rows[:, 1:1 + nq], rows[:, 1 + nq:1 + 2 * nq], rows[:, 1 + 2 * nq:]
    scene = load_scene(path)
    c = scene.control
    limits = resolve_limits(scene.problem.robot, c.max_joint_velocity, c.max_joint_acceleration)
    # Sampled at the scene's control rate, from rest to rest.
    np.testing.assert_allclose(np.diff(t), 1.0 / c.rate, rtol=1e-9)
    assert t[0] == 0.0 and np.all(qd[0] == 0) and np.all(qd[-1] == 0)
    assert_within_limits(t, q, qd, qdd, limits)
    assert_time_optimal(qd, qdd, limits)
    # Along the verified path: the iterates of the same run, start and end exactly.
    assert polyline_distance(q, iterates).max() <= PATH_TOLERANCE + 1e-12
    np.testing.assert_array_equal(q[0], iterates[0])
    np.testing.assert_array_equal(q[-1], iterates[-1])
    assert_every_segment_safe(scene.problem, q)


def test_timing_none_writes_the_iterates_as_before(tmp_path: Path) -> None:
    scene = load_scene(SCENES / "paper_test2.toml")
    expected = tmp_path / "expected.csv"
    write_trajectory_csv(expected, solve(scene.problem, scene.q0, scene.settings))
    out = tmp_path / "out.csv"
    assert main(["plan", str(SCENES / "paper_test2.toml"), "--out", str(out), "--timing", "none",
                 "--quiet"]) == 0
    assert out.read_bytes() == expected.read_bytes()
    assert out.read_text().splitlines()[0] == "iteration," + ",".join(
        f"q{i + 1}" for i in range(15))


def test_joint_trajectory_json_has_ros_fields_and_the_csv_samples(tmp_path: Path) -> None:
    path = scene_file(tmp_path, "panda_shelf", "rate = 100\n")
    out, csv_out = tmp_path / "traj.json", tmp_path / "traj.csv"
    assert main(["plan", str(path), "--out", str(out), "--format", "joint_trajectory",
                 "--quiet"]) == 0
    assert main(["plan", str(path), "--out", str(csv_out), "--format", "csv", "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert set(doc) == {"header", "joint_names", "points"}
    assert doc["joint_names"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert doc["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    _, rows = read_csv(csv_out)
    assert len(doc["points"]) == rows.shape[0]
    for point, row in zip(doc["points"], rows, strict=True):
        assert set(point) == {"positions", "velocities", "accelerations", "effort",
                              "time_from_start"}
        assert point["positions"] == row[1:8].tolist()
        assert point["velocities"] == row[8:15].tolist()
        assert point["accelerations"] == row[15:22].tolist()
        assert point["effort"] == []
        stamp = point["time_from_start"]
        assert set(stamp) == {"sec", "nanosec"}
        assert isinstance(stamp["sec"], int) and isinstance(stamp["nanosec"], int)
        assert 0 <= stamp["nanosec"] < 10**9
        assert stamp["sec"] + stamp["nanosec"] * 1e-9 == pytest.approx(row[0], abs=1e-9)
    assert doc["points"][-1]["time_from_start"]["sec"] >= 1  # seconds do carry


@pytest.mark.parametrize(("t", "sec", "nanosec"), [
    (0.0, 0, 0), (0.001, 0, 1_000_000), (1.25, 1, 250_000_000), (2.9999999999, 3, 0),
    (12.000000001, 12, 1),
])
def test_time_from_start_splits_into_whole_seconds_and_nanoseconds(t, sec, nanosec) -> None:
    assert duration_msg(t) == {"sec": sec, "nanosec": nanosec}


@pytest.mark.parametrize(("args", "texts"), [
    (["--timing", "fast", "--out", "x.csv"], ["--timing", "invalid choice", "toppra", "none"]),
    (["--format", "yaml", "--out", "x.csv"], ["--format", "csv", "joint_trajectory"]),
    (["--timing", "none"], ["--timing none", "needs --out"]),
    (["--format", "joint_trajectory"], ["--format joint_trajectory", "needs --out"]),
    (["--timing", "none", "--format", "joint_trajectory", "--out", "x.json"],
     ["--format joint_trajectory", "--timing none"]),
    (["--path-tolerance", "0.01"], ["--path-tolerance 0.01", "needs --out"]),
    (["--path-tolerance", "0", "--out", "x.csv"], ["--path-tolerance", "> 0", "got 0.0"]),
    (["--path-tolerance", "nan", "--out", "x.csv"], ["--path-tolerance", "> 0", "got nan"]),
    (["--path-tolerance", "wide", "--out", "x.csv"], ["--path-tolerance", "invalid float"]),
    (["--path-tolerance", "0.01", "--timing", "none", "--out", "x.csv"],
     ["--path-tolerance", "--timing none"]),
], ids=["timing", "format", "timing-without-out", "format-without-out", "json-untimed",
        "tolerance-without-out", "tolerance-zero", "tolerance-nan", "tolerance-word",
        "tolerance-untimed"])
def test_bad_trajectory_flags_are_one_line_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    args: list[str], texts: list[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["plan", str(SCENES / "paper_test2.toml"), *args]) == 2
    assert_one_line_error(capsys.readouterr().err, *texts)
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "x.json").exists()


def test_the_viewer_replays_a_timed_plan_in_its_own_time(tmp_path: Path) -> None:
    path = scene_file(tmp_path, "paper_test2", "rate = 100\n")
    out = tmp_path / "timed.csv"
    assert main(["plan", str(path), "--out", str(out), "--quiet"]) == 0
    _, rows = read_csv(out)
    replay = read_trajectory(out, 15)
    np.testing.assert_array_equal(replay.q, rows[:, 1:16])
    np.testing.assert_array_equal(replay.t, rows[:, 0])
    np.testing.assert_array_equal(replay.times(30.0), rows[:, 0])


def test_a_wider_path_tolerance_rounds_wider_and_is_faster(tmp_path: Path) -> None:
    path = scene_file(tmp_path, "paper_test2", "rate = 100\n")
    outs = {}
    for tol in ("0.001", "0.02"):
        outs[tol] = tmp_path / f"{tol}.csv"
        assert main(["plan", str(path), "--out", str(outs[tol]), "--path-tolerance", tol,
                     "--quiet"]) == 0
    bare = tmp_path / "bare.csv"
    assert main(["plan", str(path), "--out", str(bare), "--timing", "none", "--quiet"]) == 0
    iterates = read_csv(bare)[1][:, 1:]
    near, wide = (read_csv(outs[t])[1] for t in ("0.001", "0.02"))
    assert polyline_distance(near[:, 1:16], iterates).max() <= 0.001 + 1e-12
    d = polyline_distance(wide[:, 1:16], iterates).max()
    assert 0.001 < d <= 0.02 + 1e-12
    assert wide[-1, 0] < near[-1, 0]
