"""The spatial benchmarks' common start: one BLAS thread, each other's imports, the versions.

Imported first, before numpy, by ``bench_spatial.py`` and ``bench_iteration.py``:

- BLAS and OpenMP get one thread, as the targets are stated (a multi-threaded BLAS only
  adds contention on matrices this small); the variables must be set before numpy is
  imported;
- ``benchmarks/`` goes on ``sys.path``, so the scripts import each other
  (``bench_planar``, ``bench_spatial``) however they are started;
- :func:`versions_line` is the machine and versions line both print first.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)

from bench_planar import machine, numba_version  # noqa: E402

from newtonapf.kinematics.pinocchio_robot import coal, pin  # noqa: E402


def versions_line() -> str:
    """``Machine: <cpu, cores, Python, numpy, scipy>, pinocchio X, coal Y, numba Z``."""
    return (f"Machine: {machine()}, pinocchio {pin.__version__}, coal {coal.__version__}, "
            f"numba {numba_version()}")
