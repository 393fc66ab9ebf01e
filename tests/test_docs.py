"""docs/python.md runs as it is: every ```python block, in order, in one namespace.

Each block asserts what its text claims; the test also checks that every block has such
a check, and that the guide's table of PlanResult fields is the dataclass's own.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from newtonapf import PlanResult
from newtonapf.scene import OBSTACLE_TYPES

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "python.md"
BLOCK = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)


def blocks() -> list[str]:
    """The guide's Python snippets, in order."""
    return BLOCK.findall(GUIDE.read_text())


def test_guide_has_snippets_and_each_checks_a_claim():
    found = blocks()
    assert len(found) >= 8
    for i, code in enumerate(found):
        assert re.search(r"^\s*assert ", code, re.M), f"snippet {i} checks nothing"


def test_every_snippet_runs_in_order(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = set(OBSTACLE_TYPES)
    namespace: dict = {"__name__": "python_md"}
    try:
        for i, code in enumerate(blocks()):
            exec(compile(code, f"{GUIDE.name}, snippet {i}", "exec"), namespace)  # noqa: S102
    finally:
        # The guide registers an obstacle type; later tests must not see it.
        for name in set(OBSTACLE_TYPES) - before:
            del OBSTACLE_TYPES[name]
    # What the snippets wrote went to the working directory they were run in.
    assert (tmp_path / "trajectory.csv").is_file()
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == [
        "clearance.png", "configurations.png", "joints.png"]


def test_planresult_table_lists_every_field():
    text = GUIDE.read_text()
    section = text[text.index("## Read the result"):text.index("## Plot a run")]
    listed = re.findall(r"^\| `(\w+)` \|", section, re.M)
    assert listed == [f.name for f in dataclasses.fields(PlanResult)]
    for prop in ("final_error", "settle_iterations"):
        assert isinstance(getattr(PlanResult, prop), property) and f"`{prop}`" in section


@pytest.mark.parametrize("name", ["load_scene", "scene_from_dict", "plot_run",
                                  "register_obstacle_type", "Field", "Terms", "summarize"])
def test_guide_names_the_api_it_documents(name):
    assert any(re.search(rf"\b{name}\b", code) for code in blocks()), name


def test_readme_snippets_run_and_do_what_they_say(tmp_path, monkeypatch, capsys):
    # The README's short loop plans to the goal; its controller loop then runs 3000
    # ticks among a moving obstacle without entering any forbidden zone.
    readme = GUIDE.parents[1] / "README.md"
    code = "\n".join(BLOCK.findall(readme.read_text()))
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "readme"}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102
    assert capsys.readouterr().out.split()[0] == "goal"
    ctl, problem, q = namespace["ctl"], namespace["problem"], namespace["q"]
    assert ctl.ticks == 3000 and ctl.recoveries == 0
    assert problem.evaluate(q).clearance.safe
