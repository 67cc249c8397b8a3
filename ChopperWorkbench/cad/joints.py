"""Connector solids as OCC shapes, from the dimensions of core.joints (connector frame: the cut
plane is z = 0, the axis +z, a pentagon's corner on +x, a key along x)."""

import functools

import FreeCAD as App
import Part

from ..core import joints as core_joints


def polygon(prism, z, inset=0.0):
    """Closed wire of a prism's cross-section at height z, its sides moved in by ``inset``."""
    points = [App.Vector(x, y, z) for x, y in prism.outline(inset)]
    return Part.makePolygon(points + points[:1])


def solid(prism):
    """The OCC solid of a core.joints.Prism (the caller's own copy: a connector edit places the
    same few prisms on every piece again, and a copy costs a sixth of a loft)."""
    return _made(prism).copy()


@functools.lru_cache(maxsize=256)
def _made(prism):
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


def measure(inner, outer, placement, size):
    """Gaps (mm) measured on the B-rep between a peg, key or pin and the socket, groove or hole
    it goes into, and the thinnest wall round that: ``inner`` the shape carrying the peg or key
    (or the pin itself), ``outer`` the piece it goes into, ``placement`` the connector's,
    ``size`` its core.joints.Size. Returns {"side": [gap per side], "bottom": gap, "wall": mm}.
    A face belongs to the joint when it lies on the surface of the connector's own solid (the
    peg's, or the socket's cut): faces of the piece nearby, another connector's among them,
    are the walls round it, not its sides."""
    to_local = placement.inverse()
    inner, outer = inner.copy(), outer.copy()
    inner.transformShape(to_local.toMatrix())
    outer.transformShape(to_local.toMatrix())
    # their boundaries (a shell: a solid is at distance 0 from a point inside it)
    body = solid(core_joints.body(size)).Shells[0]
    cavity = solid(core_joints.tools(size, "above" if size.kind == "dowel" else "female")[1][0])
    cavity = cavity.Shells[0]
    space = cavity.BoundBox
    space.enlarge(max(3 * size.wall, 5.0))

    def on(shape, face):
        return (face.BoundBox.intersect(space)
                and shape.distToShape(Part.Vertex(_point_on(face)))[0] < 1e-5)

    axis = App.Vector(0, 0, 1)
    pocket = [f for f in outer.Faces if on(cavity, f) and not _on_cut_plane(f)]
    inner_faces = inner.Faces if size.kind == "dowel" else \
        [f for f in inner.Faces if on(body, f) and not _on_cut_plane(f)]
    side = []
    for f in inner_faces:
        if _planar(f) and abs(f.Surface.Axis.dot(axis)) < 1e-6:        # a prism's side
            parallel = [g for g in pocket if _planar(g)
                        and abs(abs(g.Surface.Axis.dot(f.Surface.Axis)) - 1) < 1e-6]
            side.append(min(f.distToShape(g)[0] for g in parallel))
        elif not _planar(f) and f.Surface.TypeId == "Part::GeomCylinder":   # a pin's side
            curved = [g for g in pocket if g.Surface.TypeId == "Part::GeomCylinder"]
            side += [min(f.distToShape(g)[0] for g in curved)] if curved else []
    ends = [f for f in inner_faces if _planar(f) and abs(abs(f.Surface.Axis.dot(axis)) - 1) < 1e-6
            and f.CenterOfMass.z > 0]
    floors = [g for g in pocket if _planar(g) and abs(abs(g.Surface.Axis.dot(axis)) - 1) < 1e-6]
    bottom = min(f.distToShape(g)[0] for f in ends for g in floors)
    rest = [g for g in outer.Faces if g.BoundBox.intersect(space) and not _on_cut_plane(g)
            and not any(g.isSame(p) for p in pocket)]
    wall = Part.Compound(pocket).distToShape(Part.Compound(rest))[0] if rest else float("inf")
    return {"side": side, "bottom": bottom, "wall": wall}


def _point_on(face):
    """A point of the face: its centre of mass if planar (inside for the convex faces of a
    joint), else the middle of its parameter range."""
    if _planar(face):
        return face.CenterOfMass
    u0, u1, v0, v1 = face.ParameterRange
    return face.valueAt(0.5 * (u0 + u1), 0.5 * (v0 + v1))


def _on_cut_plane(face):
    box = face.BoundBox
    return _planar(face) and abs(box.ZMin) < 1e-6 and abs(box.ZMax) < 1e-6


def _planar(face):
    return face.Surface.TypeId == "Part::GeomPlane"
