"""The ``newtonapf`` command and the run summary it writes."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import newtonapf
from newtonapf.cli import main
from newtonapf.scene import load_scene, scene_from_dict
from newtonapf.solver import solve
from newtonapf.summary import sign_flips, summarize, write_trajectory_csv
from test_scene import BAD_CASES, ROOT, TEST2, Bad, base_scene

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

REQUIRED_KEYS = {
    "converged", "reason", "iterations", "final_error", "min_clearance",
    "min_clearance_last_link", "seconds_per_iteration", "joint_limit_margin", "safety_cuts",
    "goal_iteration", "settle_iterations", "joint1_sign_flips", "parameters",
}
PARAMETER_KEYS = {
    "method", "step", "alpha", "k_att", "k_rep", "rho0", "rho1", "repulsion", "damping",
}


def toml_value(v: Any) -> str:
    """A value as TOML; tables inline."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"


def write_scene(path: Path, d: dict[str, Any]) -> Path:
    path.write_text("".join(f"{k} = {toml_value(v)}\n" for k, v in d.items()))
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """The real command in a fresh interpreter."""
    return subprocess.run(
        [sys.executable, "-m", "newtonapf.cli", *args], capture_output=True, text=True,
        timeout=60, cwd=ROOT,
    )


def assert_one_line_error(err: str, *texts: str) -> None:
    assert "Traceback" not in err
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1, err
    assert lines[0].startswith("newtonapf: error: "), err
    for t in texts:
        assert t in lines[0], err


def test_toml_writer_round_trips() -> None:
    d = base_scene()
    assert tomllib.loads("".join(f"{k} = {toml_value(v)}\n" for k, v in d.items())) == d


