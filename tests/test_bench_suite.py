"""Suite files: keys, run ids, grids, overrides, seeded draws; bad input on the CLI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from newtonapf.bench.draw import draw_scene, scene_rng
from newtonapf.bench.overrides import apply_overrides, split_run_keys
from newtonapf.bench.suite import RunId, SuiteError, load_suite, suite_from_dict
from newtonapf.bench.sweep import run_suite
from newtonapf.bench.task import RunSpec, run
from newtonapf.cli import main
from newtonapf.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
SUITES = sorted((ROOT / "suites").glob("*.toml"))

BASE = {
    "name": "t", "family": "planar_random", "seed": 3, "count": 4, "timeout": 30.0,
    "family_params": {"links": [4, 6], "obstacles": [2, 4], "reach": 2.0},
    "variants": [{"label": "newton", "solver.max_iterations": 100}],
}


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "suite.toml"
    p.write_text(text)
    return p


TOML = """
name = "t"
family = "planar_random"
seed = 3
count = 4
timeout = 30.0
[family_params]
links = [4, 6]
obstacles = [2, 4]
reach = 2.0
"""


@pytest.mark.parametrize("suite", SUITES, ids=[p.stem for p in SUITES])
def test_every_shipped_suite_loads(suite: Path) -> None:
    s = load_suite(suite)
    assert s.name == suite.stem
    assert len(s.variants) >= 1


def test_run_ids_are_scene_variant_grid_in_order() -> None:
    s = suite_from_dict({**BASE, "variants": [{"solver.method": "newton"},
                                              {"solver.method": "gd"}],
                         "grid": {"field.rho1": [0.1, 0.2, 0.3], "field.k_att": [1.0, 2.0]}})
    runs = list(s.runs(limit=2))
    assert len(runs) == 2 * 2 * 6
    assert runs[0] == RunId(0, 0, 0) and runs[-1] == RunId(1, 1, 5)
    assert str(RunId(12, 1, 3)) == "s000012-v1-g3"
    # The grid is the Cartesian product, last key fastest.
    points = s.grid_points()
    assert points[1] == {"field.rho1": 0.1, "field.k_att": 2.0}
    assert points[2] == {"field.rho1": 0.2, "field.k_att": 1.0}
    assert s.overrides(RunId(0, 1, 5)) == {"solver.method": "gd", "field.rho1": 0.3,
                                           "field.k_att": 2.0}
    assert [v.label for v in s.variants] == ["method=newton", "method=gd"]
    assert len(list(s.runs(limit=100))) == 4 * 2 * 6  # the limit stops at count


def test_overrides_set_nested_keys_and_array_entries() -> None:
    scene = {"robot": {"links": 3}, "obstacles": [{"radius": 0.1}, {"radius": 0.2}]}
    out = apply_overrides(scene, {"solver.method": "gd", "obstacles.1.radius": 0.5,
                                  "robot.links": 4})
    assert out == {"robot": {"links": 4}, "solver": {"method": "gd"},
                   "obstacles": [{"radius": 0.1}, {"radius": 0.5}]}
    assert scene["obstacles"][1]["radius"] == 0.2  # the input is untouched
    with pytest.raises(InputError, match="obstacles.2.radius"):
        apply_overrides(scene, {"obstacles.2.radius": 1.0})
    with pytest.raises(InputError, match="robot.links.x"):
        apply_overrides(scene, {"robot.links.x": 1})
    assert split_run_keys({"bench.mode": "plan", "solver.alpha": 0.1}) == (
        {"solver.alpha": 0.1}, {"mode": "plan"})


def test_a_scene_is_the_same_from_the_same_seed_in_another_process() -> None:
    s = suite_from_dict(BASE)
    here = [draw_scene(s.family, s.params, s.seed, i).scene for i in range(3)]
    code = (
        "import json\n"
        "from newtonapf.bench.suite import suite_from_dict\n"
        "from newtonapf.bench.draw import draw_scene\n"
        f"s = suite_from_dict({BASE!r})\n"
        "print(json.dumps([draw_scene(s.family, s.params, s.seed, i).scene for i in range(3)]))\n"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env, timeout=120).stdout
    assert json.loads(out) == json.loads(json.dumps(here))
    assert here[0] != here[1]
    other = suite_from_dict({**BASE, "seed": 4})
    assert draw_scene(other.family, other.params, other.seed, 0).scene != here[0]


def _sometimes_in_collision(rng, params):
    """planar_random's draw, but half the draws put an obstacle on the upright arm."""
    from newtonapf.bench.families import get_family

    d = get_family("planar_random").draw(rng, params)
    if rng.random() < 0.5:
        d.scene["obstacles"][0] = {"type": "circle", "center": [0.0, 0.5], "radius": 0.05}
    return d


