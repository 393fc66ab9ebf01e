"""Which runs make up the reproduction of the paper's Tests 1 and 2, and where they live.

Every setting of a run (method, step policy, alpha, repulsion profile, iteration limit,
stagnation window) is in its scene file under ``newtonapf/scenes/paper/``, one file per
row of Tables 2 and 4: ``newtonapf plan`` on that file gives the row's entry of
``results.json``. Nothing here repeats those values.

The paper gives none of k_att, k_rep, rho0, rho1, alpha or lambda. Gains come from the
library defaults (:mod:`newtonapf.defaults`), and the step lengths alpha in the files
from the paper's own rule, applied by :mod:`.alpha`: raise alpha along
:data:`ALPHA_GRID` until a run first needs the continuous collision check to shorten a
step (it would "overshoot through" a forbidden zone) or, in Test 2, stops short of the
goal; keep the last alpha before that. Test 1 uses one alpha for both methods, as the
paper did. See docs/reproduction.md for the reasoning and the search table.
"""

from __future__ import annotations

import numpy as np

TESTS = ("test1", "test2")
"""The two experiments."""

SCENE_DIR = ("scenes", "paper")
"""Folder of the row scenes inside the ``newtonapf`` package."""

METHODS = {"test1": ("newton", "gd"), "test2": ("newton", "gd", "momentum")}
"""Methods compared with the paper's normalised step (eqs. 7-9) in each test."""

ROWS = {"test1": METHODS["test1"], "test2": (*METHODS["test2"], "safeguarded")}
"""Every run of each test, in table order: the paper-step methods, then, in Test 2, the
safeguarded Newton step, which the paper does not have."""

ALPHA_GRID = tuple(float(a) for a in np.round(0.0025 * 2.0 ** (np.arange(13) / 2.0), 6))
"""Candidate fixed step lengths [rad] of the alpha search: 0.0025 to 0.16, a factor
sqrt(2) apart."""

CLOSEST: dict[str, float] = {
    "bench.alpha_scale": 1.414214,
    "field.k_rep": 0.0025,
    "field.rho1": 0.135,
    "solver.stall_window": 60000,
}
"""The grid point of the paper map (``docs/bench/paper_table4/map.md``) that its criterion
puts nearest the paper's Table 4, with every override its runs had, by the suite's keys
(``suites/paper_table4.toml``; ``solver.stall_window``: no stagnation stop).
``reproduce`` runs every row with these overrides for the tables' second column,
``Ours (closest grid setting)``; it does not run the sweep. Copied from the map by hand,
as the alphas of the row scenes are from the alpha search; ``tests/test_paper_map.py``
checks that it is the map's choice and that the rows give the map's numbers."""

MAP_FOLDER = "docs/bench/paper_table4"
"""Where the paper map is published (in a clone of the repository)."""

QUICK_ITERATIONS = 300
"""Iteration cap of every run in quick mode (smoke tests; not the reproduction's numbers)."""


def scene_file(test: str, label: str) -> str:
    """File name of a row's scene, e.g. ``test2_momentum.toml``.

    Args:
        test: ``test1`` or ``test2``.
        label: A key of :data:`ROWS` ``[test]``.
    """
    return f"{test}_{label}.toml"
