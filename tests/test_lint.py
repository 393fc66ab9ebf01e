"""The code base passes ruff with the project's configuration (pyproject.toml)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_is_clean():
    beside = Path(sys.executable).with_name("ruff")  # the ruff of this environment
    ruff = str(beside) if beside.exists() else shutil.which("ruff")
    if ruff is None:
        pytest.fail("ruff is not installed: install the test extra, pip install -e '.[dev]'")
    paths = [str(ROOT / p) for p in ("src", "tests", "benchmarks", "examples")]
    done = subprocess.run([ruff, "check", *paths], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
