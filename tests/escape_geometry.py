"""An independent judge of arm/sphere clearances for the escape-oracle and family tests.

Forward kinematics and geometry placements by pinocchio on a model read afresh from the
URDF (``updateGeometryPlacements``), every collision cylinder as the capsule of the same
axis and radius (``coal.Capsule(r, 2 halfLength)``: the project's convention), and
distances by coal. Nothing here is the oracle's code (its own capsule reading and
closed-form distances) nor newtonapf's World.
"""

from __future__ import annotations

import math

import numpy as np


class CoalArm:
    """A shipped arm's capsules in coal.

    Args:
        name: ``"panda"`` or ``"iiwa14"``.
    """

    def __init__(self, name: str) -> None:
        import coal
        import pinocchio as pin

        from newtonapf.robots import load_robot, urdf_path

        self._coal, self._pin = coal, pin
        self.name = name
        path = urdf_path(name)
        self.model = pin.buildModelFromUrdf(path)
        self.data = self.model.createData()
        self.gmodel = pin.buildGeomFromUrdf(self.model, path, pin.COLLISION)
        self.gdata = pin.GeometryData(self.gmodel)
        self.shapes = []
        for go in self.gmodel.geometryObjects:
            g = go.geometry
            if isinstance(g, coal.Cylinder):
                self.shapes.append(coal.Capsule(float(g.radius), 2.0 * float(g.halfLength)))
            else:
                self.shapes.append(g)
        # Self pairs as newtonapf checks them (its robot's list, not the oracle's).
        self.self_pairs = load_robot(name).self_pairs
        self._req = coal.DistanceRequest()
        self._res = coal.DistanceResult()

    def placements(self, q: np.ndarray) -> list:
        """coal transforms of every capsule at ``q``."""
        pin, coal = self._pin, self._coal
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float))
        pin.updateGeometryPlacements(self.model, self.data, self.gmodel, self.gdata)
        return [coal.Transform3s(np.array(m.rotation), np.array(m.translation))
                for m in self.gdata.oMg]

    def _distance(self, s1, t1, s2, t2) -> float:
        self._res.clear()
        return float(self._coal.distance(s1, t1, s2, t2, self._req, self._res))

    def sphere_gap(self, q: np.ndarray, center: np.ndarray, radius: float) -> float:
        """Least surface distance from a sphere to the arm's capsules at ``q`` [m]."""
        coal = self._coal
        ball = coal.Sphere(float(radius))
        tb = coal.Transform3s(np.eye(3), np.asarray(center, float))
        return min(self._distance(s, t, ball, tb)
                   for s, t in zip(self.shapes, self.placements(q), strict=True))

    def self_gap(self, q: np.ndarray) -> float:
        """Least surface distance over newtonapf's self pairs at ``q`` [m]."""
        tf = self.placements(q)
        return min((self._distance(self.shapes[i], tf[i], self.shapes[j], tf[j])
                    for i, j in self.self_pairs), default=math.inf)


def sphere_center(obstacle: dict, t: float) -> np.ndarray:
    """(3,) a constant-velocity sphere's centre at time ``t`` [s]."""
    return np.asarray(obstacle["center"], float) + t * np.asarray(obstacle["velocity"], float)