def test_a_refused_draw_is_redrawn_with_the_next_attempt() -> None:
    from dataclasses import replace

    from newtonapf.scene.build import scene_from_dict

    s = suite_from_dict(BASE)
    family = replace(s.family, draw=_sometimes_in_collision)
    drawn = [draw_scene(family, s.params, s.seed, i) for i in range(8)]
    redrawn = [d for d in drawn if d.redraws]
    assert redrawn and len(redrawn) < len(drawn)
    for d in redrawn:
        assert len(d.refusals) == d.redraws
        assert all("robot.q0" in r for r in d.refusals)
        # The accepted draw is attempt `redraws`; every earlier attempt is refused.
        assert d.scene == family.draw(scene_rng(s.seed, d.index, d.redraws), s.params).scene
        for attempt in range(d.redraws):
            with pytest.raises(InputError):
                scene_from_dict(family.draw(scene_rng(s.seed, d.index, attempt), s.params).scene)
    # Deterministic: drawing again gives the same redraw counts and scenes.
    again = [draw_scene(family, s.params, s.seed, i) for i in range(8)]
    assert [(d.redraws, d.scene) for d in again] == [(d.redraws, d.scene) for d in drawn]


def test_a_run_that_the_loader_refuses_is_a_refused_row() -> None:
    s = suite_from_dict(BASE)
    scene = draw_scene(s.family, s.params, s.seed, 0).scene
    row = run(RunSpec("x", scene, {"field.rho0": 5.0, "field.rho1": 6.0}, "plan", 30.0))
    assert row["status"] == "refused" and row["success"] is False
    assert "robot.q0" in row["error"] or "goal" in row["error"]


def test_a_run_past_its_time_limit_is_a_timeout_row() -> None:
    s = suite_from_dict(BASE)
    scene = draw_scene(s.family, s.params, s.seed, 0).scene
    # The fixed step never settles or stalls: without the limit the run would go on for
    # minutes (under the safeguarded step it stagnates after about 0.5 s, as long as the
    # limit, and the test depended on the machine's speed).
    over = {"solver.method": "gd", "solver.step": "paper", "solver.max_iterations": 10**7,
            "solver.stall_window": 10**7}
    t0 = time.perf_counter()
    row = run(RunSpec("x", scene, over, "plan", 0.5))
    assert row["status"] == "timeout" and row["reason"] == "timeout"
    assert time.perf_counter() - t0 < 30  # it stopped, far short of 10^7 iterations


def test_a_numerical_error_is_a_nan_row() -> None:
    from newtonapf.bench.task import classify

    ok = {"status": "ok", "success": True, "final_error": 0.01}
    assert classify(dict(ok), "goal")["status"] == "ok"
    assert classify(dict(ok), "numerical_error")["status"] == "nan"
    bad = classify({**ok, "min_clearance": float("nan")}, "goal")
    assert bad["status"] == "nan" and bad["success"] is False


BAD = [
    ('seeds = 1\n', "seeds: unknown 'seeds'; valid choices: count, family"),
    ('family = "planar"',
     "family: unknown 'planar'; valid choices: dynamic, dynamic_fast, hyper_redundant"),
    ('count = 0', "count: must be an integer >= 1, got 0"),
    ('timeout = -1.0', "timeout: must be > 0 [s], got -1"),
    ('seed = "x"', "seed: must be an integer, got string 'x'"),
    ('[family_params]\nlinkz = 3', "family_params.linkz: unknown 'linkz'"),
    ('[[variants]]\n"solver.methd" = "gd"', 'variants[0]."solver.methd": unknown \'methd\''),
    ('[[variants]]\n"solver.method" = "foo"', 'variants[0]."solver.method": unknown \'foo\''),
    ('[[variants]]\n"solvr.method" = "gd"', 'variants[0]."solvr.method": unknown \'solvr\''),
    ('[[variants]]\n"bench.mode" = "fly"', 'variants[0]."bench.mode": must be one of plan, '),
    ('[grid]\n"field.rho1" = [0.2, 0.01]', 'grid."field.rho1"[1]: '),
    ('[grid]\n"field.rho1" = []', 'grid."field.rho1": must be a non-empty array'),
]


