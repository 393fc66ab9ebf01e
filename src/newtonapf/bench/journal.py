"""A sweep's output folder: the rows finished so far, kept so that a rerun resumes.

``DIR/suite.json`` records the suite (and its fingerprint, see
:meth:`~newtonapf.bench.suite.Suite.fingerprint`); ``DIR/runs.jsonl`` gets one JSON line
per finished run, flushed as each batch finishes, so a sweep that is killed loses at
most the batches in flight. A rerun with the same ``--out`` reads both and runs only the
runs with no row. Floats are written with Python's shortest round-trip repr (NaN as
``NaN``), so a row read back is the row written, bit for bit.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from newtonapf.bench.suite import Suite
from newtonapf.errors import InputError

RUNS = "runs.jsonl"
SUITE = "suite.json"


class Journal:
    """The finished rows of one suite in one folder.

    Args:
        out_dir: The folder (created when missing).
        suite: The suite; a folder that holds another suite's rows is refused.

    Raises:
        InputError: Naming ``--out`` when the folder is not one, or holds the rows of a
            suite with another fingerprint.
    """

    def __init__(self, out_dir: Path, suite: Suite) -> None:
        self.dir = Path(out_dir)
        if self.dir.exists() and not self.dir.is_dir():
            raise InputError("--out", f"{self.dir} is a file, not a folder")
        self.dir.mkdir(parents=True, exist_ok=True)
        meta = self.dir / SUITE
        fingerprint = suite.fingerprint()
        if meta.exists():
            old = json.loads(meta.read_text()).get("fingerprint")
            if old != fingerprint:
                raise InputError("--out", f"{self.dir} holds the runs of another suite "
                                          f"(fingerprint {old}, this one {fingerprint}); "
                                          "give another --out or remove it")
        else:
            meta.write_text(json.dumps({
                "name": suite.name, "source": suite.source, "fingerprint": fingerprint,
                "family": suite.family.name, "seed": suite.seed, "count": suite.count,
                "timeout": suite.timeout, "params": suite.params, "grid": suite.grid,
                "variants": [{"label": v.label, **v.overrides} for v in suite.variants],
            }, indent=2, default=str) + "\n")
        self.path = self.dir / RUNS
        self.rows: dict[str, dict[str, Any]] = {}
        if self.path.exists():
            self._read()

    def _read(self) -> None:
        lines = self.path.read_text().splitlines()
        for i, line in enumerate(lines):
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                if i == len(lines) - 1:  # cut off mid-write by a kill: run it again
                    break
                raise InputError("--out", f"{self.path}:{i + 1} is not a JSON row") from None
            self.rows[row["id"]] = row
        # Rewrite without a torn last line, so appends start on a fresh line.
        self.path.write_text("".join(json.dumps(r) + "\n" for r in self.rows.values()))

    def append(self, rows: Iterable[dict[str, Any]]) -> None:
        """Record finished rows (a later row for the same id replaces the earlier)."""
        rows = list(rows)
        with self.path.open("a") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
            f.flush()
        for r in rows:
            self.rows[r["id"]] = r
