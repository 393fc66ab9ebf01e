"""Every parameter of the reproduction of the paper's Tests 1 and 2, in one place.

The paper gives none of k_att, k_rep, rho0, rho1, alpha or lambda. Gains come from the
library defaults (:mod:`newtonapf.defaults`), rho0 and rho1 from the scene files, and
the step lengths alpha from the paper's own rule, applied by :mod:`.alpha`: raise alpha
along :data:`ALPHA_GRID` until a run first needs the continuous collision check to
shorten a step (it would "overshoot through" a forbidden zone) or, in Test 2, stops
short of the goal; keep the last alpha before that. Test 1 uses one alpha for both
methods, as the paper did.
See docs/reproduction.md for the reasoning and the search table.
"""

from __future__ import annotations

import numpy as np

TESTS = ("test1", "test2")
"""The two experiments."""

SCENES = {"test1": "paper_test1.toml", "test2": "paper_test2.toml"}
"""Scene file of each test, shipped in ``newtonapf/scenes``."""

METHODS = {"test1": ("newton", "gd"), "test2": ("newton", "gd", "momentum")}
"""Methods compared with the paper's normalised step (eqs. 7-9) in each test."""

PAPER_PROFILE = "paper"
"""Repulsion used by every paper-step run: eq. 6 exactly as printed."""

SAFEGUARDED_PROFILE = "paper_c1"
"""Repulsion of the safeguarded run: eq. 6 plus the linear term that makes it C1 at
rho1, with the same k_rep, rho0 and rho1."""

ALPHA_GRID = tuple(float(a) for a in np.round(0.0025 * 2.0 ** (np.arange(13) / 2.0), 6))
"""Candidate fixed step lengths [rad]: 0.0025 to 0.16, a factor sqrt(2) apart."""

ALPHA = {
    "test1": 0.028284,
    "test2": {"newton": 0.028284, "gd": 0.014142, "momentum": 0.007071},
}
"""Fixed step lengths [rad] chosen by :mod:`.alpha` (see docs/reproduction.md)."""

MAX_ITERATIONS = {"test1": 5000, "test2": 60000}
"""Iteration limits. Test 1 is compared "after a period of time", as in the paper."""

STALL_WINDOW = 1000
"""Iterations without a new lowest potential that end a paper-step run as stagnation.
A fixed step does not lower the potential every iteration, so this is longer than the
library default."""

SETTLE_LIMIT = 200
"""Iterations the safeguarded run may take past the tolerance to settle."""
