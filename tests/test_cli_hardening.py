"""The ``newtonapf`` command under stress: progress, interrupts, output paths, warnings.

Interrupts are tested with real signals sent to a real subprocess, on a scene long
enough that it is still solving when the signal arrives.
"""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import threading
import types
from pathlib import Path

import numpy as np
import pytest

import newtonapf.problem
from newtonapf.cli import EXIT_SIGINT, EXIT_SIGTERM, main
from newtonapf.progress import TerminalProgress, wants_progress
from newtonapf.scene import load_scene, scene_from_dict
from newtonapf.solver import compiled_step
from newtonapf.solver.run import ProgressReport
from test_cli import assert_one_line_error, write_scene
from test_scene import ROOT, TEST2

LONG_SCENE = {
    "name": "long chain",
    "robot": {"type": "planar", "links": 200, "link_length": 0.015, "q0": "upright"},
    "goal": {"position": [2.0, 1.0], "tolerance": 0.001},
    "field": {"self_collision": {"enabled": False}},
    # Gradient descent with a tiny fixed step: it moves the whole way, slowly, for
    # minutes, and never stagnates.
    "solver": {"method": "gd", "step": "paper", "alpha": 1e-6, "max_iterations": 10_000_000},
}


@pytest.fixture(autouse=True, scope="module")
def _compiled_kernels() -> None:
    """Compile (or load) the planar kernels before any test captures stderr.

    A cold cache announces its compilation there once, which these tests do not check.
    """
    load_scene(TEST2)
    scene_from_dict(LONG_SCENE)


def long_scene(tmp_path: Path) -> Path:
    return write_scene(tmp_path / "long.toml", LONG_SCENE)


def csv_rows(path: Path) -> list[list[str]]:
    with path.open() as fh:
        return list(csv.reader(fh))


# --------------------------------------------------------------------------------------
# Interrupts: a real signal to a real process.
# --------------------------------------------------------------------------------------


def _interrupt_once_solving(tmp_path: Path, sig: int) -> tuple[int, str, str, Path, Path]:
    """Start a long plan, wait for its first progress line, send ``sig``; its outcome."""
    traj, summ = tmp_path / "t.csv", tmp_path / "s.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "newtonapf.cli", "plan", str(long_scene(tmp_path)),
         "--progress", "--out", str(traj), "--timing", "none", "--json", str(summ)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
    )
    err_lines: list[str] = []
    solving = threading.Event()

    def read_stderr() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            err_lines.append(line)
            if line.startswith("long chain: iteration "):  # a progress line
                solving.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    try:
        # Generous: a cold start may compile the kernels first.
        assert solving.wait(timeout=240), "".join(err_lines)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=10)
    return proc.returncode, out, "".join(err_lines), traj, summ


@pytest.mark.parametrize(
    ("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"]
)
def test_a_signal_ends_the_run_cleanly_and_keeps_it(sig: int, code: int, tmp_path: Path) -> None:
    returncode, out, err, traj, summ = _interrupt_once_solving(tmp_path, sig)
    assert returncode == code, out + err
    assert "Traceback" not in err
    doc = json.loads(summ.read_text())
    assert doc["reason"] == "interrupted" and doc["converged"] is False
    assert doc["iterations"] >= 1  # it was solving: the first progress line had come
    assert doc["stall_cause"] is None
    rows = csv_rows(traj)
    assert len(rows) == doc["iterations"] + 2  # header, start, every step
    assert [int(r[0]) for r in rows[1:]] == list(range(doc["iterations"] + 1))
    assert float(rows[1][1]) == np.pi / 2  # the start, upright
    assert "did not converge (interrupted)" in out


def test_exit_codes_are_the_shell_convention() -> None:
    assert (EXIT_SIGINT, EXIT_SIGTERM) == (130, 143)


@pytest.mark.parametrize(
    ("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"]
)
def test_a_signal_outside_the_solve_prints_one_line(sig: int, code: int) -> None:
    # The signal arrives while the scene loads: nothing to keep, one line, no traceback.
    script = (
        "import os, sys, time\n"
        "import newtonapf.cli as cli\n"
        "def slow_load(path):\n"
        f"    os.kill(os.getpid(), {int(sig)})\n"
        "    time.sleep(30)\n"
        "cli.load_scene = slow_load\n"
        f"sys.exit(cli.main(['plan', {str(TEST2)!r}]))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=ROOT
    )
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().split("\n")
    assert len(lines) == 1 and lines[0].startswith("newtonapf: interrupted"), proc.stderr
    assert proc.stdout == ""


