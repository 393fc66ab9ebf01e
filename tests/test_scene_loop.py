"""The scripts' suite loop (newtonapf.bench.scene_loop): the suite's scenes, in order, resumable."""

from __future__ import annotations

import json
from pathlib import Path

from newtonapf.bench.draw import draw_scene
from newtonapf.bench.scene_loop import RowLog, drawn_scenes, map_jobs

ROOT = Path(__file__).resolve().parents[1]


def _square(job: int) -> dict[str, int]:
    return {"id": str(job), "value": job * job}


def test_drawn_scenes_are_the_suites_first_scenes() -> None:
    suite, drawn = drawn_scenes(ROOT / "suites" / "planar_random.toml", limit=3)
    assert [d.index for d in drawn] == [0, 1, 2]
    for d in drawn:
        again = draw_scene(suite.family, suite.params, suite.seed, d.index)
        assert json.dumps(d.scene, sort_keys=True) == json.dumps(again.scene, sort_keys=True)
    _, capped = drawn_scenes(ROOT / "suites" / "paper_table4.toml", limit=10 ** 6)
    assert len(capped) == drawn_scenes(ROOT / "suites" / "paper_table4.toml")[0].count


def test_map_jobs_keeps_the_jobs_order_serially_and_in_processes() -> None:
    jobs = [5, 3, 8, 1]
    want = [_square(j) for j in jobs]
    assert list(map_jobs(_square, jobs)) == want
    assert list(map_jobs(_square, jobs, workers=2)) == want


def test_row_log_resumes_and_a_later_row_replaces_an_earlier(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "rows.jsonl"
    log = RowLog(path)
    assert log.rows == {}
    log.append({"id": "a", "x": 1})
    log.append({"id": "b", "x": 2})
    log.append({"id": "a", "x": 3})
    assert log.rows["a"] == {"id": "a", "x": 3}
    again = RowLog(path)
    assert again.rows == {"a": {"id": "a", "x": 3}, "b": {"id": "b", "x": 2}}
    assert list(again.rows) == ["a", "b"]
