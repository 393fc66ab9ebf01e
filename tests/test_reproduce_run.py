"""``newtonapf reproduce`` for real, in its quick mode: every output, in the shapes promised.

Quick mode caps each run at 300 iterations, so the numbers are not the reproduction's;
the tests check the outputs and the invariants that hold for any run.
"""

import contextlib
import io
import json

import pytest
from PIL import Image

from newtonapf.cli import main
from newtonapf.reproduce import rounded

FIGURES = [
    "fig1_sequence.png", "fig2_final_configurations.png", "fig3_joints_newton.png",
    "fig4_joints_gd.png", "fig5_joint1_newton.png", "fig6_joint1_gd.png",
    "fig7_last_link_newton.png", "fig8_last_link_gd.png", "fig9_timeline.png",
]
SUMMARY_KEYS = {"converged", "reason", "iterations", "final_error", "min_clearance",
                "min_clearance_last_link", "seconds_per_iteration", "joint1_sign_flips"}


PRINTED: dict = {}
"""What the command printed on stdout, by output folder."""


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("reproduction")
    with contextlib.redirect_stdout(io.StringIO()) as stdout:
        assert main(["reproduce", "--quick", "--out", str(d)]) == 0
    PRINTED[d] = stdout.getvalue()
    return d


def test_quick_prints_each_row_and_what_it_wrote_like_the_full_run(out):
    lines = PRINTED[out].splitlines()
    assert lines[0].startswith("reproduce --quick: the paper's Tests 1 and 2, every run "
                               "capped at 300 iterations")
    r = json.loads((out / "results.json").read_text())
    rows = [ln for ln in lines if ln.startswith("  test")]
    assert len(rows) == sum(len(t) for t in r.values())
    for test, runs in r.items():
        for label, s in runs.items():
            row = next(ln for ln in rows if ln.split()[:2] == [test, label])
            assert f"({s['reason']}) after {s['iterations']} iterations" in row
    assert lines[-1] == (f"wrote {out}: results.json, table2.md, table4.md, "
                         "test2_side_by_side.gif and 9 figures")


def test_results_json_has_the_promised_shape(out):
    r = json.loads((out / "results.json").read_text())
    assert set(r) == {"test1", "test2"}
    assert set(r["test1"]) == {"newton", "gd"}
    assert set(r["test2"]) == {"newton", "gd", "momentum", "safeguarded"}
    for test in r.values():
        for s in test.values():
            assert SUMMARY_KEYS <= set(s)
            # No run ever enters a forbidden zone, whatever its length.
            assert s["min_clearance"] > 0 and s["min_clearance_last_link"] > 0
    assert "settle_iterations" in r["test2"]["safeguarded"]


def test_tables_hold_the_papers_numbers_beside_ours(out):
    t2 = (out / "table2.md").read_text()
    t4 = (out / "table4.md").read_text()
    assert "0.0356" in t2 and "0.0540" in t2
    assert "18073" in t4 and "7928" in t4 and "55" in t4
    # Parameters are spelled out, not printed as a Python dict.
    assert "{" not in t4 and "alpha[newton]=" in t4 and "alpha[momentum]=" in t4
    assert "Parameters: k_att=1, k_rep=0.0025, rho0=0.03, rho1=0.13" in t2


def test_results_json_floats_are_written_rounded(out):
    r = json.loads((out / "results.json").read_text())
    # k_rep = k_att (rho1 - rho0)^2 / 4 = 0.0025, not its binary 0.0025000000000000005.
    assert r["test2"]["newton"]["parameters"]["k_rep"] == 0.0025
    for test in r.values():
        for s in test.values():
            v = s["min_clearance"]
            assert float(f"{v:.12g}") == v


def test_rounded_cuts_floats_to_twelve_digits_everywhere():
    x = 0.1 ** 2 / 4
    assert x != 0.0025 and rounded(x) == 0.0025
    doc = rounded({"a": [x, 3, True, None, "s"], "b": {"c": float("inf")}, "d": (x,)})
    assert doc == {"a": [0.0025, 3, True, None, "s"], "b": {"c": float("inf")}, "d": [0.0025]}
    assert rounded(1.0 / 3.0) == 0.333333333333


def test_every_figure_and_the_gif_are_written(out):
    for name in FIGURES:
        with Image.open(out / name) as im:
            assert im.width > 300 and im.height > 200
    with Image.open(out / "test2_side_by_side.gif") as gif:
        assert gif.n_frames > 10


def test_progress_lines_come_from_the_solvers_reports_every_500_iterations():
    from newtonapf.reproduce.runs import _reporter
    from newtonapf.solver.run import ProgressReport

    lines: list[str] = []
    report = _reporter("test2", "gd", lines.append)
    for it, err in ((120, 1.5), (480, 0.9), (510, 0.8), (730, 0.5), (1020, 0.25), (1990, 0.1)):
        report(ProgressReport(iteration=it, error=err, clearance=0.05,
                              seconds_per_iteration=1e-4, active_pairs=3, elapsed=0.1))
    assert lines == ["test2 gd: iteration 510, error 0.8000 m",
                     "test2 gd: iteration 1020, error 0.2500 m",
                     "test2 gd: iteration 1990, error 0.1000 m"]