# --------------------------------------------------------------------------------------
# Bad input: exit code 2, one line naming the key, no traceback.
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", BAD_CASES, ids=lambda c: c.id)
def test_bad_scene_exits_2_with_one_line(
    case: Bad, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_scene(tmp_path / "bad.toml", case.apply(base_scene()))
    out_csv = tmp_path / "traj.csv"
    assert main(["plan", str(path), "--out", str(out_csv)]) == 2
    captured = capsys.readouterr()
    assert_one_line_error(captured.err, f"newtonapf: error: {case.key}: ", *case.says)
    assert captured.out == ""
    assert not out_csv.exists()  # nothing was solved


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ('[robot]\ntype = "planar"\nlinks = = 3\n', ("invalid TOML", "line 3")),
        ("[robot\n", ("invalid TOML", "line 1")),
        ('name = "a"\nname = "b"\n', ("invalid TOML",)),
    ],
    ids=["double-equals", "open-bracket", "duplicate-key"],
)
def test_toml_syntax_error(text: str, says: tuple[str, ...], tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(text)
    proc = run_cli("plan", str(path))
    assert proc.returncode == 2
    assert_one_line_error(proc.stderr, str(path), *says)


def test_missing_file(tmp_path: Path) -> None:
    proc = run_cli("plan", str(tmp_path / "absent.toml"))
    assert proc.returncode == 2
    assert_one_line_error(proc.stderr, "absent.toml", "no such scene file")


def test_start_in_collision_through_the_real_command(tmp_path: Path) -> None:
    case = next(c for c in BAD_CASES if c.id == "start-in-collision")
    path = write_scene(tmp_path / "hit.toml", case.apply(base_scene()))
    proc = run_cli("plan", str(path))
    assert proc.returncode == 2
    assert_one_line_error(proc.stderr, "robot.q0", "collision")


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["plan", str(TEST2), "--method", "bfgs"], ("--method", "newton")),
        (["plan", str(TEST2), "--step", "huge"], ("--step", "safeguarded")),
        (["plan", str(TEST2), "--max-iterations", "ten"], ("--max-iterations",)),
        (["plan", str(TEST2), "--max-iterations", "0"], ("solver.max_iterations", ">= 1")),
        (["plan", "--method", "gd"], ("scene",)),
        (["plan"], ("scene",)),
        (["fly"], ("fly", "plan", "reproduce")),
        ([], ("COMMAND",)),
    ],
    ids=["method", "step", "iterations-type", "iterations-range", "no-scene-2", "no-scene",
         "command",
         "nothing"],
)
def test_bad_arguments_exit_2(args, says, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(args) == 2
    assert_one_line_error(capsys.readouterr().err, *says)


def test_unwritable_output_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "no" / "such" / "dir" / "s.json"
    assert main(["plan", str(TEST2), "--json", str(target)]) == 2
    assert_one_line_error(capsys.readouterr().err, str(target))


def test_internal_errors_keep_their_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr("newtonapf.cli.solve", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["plan", str(TEST2)])


# --------------------------------------------------------------------------------------
# plan.
# --------------------------------------------------------------------------------------


def test_plan_paper_test2_with_defaults(tmp_path: Path) -> None:
    traj, summ = tmp_path / "traj.csv", tmp_path / "summary.json"
    proc = run_cli("plan", "scenes/paper_test2.toml", "--out", str(traj), "--json", str(summ),
                   "--timing", "none")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert "converged (goal)" in proc.stdout
    for word in ("final error", "min clearance", "time/iteration"):
        assert word in proc.stdout

    doc = json.loads(summ.read_text(), parse_constant=lambda c: pytest.fail(f"JSON has {c}"))
    assert REQUIRED_KEYS <= doc.keys()
    assert PARAMETER_KEYS <= doc["parameters"].keys()
    assert doc["converged"] is True and doc["reason"] == "goal"
    assert doc["min_clearance"] > 0 and doc["min_clearance_last_link"] > 0
    assert doc["final_error"] < 0.02
    assert doc["joint_limit_margin"] is None  # the paper's arm has no limits
    assert doc["parameters"]["method"] == "newton"
    assert doc["parameters"]["rho0"] == 0.03 and doc["parameters"]["rho1"] == 0.13

    with traj.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["iteration"] + [f"q{i}" for i in range(1, 16)]
    assert len(rows) == doc["iterations"] + 2
    assert [int(r[0]) for r in rows[1:]] == list(range(doc["iterations"] + 1))
    start = [float(x) for x in rows[1][1:]]
    assert start == [math.pi / 2] + [0.0] * 14  # exactly, not approximately


def test_provably_unreachable_goal_exits_2_naming_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = base_scene()
    d["goal"]["position"] = [10.0, 0.0]  # the arm is 3 m long
    path = write_scene(tmp_path / "far.toml", d)
    out_csv = tmp_path / "t.csv"
    assert main(["plan", str(path), "--out", str(out_csv)]) == 2
    captured = capsys.readouterr()
    assert_one_line_error(captured.err, "newtonapf: error: goal.position: ", "out of reach",
                          "reach of 3 m")
    assert captured.out == "" and not out_csv.exists()


def test_goal_a_run_fails_to_reach_exits_1_with_the_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Reachable, but not in 5 iterations: exit 1 stays for goals a run fails to reach.
    path = write_scene(tmp_path / "short.toml", base_scene())
    summ = tmp_path / "s.json"
    assert main(["plan", str(path), "--max-iterations", "5", "--json", str(summ)]) == 1
    out = capsys.readouterr().out
    doc = json.loads(summ.read_text())
    assert doc["converged"] is False and doc["reason"] == "max_iterations"
    assert f"did not converge ({doc['reason']})" in out
    assert doc["final_error"] > 0.5


def test_overrides_gd_paper(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    traj, summ = tmp_path / "t.csv", tmp_path / "s.json"
    code = main([
        "plan", str(TEST2), "--method", "gd", "--step", "paper", "--max-iterations", "25",
        "--out", str(traj), "--timing", "none", "--json", str(summ),
    ])
    doc = json.loads(summ.read_text())
    assert code == (0 if doc["converged"] else 1)
    p = doc["parameters"]
    assert (p["method"], p["step"]) == ("gd", "paper")
    assert doc["iterations"] <= 25
    # Every paper step moves the joints by alpha [rad] (unless a safety cut halved it).
    q = np.loadtxt(traj, delimiter=",", skiprows=1)[:, 1:]
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    if doc["safety_cuts"] == 0:
        np.testing.assert_allclose(steps, p["alpha"], rtol=1e-9)
    assert doc["min_clearance"] > 0


def test_plot_calls_plot_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    fake = types.ModuleType("newtonapf.plotting")
    fake.plot_run = lambda scene, result, out: calls.append((scene, result, out))
    monkeypatch.setitem(sys.modules, "newtonapf.plotting", fake)
    assert main(["plan", str(TEST2), "--plot", str(tmp_path / "figs")]) == 0
    ((scene, result, out),) = calls
    assert scene.name == "Paper Test 2" and result.converged and out == tmp_path / "figs"


def test_plot_without_plotting_module_exits_2(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "newtonapf.plotting", None)  # import fails
    assert main(["plan", str(TEST2), "--plot", "figs"]) == 2
    captured = capsys.readouterr()
    assert_one_line_error(captured.err, "--plot", "newtonapf.plotting")
    assert captured.out == ""  # refused before solving


# --------------------------------------------------------------------------------------
# reproduce and --version.
# --------------------------------------------------------------------------------------


def test_reproduce_hands_over(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    calls = []

    def run(out_dir, quick, progress):
        calls.append((out_dir, quick))
        progress("test2:", "done")

    fake = types.ModuleType("newtonapf.reproduce")
    fake.run = run
    monkeypatch.setitem(sys.modules, "newtonapf.reproduce", fake)
    # Progress lines show when asked for: stderr is not a terminal here.
    assert main(["reproduce", "--quick", "--out", str(tmp_path), "--progress"]) == 0
    assert main(["reproduce"]) == 0
    assert calls == [(tmp_path, True), (Path("reproduction"), False)]
    assert "test2: done" in capsys.readouterr().err


def test_reproduce_without_run_exits_2(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "newtonapf.reproduce", types.ModuleType("empty"))
    assert main(["reproduce"]) == 2
    assert_one_line_error(capsys.readouterr().err, "newtonapf.reproduce.run")


def test_version() -> None:
    proc = run_cli("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"newtonapf {newtonapf.__version__}"


def test_python_dash_m_newtonapf() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "newtonapf", "--version"], capture_output=True, text=True,
        timeout=60,
    )
    assert proc.returncode == 0 and newtonapf.__version__ in proc.stdout


# --------------------------------------------------------------------------------------
# summary.
# --------------------------------------------------------------------------------------


def test_sign_flips_counts_reversals_of_the_increment_across_pauses() -> None:
    # Increments +1, +1, -1, 0, +1, -2: reversals at (+1, -1), (-1, [pause], +1) and
    # (+1, -2); a zero increment is no move, so the motion still reversed across it.
    assert sign_flips(np.array([0.0, 1.0, 2.0, 1.0, 1.0, 2.0, 0.0])) == 3
    assert sign_flips(np.array([0.0, 1.0, 2.0, 3.0])) == 0
    assert sign_flips(np.array([0.0])) == 0


def test_summary_maps_infinities_to_null(tmp_path: Path) -> None:
    # No obstacles, no self pairs, no limits: every clearance is infinite.
    scene = scene_from_dict({
        "robot": {"type": "planar", "links": 2, "link_length": 0.5},
        "goal": {"position": [0.5, 0.5], "tolerance": 0.001},
        "field": {"self_collision": {"enabled": False}},
    })
    result = solve(scene.problem, scene.q0, scene.settings)
    doc = summarize(result, scene.problem, scene.settings)
    assert doc["min_clearance"] is None
    assert doc["min_clearance_last_link"] is None
    assert doc["joint_limit_margin"] is None
    json.dumps(doc, allow_nan=False)
    assert doc["converged"] and doc["final_error"] < 0.001


def test_summary_values_agree_with_the_run(tmp_path: Path) -> None:
    scene = load_scene(TEST2).with_overrides(step="paper", max_iterations=40)
    result = solve(scene.problem, scene.q0, scene.settings)
    doc = summarize(result, scene.problem, scene.settings)
    # Clearance recomputed from the recorded configurations, independently of the run.
    cl = min(scene.problem.evaluate(q).clearance.minimum for q in result.q)
    assert doc["min_clearance"] == pytest.approx(cl, rel=1e-12)
    last = min(float(scene.problem.evaluate(q).clearance.pairs[-1].min()) for q in result.q)
    assert doc["min_clearance_last_link"] == pytest.approx(last, rel=1e-12)
    assert doc["iterations"] == result.iterations == len(result.q) - 1
    assert doc["parameters"]["step"] == "paper"
    assert doc["parameters"]["damping"]["shift"] > 1

    path = tmp_path / "t.csv"
    write_trajectory_csv(path, result)
    back = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(back[:, 0], np.arange(len(result.q)))
    np.testing.assert_array_equal(back[:, 1:], result.q)  # repr round-trips exactly
