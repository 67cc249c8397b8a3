"""Connector solids as plain dimensions, the one place their sizes are worked out: pentagonal
pegs and their sockets, dowel pins and their holes, keys (thin-wall joints) and their grooves,
and the envelopes that check a socket's walls. The CAD side makes them OCC solids
(cad/joints.py), the mesh side manifolds (core/meshcut.py).

Every solid is given in the connector's own frame: the cut plane is z = 0, the axis is +z (from
the male piece into the female), a pentagon has one corner on +x and a key runs along x.

A key is for a wall too thin for the smallest peg: a short rectangular tongue standing on one
piece's cut face, along the wall, in a groove of the other. Its width is half its "radius" (the
half-length: a key is four widths long), it reaches half as far as a peg of that radius, and
the groove's side walls are MinWall, or the key's width where that is less: a thin wall is
split in thirds, groove wall, key (plus clearances), groove wall. Its length registers the
pieces along the wall, its width across it; being a rectangle, it also stops them turning."""

import math
from dataclasses import dataclass

import numpy as np

APOTHEM = math.cos(math.pi / 5)      # apothem / circumradius of a regular pentagon
KEY_HALF_WIDTH = 0.25               # a key's half-width / its half-length (its "radius")
KEY_REACH = 0.5                     # a key's height / the length of a peg of its radius
KEY_MIN_WALL = 0.5                  # the thinnest key is this × MinWall wide
CIRCLE_SEGMENTS = 48                # a circle's polygon where one is needed (meshes)
# Tools reach this far past the cut plane on the side they do not shape, so that no boolean
# meets a face lying exactly in the plane.
OVERLAP_MM = 0.5
# Envelopes start this far off the plane, where the piece's face itself lies.
OFF_PLANE_MM = 1e-3


@dataclass(frozen=True)
class Prism:
    """A prism from z0 to z1 over a regular polygon of ``sides`` (0: a circle), circumradius
    ``radius``, or (``half_width`` > 0) over a rectangle 2 radius long in x and 2 half_width wide
    in y; ``chamfer`` bevels the edges of the z1 end (and of the z0 end when ``both_ends``): every
    side moves in by ``chamfer`` over the last ``chamfer`` of height."""
    sides: int
    radius: float
    z0: float
    z1: float
    chamfer: float = 0.0
    both_ends: bool = False
    half_width: float = 0.0

    @property
    def apothem(self):
        """Distance from the axis to the nearest side."""
        if self.half_width:
            return min(self.radius, self.half_width)
        return self.radius * (math.cos(math.pi / self.sides) if self.sides else 1.0)

    def outline(self, inset=0.0):
        """(k, 2) corners, counter-clockwise, of the cross-section with every side moved in by
        ``inset``; a circle as its inscribed polygon of CIRCLE_SEGMENTS sides."""
        if self.half_width:
            a, b = self.radius - inset, self.half_width - inset
            return np.array([[a, b], [-a, b], [-a, -b], [a, -b]], float)
        sides = self.sides or CIRCLE_SEGMENTS
        r = self.radius - inset / math.cos(math.pi / sides) if self.sides else self.radius - inset
        angles = 2 * math.pi * np.arange(sides) / sides
        return r * np.column_stack([np.cos(angles), np.sin(angles)])

    def area(self, inset=0.0):
        x, y = self.outline(inset).T
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))

    def volume(self, z_from=None):
        """Volume from ``z_from`` (default z0; at most the first chamfer's top) to z1, exact: the
        area is quadratic in the inset, so a chamfer's slice is a prismatoid."""
        c = self.chamfer
        low = self.z0 if z_from is None else z_from
        bevel = c / 6 * (self.area() + 4 * self.area(c / 2) + self.area(c)) if c else 0.0
        straight = (self.z1 - c) - (low + (c if self.both_ends and z_from is None else 0.0))
        return self.area() * straight + bevel * (2 if self.both_ends and z_from is None else 1)


def _chamfer(chamfer, apothem, height):
    return max(0.0, min(chamfer, 0.5 * apothem, 0.5 * height))


def peg(radius, length, chamfer, base=-OVERLAP_MM):
    """The peg, from ``base`` (inside the male piece) to ``length`` beyond the cut plane."""
    return Prism(5, radius, base, length, _chamfer(chamfer, radius * APOTHEM, length))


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


def key(radius, length, chamfer, base=-OVERLAP_MM):
    """A key of half-length ``radius`` and height ``length``, from ``base`` (in the male piece)."""
    half_width = KEY_HALF_WIDTH * radius
    return Prism(4, radius, base, length, _chamfer(chamfer, half_width, length),
                 half_width=half_width)


def key_wall(radius, wall):
    """The groove's side walls for a key of half-length ``radius`` with MinWall ``wall``: the
    key's width where that is less (see the module's note)."""
    return min(wall, 2 * KEY_HALF_WIDTH * radius)


def groove(radius, length, clearance, depth_clearance, grow=0.0, z0=-OVERLAP_MM):
    """The slot a key goes into, ``clearance`` (+ ``grow``) wider on every side and
    ``depth_clearance`` (+ ``grow``) deeper."""
    return Prism(4, radius + clearance + grow, z0, length + depth_clearance + grow,
                 half_width=KEY_HALF_WIDTH * radius + clearance + grow)


def key_root(radius, wall):
    """The slab under a key's footprint in the male piece: it must be material."""
    return Prism(4, radius, -wall, -OFF_PLANE_MM, half_width=KEY_HALF_WIDTH * radius)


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
    kind: str               # "pentagon" | "dowel" | "key"
    radius: float
    length: float
    clearance: float
    depth_clearance: float
    chamfer: float
    wall: float


def body(size):
    """The solid a connector object shows: its peg or key from the cut plane, or its pin."""
    if size.kind == "dowel":
        return pin(size.radius, size.length, size.chamfer)
    make = key if size.kind == "key" else peg
    return make(size.radius, size.length, size.chamfer, base=0.0)


def tools(size, role):
    """What a piece does with a connector: role "male", "female" (pentagon, key) or "below",
    "above" (dowel). Returns (fuse [Prism], cut [Prism], check Prism that must be inside the piece's
    material before the booleans, what the check guards)."""
    r, length, c, dc, wall = size.radius, size.length, size.clearance, size.depth_clearance, size.wall
    if size.kind == "dowel":
        side = 1 if role == "above" else -1
        return [], [hole(r, length, c, dc)], hole_envelope(r, length, c, dc, wall, side), "hole"
    if size.kind == "key":
        wall = key_wall(r, wall)
        if role == "male":
            return [key(r, length, size.chamfer)], [], key_root(r, wall), "key footprint"
        return [], [groove(r, length, c, dc)], \
            groove(r, length, c, dc, grow=wall, z0=OFF_PLANE_MM), "groove"
    if role == "male":
        return [peg(r, length, size.chamfer)], [], peg_root(r, wall), "peg footprint"
    return [], [socket(r, length, c, dc)], socket_envelope(r, length, c, dc, wall), "socket"


def volume_change(size):
    """Volume (mm³) a connector adds to the two pieces it joins: the peg (or key) beyond the
    plane less its socket (or groove); for a dowel, less both holes (the pin is a piece of its
    own)."""
    r, length, c, dc = size.radius, size.length, size.clearance, size.depth_clearance
    if size.kind == "dowel":
        return -math.pi * (r + c) ** 2 * 2 * (length + dc)
    if size.kind == "key":
        return key(r, length, size.chamfer).volume(0.0) - groove(r, length, c, dc).volume(0.0)
    return peg(r, length, size.chamfer).volume(0.0) - socket(r, length, c, dc).volume(0.0)
