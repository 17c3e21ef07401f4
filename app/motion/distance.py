"""Exact 3-D signed distances with coal (the maintained fork of FCL, the library MoveIt
checks with) between the URDF's collision primitives: the one request set-up and the
one primitive-to-shape rule that the 3-D certificate (:mod:`app.motion.certify`) and the
SRDF generator (``robot/make_srdf.py``) share.
"""

from __future__ import annotations

import coal
import numpy as np

from app.motion.robot import CollisionPrimitive

GJK_TOLERANCE = 1e-12
"""coal 3.0.3's default GJK tolerance (1e-6) leaves cylinder distances up to 0.2
micrometres long (python-fcl 0.7, with its tolerance fixed, up to 0.1 mm): more than a
safety check may round. At 1e-12 they match the exact planar distance to 1e-10 m."""


def distance_request() -> coal.DistanceRequest:
    """A signed-distance request (negative = penetration depth, from EPA) with GJK run
    to GJK_TOLERANCE."""
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = GJK_TOLERANCE
    req.gjk_max_iterations = 1000
    return req


REQUEST = distance_request()
"""The request every distance query here makes (coal only reads it)."""


def primitive_shape(prim: CollisionPrimitive) -> coal.ShapeBase:
    """The coal shape of a URDF primitive, in the primitive's own frame (coal cylinders
    run along z, as URDF's do)."""
    if prim.kind == "sphere":
        return coal.Sphere(prim.size[0])
    if prim.kind == "cylinder":
        return coal.Cylinder(*prim.size)
    return coal.Box(*prim.size)


def transform(T: np.ndarray) -> coal.Transform3s:
    """coal's pose of a (4, 4) homogeneous transform."""
    return coal.Transform3s(T[:3, :3], T[:3, 3])


def signed_distance(
    a: coal.CollisionGeometry, T_a: np.ndarray, b: coal.CollisionGeometry, T_b: np.ndarray
) -> float:
    """Signed distance (m) of two shapes at world poses T_a, T_b (4, 4)."""
    # A fresh result every call: coal keeps the minimum over the calls a result has seen.
    return float(
        coal.distance(a, transform(T_a), b, transform(T_b), REQUEST, coal.DistanceResult())
    )