@pytest.mark.parametrize(("change", "message"), BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_a_bad_suite_key_is_one_line_and_exit_2(tmp_path: Path, change: str, message: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    if change.startswith("[family_params]"):  # the base file ends in that table
        text = TOML + change.split("\n", 1)[1] + "\n"
    elif change.startswith("["):
        text = TOML + change + "\n"
    else:  # a top-level key goes first, replacing the base's
        key = change.split("=")[0].strip()
        text = change + "\n" + "\n".join(
            ln for ln in TOML.splitlines() if not ln.startswith(f"{key} ")) + "\n"
    path = _write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["bench", str(path), "--workers", "1", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"newtonapf: error: {path}: ")
    assert message in err[0], err[0]
    assert not (out / "runs.jsonl").exists()  # nothing ran


@pytest.mark.parametrize(("args", "message"), [
    (["--workers", "0"], "--workers: must be an integer >= 1, got 0"),
    (["--limit", "0"], "--limit: must be an integer >= 1, got 0"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers: not with --scheduler"),
])
def test_bad_bench_flags(tmp_path: Path, args: list[str], message: str,
                         capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, TOML)
    assert main(["bench", str(path), *args]) == 2
    assert message in capsys.readouterr().err


def test_a_missing_suite_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", str(tmp_path / "nope.toml"), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "no such suite file" in err and "Traceback" not in err


def test_suite_errors_are_typed() -> None:
    with pytest.raises(SuiteError, match="count"):
        suite_from_dict({**BASE, "count": -1})


def test_bench_on_a_local_cluster_from_the_command_line(tmp_path: Path) -> None:
    """The command itself: a 2-worker LocalCluster on loopback, its dashboard, its files."""
    path = _write(tmp_path, TOML + '\n[[variants]]\nlabel = "newton"\n'
                                   '"solver.max_iterations" = 100\n'
                                   '[[variants]]\nlabel = "gd"\n"solver.method" = "gd"\n'
                                   '"solver.max_iterations" = 100\n')
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "newtonapf", "bench", str(path), "--workers", "2", "--limit", "3",
         "--out", str(out), "--progress"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "a local cluster of 2 workers; dashboard: http://127.0.0.1:" in proc.stderr
    assert "t: 6 runs (6 run now)" in proc.stdout
    from newtonapf.bench.report import is_success
    from newtonapf.bench.table import read_parquet

    rows = read_parquet(out / "runs.parquet")
    # Every run counted once, honestly: a run that stopped short of the goal is missed.
    reached = sum(1 for r in rows if is_success(r))
    failed = sum(1 for r in rows if r["status"] != "ok")
    missed = len(rows) - reached - failed
    assert f"runs 6/6 (reached {reached}, missed {missed}, failed {failed})" in proc.stderr
    assert f"{reached} reached the goal, {missed} missed it, {failed} failed" in proc.stdout
    assert [r["id"] for r in rows] == [f"s{s:06d}-v{v}-g0" for s in range(3) for v in range(2)]
    assert {r["family"] for r in rows} == {"planar_random"} and {r["seed"] for r in rows} == {3}
    assert json.loads(rows[1]["overrides"]) == {"solver.method": "gd",
                                               "solver.max_iterations": 100}
    assert "parameters.method" in rows[0] and rows[1]["parameters.method"] == "gd"
    summary = (out / "summary.md").read_text()
    assert "| newton |" in summary and "| gd |" in summary
    # Run again: everything is done, nothing runs, no cluster is started.
    again = subprocess.run(
        [sys.executable, "-m", "newtonapf", "bench", str(path), "--limit", "3", "--out", str(out)],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )
    assert again.returncode == 0, again.stderr
    assert "resuming" in again.stderr and "6 runs done, 0 to run" in again.stderr
    assert "dashboard" not in again.stderr


def test_an_interrupted_sweep_keeps_its_rows_and_resumes(tmp_path: Path) -> None:
    # Gradient descent under the paper's fixed step, on the NumPy reference path: each
    # run takes up to its 2000 iterations at about a millisecond each, so the interrupt
    # lands while runs remain. (On the compiled path, since the iteration was fused, the
    # runs took 0.1 s and a loaded machine delivered the signal after the last.)
    path = _write(tmp_path, TOML + '\n[[variants]]\n"solver.method" = "gd"\n'
                                   '"solver.step" = "paper"\n'
                                   '"solver.max_iterations" = 2000\n')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "newtonapf", "bench", str(path), "--workers", "1",
           "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path, env={**os.environ, "NEWTONAPF_KERNELS": "numpy"})
    journal = out / "runs.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (journal.exists() and journal.read_text()):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["newtonapf: interrupted (SIGINT)"]
    kept = len(journal.read_text().splitlines())
    assert 1 <= kept < 4
    res = run_suite(load_suite(path), out, workers=1, report=False)
    assert res.ran == 4 - kept and len(res.rows) == 4


def test_without_the_bench_extra_the_command_says_what_to_install(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # as if it were not installed
    assert main(["bench", str(_write(tmp_path, TOML)), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["newtonapf: error: bench needs pyarrow: pip install 'newtonapf[bench]'"]


def test_an_unreachable_scheduler_is_one_line(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    import socket

    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    args = ["bench", str(_write(tmp_path, TOML)), "--scheduler", f"tcp://127.0.0.1:{port}",
            "--out", str(tmp_path / "out")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        f"newtonapf: error: --scheduler: cannot reach tcp://127.0.0.1:{port}"), err
