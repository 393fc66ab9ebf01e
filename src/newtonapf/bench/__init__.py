"""Seeded benchmark suites and parameter sweeps, serially or on Dask.

A suite file (``suites/*.toml``, :mod:`newtonapf.bench.suite`) names a scene family
(:mod:`newtonapf.bench.families`), a seed and a count, the variants to compare and a
grid to sweep. :func:`run_suite` draws the scenes (:mod:`newtonapf.bench.draw`), runs
every (scene, variant, grid point) (:mod:`newtonapf.bench.task`) through the executor
(:mod:`newtonapf.bench.executor`: serially, or on a Dask cluster), keeps each finished
row (:mod:`newtonapf.bench.journal`, so a rerun resumes), and writes ``runs.parquet``
(:mod:`newtonapf.bench.table`), ``summary.md`` (:mod:`newtonapf.bench.report`) and the
plots (:mod:`newtonapf.bench.plots`). ``newtonapf bench`` is the command line of it;
see docs/cluster.md.

Dask and pyarrow are the ``bench`` extra: ``pip install 'newtonapf[bench]'``. A serial
run (``workers=1``) needs no Dask; every run needs pyarrow for its table.
"""

from newtonapf.bench.suite import RunId, Suite, SuiteError, load_suite, suite_from_dict
from newtonapf.bench.sweep import SweepResult, run_suite

__all__ = ["RunId", "Suite", "SuiteError", "SweepResult", "load_suite", "run_suite",
           "suite_from_dict"]
