"""Connector solids as plain dimensions, the one place their sizes are worked out: pentagonal
pegs and their sockets, dowel pins and their holes, and the envelopes that check a socket's walls.
The CAD side makes them OCC solids (cad/joints.py), the mesh side manifolds (core/meshcut.py).

Every solid is given in the connector's own frame: the cut plane is z = 0, the axis is +z (from
the male piece into the female), and a pentagon has one corner on +x."""

import math
from dataclasses import dataclass

APOTHEM = math.cos(math.pi / 5)      # apothem / circumradius of a regular pentagon
PENTAGON_AREA = 2.5 * math.sin(2 * math.pi / 5)   # area / circumradius²
# Tools reach this far past the cut plane on the side they do not shape, so that no boolean
# meets a face lying exactly in the plane.
OVERLAP_MM = 0.5
# Envelopes start this far off the plane, where the piece's face itself lies.
OFF_PLANE_MM = 1e-3


@dataclass(frozen=True)
class Prism:
    """A prism from z0 to z1 over a regular polygon of ``sides`` (0: a circle), circumradius
    ``radius``; ``chamfer`` bevels the edges of the z1 end (and of the z0 end when
    ``both_ends``): the apothem shrinks by ``chamfer`` over the last ``chamfer`` of height."""
    sides: int
    radius: float
    z0: float
    z1: float
    chamfer: float = 0.0
    both_ends: bool = False

    @property
    def apothem(self):
        return self.radius * (APOTHEM if self.sides == 5 else 1.0)


def _chamfer(chamfer, radius, height):
    return max(0.0, min(chamfer, 0.5 * radius * APOTHEM, 0.5 * height))


def peg(radius, length, chamfer, base=-OVERLAP_MM):
    """The peg, from ``base`` (inside the male piece) to ``length`` beyond the cut plane."""
    return Prism(5, radius, base, length, _chamfer(chamfer, radius, length))


def socket(radius, length, clearance, depth_clearance):
    """The hole a peg goes into: every side ``clearance`` further out (its circumradius grows by
    clearance / apothem), ``depth_clearance`` deeper than the peg is long."""
    return Prism(5, radius + clearance / APOTHEM, -OVERLAP_MM, length + depth_clearance)


def socket_envelope(radius, length, clearance, depth_clearance, wall):
    """The socket grown by ``wall`` on its sides and bottom: it must lie in the female piece."""
    return Prism(5, radius + (clearance + wall) / APOTHEM, OFF_PLANE_MM,
                 length + depth_clearance + wall)


def peg_root(radius, wall):
    """The slab under the peg's footprint in the male piece: it must be material."""
    return Prism(5, radius, -wall, -OFF_PLANE_MM)


def pin(radius, length, chamfer):
    """A dowel pin reaching ``length`` into each piece, both ends chamfered."""
    return Prism(0, radius, -length, length, _chamfer(chamfer, radius, length), both_ends=True)


def hole(radius, length, clearance, depth_clearance):
    """The hole for a pin through both pieces: ``clearance`` wider, ``depth_clearance`` deeper
    at each end."""
    reach = length + depth_clearance
    return Prism(0, radius + clearance, -reach, reach)


def hole_envelope(radius, length, clearance, depth_clearance, wall, side):
    """One piece's half of a dowel hole grown by ``wall``: side +1 above the plane, −1 below."""
    reach = length + depth_clearance + wall
    r = radius + clearance + wall
    return Prism(0, r, OFF_PLANE_MM, reach) if side > 0 else Prism(0, r, -reach, -OFF_PLANE_MM)


@dataclass(frozen=True)
class Size:
    """A connector's dimensions, mm."""
    kind: str               # "pentagon" | "dowel"
    radius: float
    length: float
    clearance: float
    depth_clearance: float
    chamfer: float
    wall: float


def tools(size, role):
    """What a piece does with a connector: role "male", "female" (pentagon) or "below", "above"
    (dowel). Returns (fuse [Prism], cut [Prism], check Prism that must be inside the piece's
    material before the booleans, what the check guards)."""
    r, length, c, dc, wall = size.radius, size.length, size.clearance, size.depth_clearance, size.wall
    if size.kind == "dowel":
        side = 1 if role == "above" else -1
        return [], [hole(r, length, c, dc)], hole_envelope(r, length, c, dc, wall, side), "hole"
    if role == "male":
        return [peg(r, length, size.chamfer)], [], peg_root(r, wall), "peg footprint"
    return [], [socket(r, length, c, dc)], socket_envelope(r, length, c, dc, wall), "socket"


def volume_change(size):
    """Volume (mm³) a connector adds to the two pieces it joins: the peg beyond the plane less
    its socket; for a dowel, less both holes (the pin is a piece of its own)."""
    r, length, c, dc = size.radius, size.length, size.clearance, size.depth_clearance
    if size.kind == "dowel":
        return -math.pi * (r + c) ** 2 * 2 * (length + dc)
    p = peg(r, length, size.chamfer, base=0.0)
    top = r - p.chamfer / APOTHEM
    a, b = PENTAGON_AREA * r * r, PENTAGON_AREA * top * top
    peg_volume = a * (length - p.chamfer) + p.chamfer / 3 * (a + b + math.sqrt(a * b))
    return peg_volume - PENTAGON_AREA * (r + c / APOTHEM) ** 2 * (length + dc)
