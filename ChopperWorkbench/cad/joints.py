"""Connector solids as OCC shapes, from the dimensions of core.joints (connector frame: the cut
plane is z = 0, the axis +z, a pentagon's corner on +x, a key along x)."""

import math

import FreeCAD as App
import Part



def polygon(prism, z, inset=0.0):
    """Closed wire of a prism's cross-section at height z, its sides moved in by ``inset``."""
    points = [App.Vector(x, y, z) for x, y in prism.outline(inset)]
    return Part.makePolygon(points + points[:1])


def solid(prism):
    """The OCC solid of a core.joints.Prism."""
    if prism.sides == 0:
        return _cylinder(prism)
    c = prism.chamfer
    if c <= 1e-6:
        return Part.Face(polygon(prism, prism.z0)).extrude(App.Vector(0, 0, prism.z1 - prism.z0))
    wires = [polygon(prism, prism.z0), polygon(prism, prism.z1 - c),
             polygon(prism, prism.z1, inset=c)]
    return Part.makeLoft(wires, True, True)


def _cylinder(prism):
    body = Part.makeCylinder(prism.radius, prism.z1 - prism.z0, App.Vector(0, 0, prism.z0))
    if prism.chamfer > 1e-6:
        ends = [e for e in body.Edges if e.Curve.TypeId == "Part::GeomCircle"
                and (prism.both_ends or abs(e.Vertexes[0].Point.z - prism.z1) < 1e-9)]
        body = body.makeChamfer(prism.chamfer, ends)
    return body


def placed(prism, placement):
    shape = solid(prism)
    shape.Placement = placement
    return shape


def measure(inner, outer, placement, radius, length):
    """Gaps (mm) measured on the B-rep between a peg (or pin) and the socket (or hole) it goes
    into, and the socket's thinnest wall: ``inner`` the shape carrying the peg (or the pin),
    ``outer`` the piece with the socket, ``placement`` the connector's, ``radius`` and
    ``length`` its size. Returns {"side": [gap per wall], "bottom": gap, "wall": mm}; the
    faces are told apart by where they lie in the connector's frame."""
    to_local = placement.inverse()
    inner, outer = inner.copy(), outer.copy()
    inner.transformShape(to_local.toMatrix())
    outer.transformShape(to_local.toMatrix())
    reach = 2 * radius

    def near(face):
        c = face.CenterOfMass
        return math.hypot(c.x, c.y) < reach and 1e-6 < c.z < length + reach

    axis = App.Vector(0, 0, 1)
    inner_faces = [f for f in inner.Faces if near(f)]
    outer_faces = [f for f in outer.Faces if near(f)]
    pocket = [f for f in outer_faces if _facing_axis(f, radius)]
    side = []
    for f in inner_faces:
        if _planar(f) and abs(f.Surface.Axis.dot(axis)) < 1e-6:        # a pentagon's side
            parallel = [g for g in pocket if _planar(g)
                        and abs(abs(g.Surface.Axis.dot(f.Surface.Axis)) - 1) < 1e-6]
            side.append(min(f.distToShape(g)[0] for g in parallel))
        elif not _planar(f):                                               # a pin's side
            curved = [g for g in pocket if not _planar(g)]
            side += [min(f.distToShape(g)[0] for g in curved)] if curved else []
    ends = [f for f in inner_faces if _planar(f) and abs(abs(f.Surface.Axis.dot(axis)) - 1) < 1e-6]
    floors = [g for g in pocket if _planar(g) and abs(abs(g.Surface.Axis.dot(axis)) - 1) < 1e-6]
    bottom = min(f.distToShape(g)[0] for f in ends for g in floors)
    rest = [g for g in outer.Faces if not any(g.isSame(p) for p in pocket)
            and not (_planar(g) and abs(g.CenterOfMass.z) < 1e-6)]      # nor the cut face
    wall = min(Part.Compound(pocket).distToShape(Part.Compound(rest))[0], float("inf")) \
        if rest else float("inf")
    return {"side": side, "bottom": bottom, "wall": wall}


def _planar(face):
    return face.Surface.TypeId == "Part::GeomPlane"


def _facing_axis(face, radius):
    """A face of the socket: within the socket's radius of the axis, above the plane."""
    box = face.BoundBox
    return (max(abs(box.XMin), abs(box.XMax), abs(box.YMin), abs(box.YMax)) < 1.5 * radius + 1
            and box.ZMin > -1e-6)
