"""Time of one solver iteration on spatial robots: Newton against gradient descent.

One iteration is what the run loop does per step minus bookkeeping, as in
``bench_planar.py``: forward kinematics and all distances at the configuration
(``Problem.evaluate``), the assembly (``Problem.model``; gradient methods skip H) and the
direction (the damped Newton solve with ``default_damping("safeguarded")``, or -g). The
continuous collision check of a short step is timed separately.

Scenes are seeded. The arm is in a bent start pose; M spheres of radius 3-6 cm are placed
with their surfaces 4-12 cm from random points of random link capsules, so that several
pairs are inside rho1, and none within rho0 + 1 cm of any link: the start is clear of
every forbidden zone (``Problem.check_start`` passes). The fields are those of
``newtonapf.scene.build.build_problem`` with the default gains: obstacle repulsion
(rho0 = 0.03 m, rho1 = 0.13 m), self-collision (0.01 m, 0.05 m) and joint limits
(0.0 rad, 0.15 rad; for robots that have limits), profile ``paper_c1``.

- iiwa14 (7 joints, 8 capsules) with 10 spheres; issue 6's target is <= 40 us per
  Newton iteration on one core;
- panda (7 joints, 15 capsules) with 10 spheres;
- a 50-link spatial chain (``kinematics.chain.spatial_chain``, 0.1 m links of radius
  0.02 m, no joint limits) with 20 spheres;
- a box cell (issue 17): the iiwa14 over a table (a 1.2 x 1.2 x 0.04 m box whose top is
  6 cm below the arm's lowest capsule) with 4 box fixtures (sides 6-20 cm, rotated about
  z, their surfaces 4-12 cm from random link capsules and > rho0 + 1 cm from all).

The first table is the issue's target table (issue 6) for spatial robots, both
backends timed in the same run: the compiled path (numba, the default) and the NumPy
reference path (``NEWTONAPF_KERNELS=numpy``); ratio = reference / compiled:

- iiwa14, 10 spheres, self-collision, limits: one Newton iteration;
- ``plan scenes/iiwa_spheres.toml``: ``seconds_per_iteration`` of ``solve`` with the
  scene's settings (compilation excluded: it happens when the Problem is built);
- 50-link spatial chain, 20 spheres: one Newton iteration;
- ``plan scenes/iiwa_pose.toml`` (a wall half-space, a cabinet box and a pipe capsule;
  a pose goal): ``seconds_per_iteration`` (issue 17's target: <= 150 us);
- the box cell: one Newton iteration and one step check (issue 17 sets no target for
  these).

The controller's tick in the same box cell (``cell_scene``) is timed by
``bench_controller.py``, compiled against the Python tick.

Usage: ``python benchmarks/bench_spatial.py [--repeat 2000] [--profile]``. Prints
markdown tables of medians with the machine and versions; ``--profile`` adds the top
functions of the iiwa14 Newton iteration by own time (cProfile).
"""

from __future__ import annotations

# isort: off
import one_core  # first: one BLAS thread before numpy; benchmarks/ importable
# isort: on

import argparse
import cProfile
import io
import pstats
import sys
from pathlib import Path

import numpy as np
from bench_planar import (
    RHO0,
    RHO1,
    median_us,
    seconds_per_iteration,
    time_iteration,
    with_backend,
)

