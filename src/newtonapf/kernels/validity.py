"""The global planner's state and motion validity, each in one compiled call.

:class:`~newtonapf.planning.validity.ConfigurationChecker` asks two questions of a
problem many thousand times a plan: is a configuration clear, and is the straight
joint segment between two clear ones clear. On the reference path each is several
:meth:`~newtonapf.problem.Problem.evaluate` calls, each building Python objects; here
each is one call on the packed problem of :mod:`newtonapf.kernels.planar` or
:mod:`newtonapf.kernels.spatial`, with the same distances and the same algorithm:

1. the start must be safe;
2. a zero segment is valid;
3. the end, then the midpoint, must be safe (a segment that ends in, or crosses the
   middle of, a forbidden zone is refused in one or two queries);
4. the conservative advancement (``step_check``) from the start, then the end point
   ``q_a + (q_b - q_a)`` measured again unless it is ``q_b`` to the bit.

Only step 4 can accept a segment. Returns are ``(valid, queries)``: the distance
queries made, counting each configuration measured once.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import planar as kp
from newtonapf.kernels import spatial as ks


@njit(cache=True, nogil=True)
def planar_state(q, chain, base, obst, pairs, sc) -> bool:
    """Whether a planar configuration ``q`` (N,) [rad] is safe (``Clearance.safe``)."""
    n = q.shape[0]
    joints = np.empty((n + 1, 2))
    orho = np.empty((n, obst.shape[0]))
    srho = np.empty(pairs.shape[0])
    margins = np.empty(n if sc[kp.HAS_LIMITS] > 0.0 else 0)
    return kp.clearances(q, chain, base, obst, pairs, sc, joints, orho, srho, margins)


@njit(cache=True, nogil=True)
def planar_motion(qa, qb, max_evals, chain, base, cum, obst, pairs, sc):
    """Whether the straight segment ``qa -> qb`` (N,) [rad] of a planar chain is clear.

    Returns:
        valid: True when the whole segment is proved clear.
        evals: Distance queries made.
    """
    n = qa.shape[0]
    m = obst.shape[0]
    joints = np.empty((n + 1, 2))
    orho = np.empty((n, m))
    srho = np.empty(pairs.shape[0])
    margins = np.empty(n if sc[kp.HAS_LIMITS] > 0.0 else 0)
    if not kp.clearances(qa, chain, base, obst, pairs, sc, joints, orho, srho, margins):
        return False, 1
    dq = qb - qa
    if not np.any(dq != 0.0):
        return True, 1
    links = np.empty(n)
    self_clear = np.empty(pairs.shape[0])
    kp.pair_clearances(orho, srho, sc[kp.RHO0], sc[kp.SELF_RHO0], links, self_clear)
    scratch_j = np.empty((n + 1, 2))  # the end's and the midpoint's: joints stays qa's
    scratch_o = np.empty((n, m))
    scratch_s = np.empty(pairs.shape[0])
    if not kp.clearances(qb, chain, base, obst, pairs, sc, scratch_j, scratch_o, scratch_s,
                         margins):
        return False, 2
    mid = qa + 0.5 * dq
    if not kp.clearances(mid, chain, base, obst, pairs, sc, scratch_j, scratch_o, scratch_s,
                         margins):
        return False, 3
    clear, evals = kp.step_check(qa, dq, max_evals, joints, links, self_clear, chain, base,
                                 cum, obst, pairs, sc)
    evals += 3
    if not clear:
        return False, evals
    end = qa + dq
    if np.any(end != qb):
        evals += 1
        if not kp.clearances(end, chain, base, obst, pairs, sc, scratch_j, scratch_o,
                             scratch_s, margins):
            return False, evals
    return True, evals


@njit(cache=True, nogil=True)
def _spatial_measure(q, jp, jax, caps, capj, eep, lim, obst, hull, pairs, sc, rot, org,
                     axes, seg_a, seg_b, ee, orho, srho, margins) -> bool:
    """Forward kinematics and every distance at ``q``; whether it is safe."""
    ks.forward(q, jp, jax, caps, capj, eep, rot, org, axes, seg_a, seg_b, ee)
    return ks.clearances(q, seg_a, seg_b, caps, obst, hull, pairs, lim, sc, orho, srho,
                         margins)


@njit(cache=True, nogil=True)
def spatial_state(q, jp, jax, caps, capj, eep, lim, obst, hull, pairs, sc) -> bool:
    """Whether a spatial configuration ``q`` (nq,) [rad] is safe (``Clearance.safe``)."""
    rot, org, axes, seg_a, seg_b, ee, orho, srho, margins = ks.scratch(
        q.shape[0], caps.shape[0], obst.shape[0], pairs.shape[0], sc[ks.SC_HAS_LIMITS] > 0.0)
    return _spatial_measure(q, jp, jax, caps, capj, eep, lim, obst, hull, pairs, sc, rot, org,
                            axes, seg_a, seg_b, ee, orho, srho, margins)


@njit(cache=True, nogil=True)
def spatial_motion(qa, qb, max_evals, jp, jax, caps, capj, eep, lim, obst, hull, pairs, sc,
                   reach, after, support):
    """Whether the straight segment ``qa -> qb`` (nq,) [rad] of a serial arm is clear.

    Returns:
        valid: True when the whole segment is proved clear.
        evals: Distance queries made.
    """
    n_l = caps.shape[0]
    rot, org, axes, seg_a, seg_b, ee, orho, srho, margins = ks.scratch(
        qa.shape[0], n_l, obst.shape[0], pairs.shape[0], sc[ks.SC_HAS_LIMITS] > 0.0)
    if not _spatial_measure(qa, jp, jax, caps, capj, eep, lim, obst, hull, pairs, sc, rot,
                            org, axes, seg_a, seg_b, ee, orho, srho, margins):
        return False, 1
    dq = qb - qa
    if not np.any(dq != 0.0):
        return True, 1
    links = np.empty(n_l)
    self_clear = np.empty(pairs.shape[0])
    kp.pair_clearances(orho, srho, sc[ks.SC_RHO0], sc[ks.SC_SELF_RHO0], links, self_clear)
    org_a, axes_a, seg_a_a, seg_b_a = org.copy(), axes.copy(), seg_a.copy(), seg_b.copy()
    if not _spatial_measure(qb, jp, jax, caps, capj, eep, lim, obst, hull, pairs, sc, rot,
                            org, axes, seg_a, seg_b, ee, orho, srho, margins):
        return False, 2
    if not _spatial_measure(qa + 0.5 * dq, jp, jax, caps, capj, eep, lim, obst, hull, pairs,
                            sc, rot, org, axes, seg_a, seg_b, ee, orho, srho, margins):
        return False, 3
    clear, evals = ks.step_check(qa, dq, max_evals, org_a, axes_a, seg_a_a, seg_b_a, links,
                                 self_clear, jp, jax, caps, capj, eep, lim, obst, hull, pairs,
                                 sc, reach, after, support)
    evals += 3
    if not clear:
        return False, evals
    end = qa + dq
    if np.any(end != qb):
        evals += 1
        if not _spatial_measure(end, jp, jax, caps, capj, eep, lim, obst, hull, pairs, sc,
                                rot, org, axes, seg_a, seg_b, ee, orho, srho, margins):
            return False, evals
    return True, evals
