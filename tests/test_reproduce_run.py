"""``newtonapf reproduce`` for real, in its quick mode: every output, in the shapes promised.

Quick mode caps each run at 300 iterations, so the numbers are not the reproduction's;
the tests check the outputs and the invariants that hold for any run.
"""

import json

import pytest
from PIL import Image

from newtonapf.cli import main

FIGURES = [
    "fig1_sequence.png", "fig2_final_configurations.png", "fig3_joints_newton.png",
    "fig4_joints_gd.png", "fig5_joint1_newton.png", "fig6_joint1_gd.png",
    "fig7_last_link_newton.png", "fig8_last_link_gd.png", "fig9_timeline.png",
]
SUMMARY_KEYS = {"converged", "reason", "iterations", "final_error", "min_clearance",
                "min_clearance_last_link", "seconds_per_iteration", "joint1_sign_flips"}


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("reproduction")
    assert main(["reproduce", "--quick", "--out", str(d)]) == 0
    return d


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


def test_every_figure_and_the_gif_are_written(out):
    for name in FIGURES:
        with Image.open(out / name) as im:
            assert im.width > 300 and im.height > 200
    with Image.open(out / "test2_side_by_side.gif") as gif:
        assert gif.n_frames > 10
