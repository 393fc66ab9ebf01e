"""The README's two commands, and .ci/run running the test command exactly."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    start = text.index("## Two commands")
    section = text[start:text.index("\n## ", start + 3)]
    return re.findall(r"```bash\n(.*?)\n```", section, re.S)


def test_two_commands_and_ci_runs_the_test_command_verbatim():
    main_job, tests = _commands()
    assert "newtonapf reproduce" in main_job and "pip install ." in main_job
    assert "pytest" in tests
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in ci, ".ci/run must run the README's test command exactly"