from newtonapf.defaults import default_k_rep
from newtonapf.fields import (
    Barrier,
    Field,
    JointLimitRepulsion,
    ObstacleRepulsion,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.coal_obstacles import Boxes
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics.chain import spatial_chain
from newtonapf.kinematics.pinocchio_robot import PinocchioRobot
from newtonapf.problem import Problem
from newtonapf.robots import load_robot
from newtonapf.solver.newton import newton_step
from newtonapf.solver.run import default_damping

SELF_RHO0, SELF_RHO1 = 0.01, 0.05
"""Self-collision forbidden and influence distances [m]."""
JL_RHO0, JL_RHO1 = 0.0, 0.15
"""Joint-limit forbidden and influence distances [rad]."""
PROFILE = "paper_c1"
K_ATT = 1.0


def fields_for(robot: PinocchioRobot) -> list[Field]:
    """Repulsion fields as ``scene.build.build_problem`` makes them, default gains."""
    fields: list[Field] = [
        ObstacleRepulsion(Barrier(RHO0, RHO1, default_k_rep(K_ATT, RHO0, RHO1), PROFILE)),
        SelfCollisionRepulsion(Barrier(
            SELF_RHO0, SELF_RHO1, default_k_rep(K_ATT, SELF_RHO0, SELF_RHO1), PROFILE,
            name="field.self_collision",
        )),
    ]
    if robot.has_limits:
        fields.append(JointLimitRepulsion(
            Barrier(JL_RHO0, JL_RHO1, default_k_rep(K_ATT, JL_RHO0, JL_RHO1), PROFILE,
                    name="field.joint_limits"),
            robot.lower, robot.upper,
        ))
    return fields


def near_spheres(robot: PinocchioRobot, q: np.ndarray, m: int, seed: int = 0) -> Spheres:
    """m seeded spheres 4-12 cm outside random link capsules at ``q``, none within rho0 + 1 cm.

    Args:
        robot: The robot.
        q: (nq,) configuration the spheres are placed around [rad].
        m: Number of spheres.
        seed: Random seed.
    """
    rng = np.random.default_rng(seed)
    st = robot.state(q)
    centers, radii = np.zeros((0, 3)), np.zeros(0)
    while centers.shape[0] < m:
        links = rng.integers(0, robot.n_links, m)
        t = rng.uniform(0.0, 1.0, m)
        base = st.seg_a[links] + t[:, None] * (st.seg_b[links] - st.seg_a[links])
        u = rng.normal(size=(m, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        r = rng.uniform(0.03, 0.06, m)
        gap = rng.uniform(0.04, 0.12, m)
        cand = base + (robot.radii[links] + r + gap)[:, None] * u
        # Keep the start clear of every forbidden zone, not just of the chosen link's.
        rho = Spheres(cand, r).distances(st.seg_a, st.seg_b, robot.radii).min(axis=0)
        keep = rho > RHO0 + 0.01
        centers = np.concatenate((centers, cand[keep]))[:m]
        radii = np.concatenate((radii, r[keep]))[:m]
    return Spheres(centers, radii)


def problem_for(robot: PinocchioRobot, q: np.ndarray, m: int, seed: int = 0) -> Problem:
    """The robot among m spheres near it, goal 0.3 m from its end effector."""
    world = World(robot, [near_spheres(robot, q, m, seed)])
    goal = robot.state(q).p_world_ee + np.array([0.2, 0.2, -0.1])
    problem = Problem(robot, world, PositionAttraction(goal, K_ATT), fields_for(robot),
                      rho0=RHO0, self_rho0=SELF_RHO0)
    problem.check_start(q)  # raises inside any forbidden zone or joint-limit band
    return problem


def box_cell(robot: PinocchioRobot, q: np.ndarray, seed: int = 0) -> Boxes:
    """A table box under the arm at ``q`` and 4 seeded box fixtures near its links.

    Args:
        robot: The robot.
        q: (nq,) configuration the boxes are placed around [rad].
        seed: Random seed.
    """
    rng = np.random.default_rng(seed)
    st = robot.state(q)
    low = float(min(st.seg_a[:, 2].min(), st.seg_b[:, 2].min()) - robot.radii.max())
    ee = st.p_world_ee
    centers = [[ee[0], ee[1], low - 0.06 - 0.02]]
    halves = [[0.6, 0.6, 0.02]]
    rots = [np.eye(3)]
    while len(centers) < 5:
        i = rng.integers(robot.n_links)
        base = st.seg_a[i] + rng.uniform() * (st.seg_b[i] - st.seg_a[i])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        h = rng.uniform(0.03, 0.1, 3)
        angle = rng.uniform(-np.pi, np.pi)
        rot = np.array([[np.cos(angle), -np.sin(angle), 0.0],
                        [np.sin(angle), np.cos(angle), 0.0], [0.0, 0.0, 1.0]])
        c = base + (robot.radii[i] + np.linalg.norm(h) + rng.uniform(0.04, 0.12)) * u
        one = Boxes([c], [h], [rot], exact_margin=np.inf)
        rho = one.distances(st.seg_a, st.seg_b, robot.radii)
        if rho.min() > RHO0 + 0.01 and rho[i, 0] < RHO1:
            centers.append(c)
            halves.append(h)
            rots.append(rot)
    return Boxes(np.array(centers), np.array(halves), np.array(rots))


def cases() -> dict[str, tuple[Problem, np.ndarray]]:
    """The benchmarked scenes by name: (problem, start configuration)."""
    iiwa = load_robot("iiwa14")
    q_iiwa = np.array([0.3, 0.6, -0.2, -1.2, 0.4, 0.8, 0.1])
    panda = load_robot("panda")
    q_panda = np.array([0.2, -0.3, 0.1, -2.0, 0.1, 1.8, 0.6])
    chain = spatial_chain(50)
    q_chain = np.full(50, 0.06)
    world = World(iiwa, [box_cell(iiwa, q_iiwa)])
    goal = iiwa.state(q_iiwa).p_world_ee + np.array([0.2, 0.2, -0.1])
    cell = Problem(iiwa, world, PositionAttraction(goal, K_ATT), fields_for(iiwa), rho0=RHO0,
                   self_rho0=SELF_RHO0)
    cell.check_start(q_iiwa)
    return {
        "iiwa14": (problem_for(iiwa, q_iiwa, 10), q_iiwa),
        "panda": (problem_for(panda, q_panda, 10), q_panda),
        "chain 50": (problem_for(chain, q_chain, 20), q_chain),
        "iiwa14 box cell": (cell, q_iiwa),
    }


def phase_times(problem: Problem, q: np.ndarray, repeat: int) -> dict[str, float]:
    """Median times [us] of the parts of one Newton iteration, each timed on its own."""
    damping = default_damping("safeguarded")
    ev = problem.evaluate(q)
    model = problem.model(ev)
    return {
        "robot.state (forward kinematics)": median_us(lambda: problem.robot.state(q), repeat),
        "evaluate (state + distances + potential)": median_us(
            lambda: problem.evaluate(q), repeat),
        "model (field terms + assembly)": median_us(lambda: problem.model(ev), repeat),
        "newton_step (damping + solve)": median_us(lambda: newton_step(model, damping), repeat),
    }


def profile_newton(problem: Problem, q: np.ndarray, n: int = 20000, top: int = 10) -> str:
    """The ``top`` functions of ``n`` Newton iterations by own time, with their share."""
    damping = default_damping("safeguarded")
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(n):
        newton_step(problem.model(problem.evaluate(q)), damping)
    prof.disable()
    stats = pstats.Stats(prof, stream=io.StringIO()).stats
    total = sum(v[2] for v in stats.values())
    calls = sum(v[1] for v in stats.values())
    rows = sorted(stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    lines = [f"Top {top} functions by own time over {n} iterations (cProfile: "
             f"{calls / n:.0f} calls and {1e6 * total / n:.0f} us per iteration under the "
             "profiler):\n",
             "| function | calls/it | tottime/it [us] | share |", "|---|---|---|---|"]
    for (path, line, func), (_, ncalls, tt, _, _) in rows:
        where = f"{Path(path).name}:{line}({func})" if line else func
        lines.append(f"| `{where}` | {ncalls / n:.1f} | {1e6 * tt / n:.2f} | "
                     f"{100 * tt / total:.1f}% |")
    by_file: dict[str, float] = {}
    for (path, line, _), v in stats.items():
        key = Path(path).name if line else "C functions (numpy, pinocchio, coal, builtins)"
        by_file[key] = by_file.get(key, 0.0) + v[2]
    lines += ["\nOwn time by file:\n", "| file | share |", "|---|---|"]
    for key, tt in sorted(by_file.items(), key=lambda kv: kv[1], reverse=True)[:top]:
        lines.append(f"| {key} | {100 * tt / total:.1f}% |")
    return "\n".join(lines)


TARGETS = {
    "iiwa14, 10 spheres, self-collision, limits: one Newton iteration [us]": 40.0,
    "plan scenes/iiwa_spheres.toml: seconds_per_iteration [us]": 150.0,
    "50-link spatial chain, 20 spheres: one Newton iteration [us]": 150.0,
    "plan scenes/iiwa_pose.toml (box, half-space, capsule): seconds_per_iteration [us]": 150.0,
    "iiwa14 box cell (table + 4 boxes): one Newton iteration [us]": None,
    "iiwa14 box cell (table + 4 boxes): step check [us]": None,
}


def target_rows(scenes: dict, repeat: int):
    """(case, compiled [us], reference [us], note) for each row of the target table."""
    from importlib.resources import files

    from newtonapf.scene.load import load_scene

    keys = list(TARGETS)
    for key, name in ((keys[0], "iiwa14"), (keys[2], "chain 50")):
        problem, q = scenes[name]
        fast = time_iteration(with_backend(problem, "numba"), q, repeat)
        ref = time_iteration(with_backend(problem, "numpy"), q, repeat)
        yield key, fast["newton"], ref["newton"], f"{fast['rows']} H rows"
    for key, name in ((keys[1], "iiwa_spheres"), (keys[3], "iiwa_pose")):
        sc = load_scene(files("newtonapf") / "scenes" / f"{name}.toml")
        row = []
        for backend in ("numba", "numpy"):
            t, r = seconds_per_iteration(with_backend(sc.problem, backend), sc.q0,
                                         sc.settings)
            row.append(1e6 * t)
        yield key, row[0], row[1], f"{r.iterations} it, {r.reason}"
    problem, q = scenes["iiwa14 box cell"]
    fast = time_iteration(with_backend(problem, "numba"), q, repeat)
    ref = time_iteration(with_backend(problem, "numpy"), q, repeat)
    yield keys[4], fast["newton"], ref["newton"], (
        f"{fast['obstacle']} box pairs within rho1, {fast['rows']} H rows")
    yield keys[5], fast["check"], ref["check"], "a step of 2 cm motion bound"


def cell_scene() -> dict:
    """The iiwa14 at home in a box cell (a table and 4 fixtures), as a scene table."""
    from newtonapf.scene import scene_from_dict

    base = {"robot": {"type": "urdf", "model": "iiwa14", "q0": "home"},
            "goal": {"position": [0.5, 0.3, 0.5]}}
    sc = scene_from_dict(base)
    boxes = box_cell(sc.problem.robot, sc.q0, seed=3)
    entries = []
    for c, h, r in zip(boxes.centers, boxes.half_extents, boxes.rotations, strict=True):
        angle = float(np.arctan2(r[1, 0], r[0, 0]))  # a rotation about z
        entries.append({"type": "box", "center": c.tolist(), "size": (2 * h).tolist(),
                        "orientation": [np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]})
    return {**base, "obstacles": entries}


def main(argv: list[str] | None = None) -> int:
    """Print the table (and the profile)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=2000)
    p.add_argument("--profile", action="store_true", help="profile the iiwa14 iteration")
    args = p.parse_args(argv)
    print(one_core.versions_line())
    scenes = cases()
    print("Issue 6 and 17 targets, both backends in this run (medians; ratio = NumPy reference / "
          "compiled):\n")
    print("| case | compiled | NumPy reference | ratio | target | |")
    print("|---|---|---|---|---|---|")
    for case, fast, ref, note in target_rows(scenes, args.repeat):
        target = "-" if TARGETS[case] is None else f"<= {TARGETS[case]:g}"
        print(f"| {case} | {fast:.1f} | {ref:.1f} | {ref / fast:.1f}x | {target} | {note} |")
        sys.stdout.flush()
    print("\nDefault backend. Medians of one iteration [us]; ratio = Newton / gradient, "
          "same run. Active: obstacle + self pairs within rho1, joints within the limit band.\n")
    print("| robot | joints | capsules | spheres | active pairs | active joints | H rows "
          "| Newton [us] | gradient [us] | ratio | step check [us] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, (problem, q) in scenes.items():
        r = time_iteration(problem, q, args.repeat)
        print(f"| {name} | {r['nq']} | {r['links']} | {r['m']} | "
              f"{r['obstacle']} + {r['self']} | {r['joints']} | {r['rows']} | "
              f"{r['newton']:.1f} | {r['gradient']:.1f} | {r['newton'] / r['gradient']:.2f} | "
              f"{r['check']:.1f} |")
        sys.stdout.flush()
    if args.profile:
        problem, q = scenes["iiwa14"]
        print("\niiwa14, parts of one Newton iteration timed alone (medians):\n")
        print("| part | [us] |\n|---|---|")
        for part, us in phase_times(problem, q, args.repeat).items():
            print(f"| {part} | {us:.1f} |")
        print()
        print(profile_newton(problem, q))
    return 0


if __name__ == "__main__":
    sys.exit(main())
