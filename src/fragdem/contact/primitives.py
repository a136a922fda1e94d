"""Geometry of the analytic wall primitives other than the plane: the infinite cylinder of
LIGGGHTS fix wall/gran (primitive xcylinder, ycylinder, zcylinder), inlined into the plane-wall
pass of the pair kernel, the plane-wall candidates and the plane-wall loads.

A wall row of those kernels is a plane when its radius (column SHAPE_RADIUS of the shapes) is
0; otherwise it is a cylinder whose point is a point of its axis and whose normal is its unit
axis. The shape columns are those of :meth:`fragdem.walls.WallSet.shapes`.
"""
from __future__ import annotations

import math

from numba import njit

from .fastmath import CONTACT_FASTMATH

# the columns of the shapes array (WallSet.shapes): radius (0: a plane), side code, surface
# speed omega R about the axis, axial speed
SHAPE_RADIUS = 0
SHAPE_SIDE = 1
SHAPE_SURFACE_SPEED = 2
SHAPE_AXIAL_SPEED = 3
SHAPE_COLUMNS = 4
# side codes: touched from both sides (LIGGGHTS 3.8), from inside only, from outside only
SIDE_BOTH = 0.0
SIDE_INSIDE = -1.0
SIDE_OUTSIDE = 1.0


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def cylinder_contact(x, y, z, point_x, point_y, point_z, axis_x, axis_y, axis_z,
                     cylinder_radius, side, surface_speed, axial_speed):
    """Distance of a centre (x, y, z) to a cylinder surface on the side it touches, the unit
    contact normal (from the surface towards the centre) and the velocity of the surface at
    the contact point.

    With r the distance of the centre to the axis and u the unit radial direction: outside
    (r > radius with side both, always with side outside) the distance is r - radius and the
    normal u; inside it is radius - r and the normal -u (a one-sided cylinder gives a negative
    distance to a centre behind its surface, as a plane does). The surface velocity at the
    contact point radius u is omega axis x (radius u) + v_axial axis = surface_speed (axis x
    u) + axial_speed axis. A centre on the axis (r = 0) has no radial direction: it is given
    the distance ``cylinder_radius`` and a zero normal (it touches only a sphere larger than
    the cylinder)."""
    dx = x - point_x
    dy = y - point_y
    dz = z - point_z
    along = dx * axis_x + dy * axis_y + dz * axis_z
    radial_x = dx - along * axis_x
    radial_y = dy - along * axis_y
    radial_z = dz - along * axis_z
    radial_distance = math.sqrt(radial_x * radial_x + radial_y * radial_y
                                + radial_z * radial_z)
    if radial_distance == 0.0:
        return cylinder_radius, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    inverse = 1.0 / radial_distance
    unit_x = radial_x * inverse
    unit_y = radial_y * inverse
    unit_z = radial_z * inverse
    gap = radial_distance - cylinder_radius
    if side == SIDE_OUTSIDE or (side == SIDE_BOTH and gap > 0.0):
        distance = gap
        normal_x = unit_x
        normal_y = unit_y
        normal_z = unit_z
    else:
        distance = -gap
        normal_x = -unit_x
        normal_y = -unit_y
        normal_z = -unit_z
    # the tangential direction of the turning surface at the contact point, axis x u
    velocity_x = surface_speed * (axis_y * unit_z - axis_z * unit_y) + axial_speed * axis_x
    velocity_y = surface_speed * (axis_z * unit_x - axis_x * unit_z) + axial_speed * axis_y
    velocity_z = surface_speed * (axis_x * unit_y - axis_y * unit_x) + axial_speed * axis_z
    return distance, normal_x, normal_y, normal_z, velocity_x, velocity_y, velocity_z