def test_reproduce_stops_at_an_interrupt_that_a_run_absorbed(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # solve() ends a run cleanly on Ctrl-C and returns; reproduce must not go on to the
    # next run as if nothing happened.
    stages = []

    def run(out_dir, quick, progress):
        progress("test1: newton")
        try:
            os.kill(os.getpid(), signal.SIGINT)  # arrives "inside solve"
        except KeyboardInterrupt:
            stages.append("absorbed")
        progress("test2: newton")
        stages.append("went on")

    fake = types.ModuleType("newtonapf.reproduce")
    fake.run = run
    monkeypatch.setitem(sys.modules, "newtonapf.reproduce", fake)
    assert main(["reproduce", "--quick"]) == 130
    assert stages == ["absorbed"]
    err = capsys.readouterr().err.strip().split("\n")
    assert err[-1].startswith("newtonapf: interrupted")


# --------------------------------------------------------------------------------------
# Numerical failures and NumPy warnings.
# --------------------------------------------------------------------------------------


def test_a_numerical_failure_exits_1_and_keeps_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # The model turns non-finite after a few iterations, as a blown-up field would.
    calls = {"n": 0}
    model = newtonapf.problem.Problem.model

    def failing(self, ev, hessian=True):
        m = model(self, ev, hessian)
        calls["n"] += 1
        if calls["n"] > 6:
            m = type(m)(m.value, np.full_like(m.g, np.nan), m.rows, m.drows, m.curvature,
                        m.scale)
        return m

    monkeypatch.setattr(newtonapf.problem.Problem, "model", failing)
    # The Python iteration, where Problem.model is called (the fused one is below).
    monkeypatch.setattr(compiled_step, "ENABLED", False)
    _assert_numerical_error(tmp_path, capsys)


def test_a_numerical_failure_in_the_fused_iteration_exits_1_and_keeps_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # After a few fused iterations the kernel is handed joint positions that are not
    # finite, as a blown-up computation would leave them: its own gradient is then NaN.
    from newtonapf.kernels.planar_problem import PlanarKernel

    calls = {"n": 0}
    iterate = PlanarKernel.iterate

    def failing(self, ev, *args):
        calls["n"] += 1
        if calls["n"] > 6:
            ev = self.evaluate(ev.state.q)  # a copy: the run's own record is untouched
            ev.state.kernel_joints[:] = np.nan
        return iterate(self, ev, *args)

    monkeypatch.setattr(PlanarKernel, "iterate", failing)
    _assert_numerical_error(tmp_path, capsys)
    assert calls["n"] >= 7


def _assert_numerical_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    traj, summ = tmp_path / "t.csv", tmp_path / "s.json"
    code = main(["plan", str(TEST2), "--step", "paper", "--out", str(traj), "--timing", "none",
                 "--json", str(summ)])
    captured = capsys.readouterr()
    assert code == 1, captured.err
    doc = json.loads(summ.read_text())
    assert doc["reason"] == "numerical_error" and doc["converged"] is False
    assert 1 <= doc["iterations"] <= 6
    assert len(csv_rows(traj)) == doc["iterations"] + 2
    assert "did not converge (numerical_error)" in captured.out
    assert "Traceback" not in captured.err


@pytest.mark.parametrize(
    "edit",
    [
        {"field": {"k_att": 1e308}},
        {"robot": {"type": "planar", "links": 3, "link_length": 1e200, "q0": "upright"},
         "goal": {"position": [1e200, 1e200]}},
        {"solver": {"step": "paper", "alpha": 3.0, "max_iterations": 50},
         "field": {"k_att": 1e300}},
    ],
    ids=["k_att-1e308", "link_length-1e200", "paper-step-k_att-1e300"],
)
def test_no_numpy_warning_reaches_the_terminal(edit: dict, tmp_path: Path) -> None:
    # These once printed RuntimeWarnings (overflow, invalid value); -W always would
    # show every one that is not filtered inside the command.
    d = {
        "robot": {"type": "planar", "links": 3, "link_length": 0.3, "q0": "upright"},
        "goal": {"position": [0.4, 0.3]},
        "obstacles": [{"type": "circle", "center": [0.5, 0.6], "radius": 0.05}],
    }
    for key, value in edit.items():
        d[key] = {**d.get(key, {}), **value}
    path = write_scene(tmp_path / "huge.toml", d)
    proc = subprocess.run(
        [sys.executable, "-W", "always", "-m", "newtonapf.cli", "plan", str(path)],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )
    assert proc.returncode in (0, 1, 2), proc.stderr
    assert "Warning" not in proc.stderr
    assert "Traceback" not in proc.stderr


# --------------------------------------------------------------------------------------
# Output paths are checked before anything is solved.
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("flag", "target", "says"),
    [
        ("--json", "missing/dir/s.json", "does not exist"),
        ("--out", "missing/t.csv", "does not exist"),
        ("--out", "a_dir", "is a directory"),
        ("--json", "a_dir", "is a directory"),
        ("--plot", "a_file.txt", "not a directory"),
        ("--plot", "a_file.txt/figs", "not a directory"),
    ],
)
def test_a_bad_output_path_fails_before_solving(
    flag: str, target: str, says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "a_dir").mkdir()
    (tmp_path / "a_file.txt").write_text("keep me\n")
    good = tmp_path / "good.csv" if flag != "--out" else tmp_path / "good.json"
    other = "--json" if flag == "--out" else "--out"
    # The long scene would solve for minutes: failing fast is the test's own timer.
    code = main(["plan", str(long_scene(tmp_path)), "--progress", other, str(good),
                 flag, str(tmp_path / target)])
    captured = capsys.readouterr()
    assert code == 2
    assert_one_line_error(captured.err, flag, str(tmp_path / target), says)
    assert captured.out == ""
    assert not good.exists()
    assert (tmp_path / "a_file.txt").read_text() == "keep me\n"


