"""The ``scenes`` family (named shipped scene files) and the ``bench.alpha_scale`` run key.

The scene files are read here with tomllib from the repository's own ``scenes/`` folder,
not through the package's resources, and runs are compared with a solve of the file
loaded by the scene loader, as ``newtonapf plan`` does.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import pytest

from newtonapf.bench.draw import draw_scene
from newtonapf.bench.families import get_family
from newtonapf.bench.families.base import Draw
from newtonapf.bench.overrides import run_table
from newtonapf.bench.suite import SuiteError, suite_from_dict
from newtonapf.bench.sweep import run_suite
from newtonapf.cli import main
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.scene import load_scene
from newtonapf.solver.run import solve

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
FILES = ["paper/test2_newton.toml", "paper/test1_gd.toml", "paper_test2.toml"]
SUITE = {"name": "t", "family": "scenes", "seed": 0, "count": len(FILES),
         "family_params": {"files": FILES}}


def test_scene_i_is_the_ith_file_as_written() -> None:
    fam = get_family("scenes")
    p = fam.check({"files": FILES})
    assert fam.fixed and fam.size(p) == 3
    for i, name in enumerate(FILES):
        d = fam.pick(i, p)
        assert d.scene == tomllib.loads((SCENES / name).read_text())
        assert d.meta == {"file": name, "robot": "planar"}
    with pytest.raises(InputError, match="family_params.files: has 3 scenes; no scene 3"):
        fam.pick(3, p)


def test_every_shipped_scene_is_a_name_of_the_family() -> None:
    from newtonapf.bench.families.scenes import shipped_names

    on_disk = sorted(p.relative_to(SCENES).as_posix() for p in SCENES.rglob("*.toml"))
    assert shipped_names() == on_disk and "paper/test2_gd.toml" in on_disk


@pytest.mark.parametrize(("files", "field", "text"), [
    ([], "family_params.files", "must be a non-empty array"),
    ("paper_test1.toml", "family_params.files", "must be a non-empty array"),
    (["paper/test3.toml"], "family_params.files[0]", "unknown 'paper/test3.toml'; valid"),
    (["paper_test1.toml", 3], "family_params.files[1]", "unknown '3'"),
    (["paper_test1.toml", "paper_test1.toml"], "family_params.files[1]", "listed twice"),
])
def test_bad_files_name_their_entry(files: object, field: str, text: str) -> None:
    with pytest.raises(InputError) as e:
        get_family("scenes").check({"files": files})
    assert e.value.field == field and text in str(e.value)
    if "unknown" in text:
        assert isinstance(e.value, UnknownNameError) and "paper/test2_gd.toml" in e.value.choices


def test_count_must_be_the_number_of_files_and_the_seed_changes_nothing() -> None:
    with pytest.raises(SuiteError, match="count: must be 3, the number of scenes family "
                                         "'scenes' names, got 2"):
        suite_from_dict({**SUITE, "count": 2})
    a, b = suite_from_dict(SUITE), suite_from_dict({**SUITE, "seed": 99})
    for i in range(3):
        da, db = draw_scene(a.family, a.params, a.seed, i), draw_scene(b.family, b.params,
                                                                       b.seed, i)
        assert da.scene == db.scene and da.redraws == db.redraws == 0


def test_a_refused_named_scene_is_an_error_not_a_redraw() -> None:
    s = suite_from_dict(SUITE)
    table = tomllib.loads((SCENES / "paper_test2.toml").read_text())
    table["field"]["rho0"] = 0.5  # the upright start is inside every obstacle's zone
    family = replace(s.family, pick=lambda _i, _p: Draw(table, {"file": "x"}))
    with pytest.raises(InputError) as e:
        draw_scene(family, s.params, s.seed, 0)
    assert e.value.field == "family_params" and "scene 0 is refused" in str(e.value)


def test_alpha_scale_multiplies_the_runs_alpha_after_the_other_overrides() -> None:
    table = {"solver": {"alpha": 0.03}, "field": {"rho1": 0.1}}
    out = run_table(table, {"bench.alpha_scale": 0.5, "field.rho1": 0.2})
    assert out == {"solver": {"alpha": 0.015}, "field": {"rho1": 0.2}}
    assert table["solver"]["alpha"] == 0.03  # the input is untouched
    # An override of the alpha itself is scaled too; a scene without one scales the default.
    assert run_table(table, {"bench.alpha_scale": 2.0, "solver.alpha": 0.01})["solver"] == {
        "alpha": 0.02}
    assert run_table({}, {"bench.alpha_scale": 2.0}) == {"solver": {"alpha": 0.04}}
    assert run_table(table, {"bench.mode": "plan"}) == table


@pytest.mark.parametrize(("value", "text"), [
    (0.0, 'grid."bench.alpha_scale"[0]: must be > 0'),
    ("x", 'grid."bench.alpha_scale"[0]: must be a number'),
    (True, 'grid."bench.alpha_scale"[0]: must be a number'),
])
def test_a_bad_alpha_scale_is_one_line(value: object, text: str) -> None:
    with pytest.raises(SuiteError) as e:
        suite_from_dict({**SUITE, "grid": {"bench.alpha_scale": [value]}})
    assert text in str(e.value)


def test_an_unknown_bench_key_lists_alpha_scale() -> None:
    with pytest.raises(InputError, match="bench.alpha_scale, bench.mode"):
        suite_from_dict({**SUITE, "grid": {"bench.alpha": [1.0]}})


def test_a_sweep_of_a_named_scene_runs_the_file_at_each_scaled_alpha(tmp_path: Path) -> None:
    suite = suite_from_dict({
        "name": "t", "family": "scenes", "seed": 0, "count": 1,
        "family_params": {"files": ["paper/test2_newton.toml"]},
        "grid": {"bench.alpha_scale": [1.0, 2.0]},
    })
    rows = run_suite(suite, tmp_path / "out", report=False).rows
    scene = load_scene(SCENES / "paper" / "test2_newton.toml")
    for row, scale in zip(rows, (1.0, 2.0), strict=True):
        alpha = scene.settings.alpha * scale
        ref = solve(scene.problem, scene.q0, scene.with_overrides(alpha=alpha).settings)
        assert row["scene.file"] == "paper/test2_newton.toml"
        assert row["parameters.alpha"] == pytest.approx(alpha, rel=1e-12)
        assert row["parameters.method"] == "newton" and row["parameters.step"] == "paper"
        assert row["iterations"] == ref.iterations and row["reason"] == ref.reason
        assert row["goal_iteration"] == ref.goal_iteration
    assert rows[0]["iterations"] != rows[1]["iterations"]


def test_bench_runs_a_scenes_suite_from_the_command_line(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('name = "t"\nfamily = "scenes"\nseed = 0\ncount = 1\n'
                    '[family_params]\nfiles = ["paper/test2_safeguarded.toml"]\n')
    out = tmp_path / "out"
    assert main(["bench", str(path), "--workers", "1", "--out", str(out), "--quiet"]) == 0
    assert (out / "summary.md").is_file() and "| default |" in (out / "summary.md").read_text()
