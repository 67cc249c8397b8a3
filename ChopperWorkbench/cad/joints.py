"""Connector solids as OCC shapes, from the dimensions of core.joints (connector frame: the cut
plane is z = 0, the axis +z, a pentagon's corner on +x)."""

import math

import FreeCAD as App
import Part

from ..core.joints import APOTHEM


def polygon(sides, radius, z):
    """Closed wire of a regular polygon at height z, one corner on +x."""
    points = [App.Vector(radius * math.cos(2 * math.pi * k / sides),
                         radius * math.sin(2 * math.pi * k / sides), z) for k in range(sides)]
    return Part.makePolygon(points + points[:1])


def solid(prism):
    """The OCC solid of a core.joints.Prism."""
    if prism.sides == 0:
        return _cylinder(prism)
    c = prism.chamfer
    if c <= 1e-6:
        return Part.Face(polygon(prism.sides, prism.radius, prism.z0)).extrude(
            App.Vector(0, 0, prism.z1 - prism.z0))
    top = prism.radius - c / APOTHEM
    wires = [polygon(prism.sides, prism.radius, prism.z0),
             polygon(prism.sides, prism.radius, prism.z1 - c), polygon(prism.sides, top, prism.z1)]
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