def test_out_and_json_on_one_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    same = tmp_path / "run.txt"
    assert main(["plan", str(TEST2), "--out", str(same), "--json", str(same)]) == 2
    assert_one_line_error(capsys.readouterr().err, "--out", "--json", "same file")
    assert not same.exists()


def test_plot_folder_may_be_new_and_nested(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = []
    fake = types.ModuleType("newtonapf.plotting")
    fake.plot_run = lambda scene, result, out: calls.append(out)
    monkeypatch.setitem(sys.modules, "newtonapf.plotting", fake)
    assert main(["plan", str(TEST2), "--plot", str(tmp_path / "new" / "figs")]) == 0
    assert calls == [tmp_path / "new" / "figs"]


# --------------------------------------------------------------------------------------
# Progress and the slow-run note.
# --------------------------------------------------------------------------------------


def test_progress_is_off_unless_asked_when_stderr_is_not_a_terminal(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["plan", str(TEST2)]) == 0
    assert capsys.readouterr().err == ""


def test_progress_forced_shows_iteration_error_clearance_and_rate(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["plan", str(TEST2), "--progress"]) == 0
    err = capsys.readouterr().err
    line = next(x for x in err.splitlines() if "iteration" in x)
    for word in ("Paper Test 2", "iteration 1/", "error", "m", "clearance", "it/s"):
        assert word in line, err


def test_progress_and_quiet_exclude_each_other(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", str(TEST2), "--progress", "--quiet"]) == 2
    assert_one_line_error(capsys.readouterr().err, "--quiet", "--progress")


def test_a_long_run_is_announced_before_solving(capsys: pytest.CaptureFixture[str]) -> None:
    # A billion iterations cannot take under 60 s; Test 2 reaches its goal long before.
    assert main(["plan", str(TEST2), "--max-iterations", "1000000000"]) == 0
    err = capsys.readouterr().err.strip().split("\n")
    assert len(err) == 1 and err[0].startswith("newtonapf: "), err
    assert "active pairs" in err[0] and "per iteration" in err[0]


def test_a_short_run_is_not_announced_and_quiet_silences_the_note(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["plan", str(TEST2), "--max-iterations", "50"]) == 0
    assert capsys.readouterr().err == ""
    assert main(["plan", str(TEST2), "--max-iterations", "1000000000", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_wants_progress_follows_the_flags_then_the_terminal() -> None:
    assert wants_progress(False, False, _Tty()) is True
    assert wants_progress(False, False, io.StringIO()) is False
    assert wants_progress(True, False, io.StringIO()) is True
    assert wants_progress(False, True, _Tty()) is False


def test_terminal_reporter_draws_the_numbers_on_a_terminal() -> None:
    stream = _Tty()
    with TerminalProgress(True, 100, "scene", stream=stream) as bar:
        bar(ProgressReport(iteration=7, error=0.1234, clearance=0.0456,
                           seconds_per_iteration=0.01, active_pairs=3, elapsed=0.07))
        bar._bar.refresh()  # draw now, not at the next tick
    out = stream.getvalue()
    for text in ("scene", "0.1234 m", "0.0456 m", "100 it/s"):
        assert text in out, out
    assert "\x1b[" in out  # drawn in place with terminal control codes


def test_plain_reporter_writes_lines_at_most_once_per_interval() -> None:
    stream = io.StringIO()
    report = ProgressReport(iteration=1, error=1.5, clearance=float("inf"),
                            seconds_per_iteration=0.002, active_pairs=0, elapsed=0.002)
    with TerminalProgress(True, None, "", stream=stream, interval=3600.0) as bar:
        bar(report)
        bar(report)  # within the interval: dropped
        bar.line("a stage")
    lines = stream.getvalue().splitlines()
    assert lines == ["iteration 1  error 1.5 m  clearance n/a  500 it/s  active pairs 0",
                     "a stage"]
    assert "\x1b[" not in stream.getvalue()


def test_reproduce_lines_follow_the_progress_flags(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    fake = types.ModuleType("newtonapf.reproduce")
    fake.run = lambda out_dir, quick, progress: progress("test2:", "done")
    monkeypatch.setitem(sys.modules, "newtonapf.reproduce", fake)
    assert main(["reproduce", "--quick", "--progress"]) == 0
    assert capsys.readouterr().err == "test2: done\n"
    assert main(["reproduce", "--quick"]) == 0
    assert capsys.readouterr().err == ""
    assert main(["reproduce", "--quick", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
