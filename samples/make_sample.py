"""Build the demo solid, samples/shelf_bracket.step: an L-shaped shelf bracket with a gusset, bolt
holes and rounded edges, 500 x 120 x 420 mm, about 2.5 times a 200 mm printer.

Run: .venv/bin/python samples/make_sample.py (the .step is committed; this records how it was made)."""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from ChopperWorkbench.cad.freecad import ensure_freecad  # noqa: E402

App = ensure_freecad()
import Part  # noqa: E402

V = App.Vector


def shelf_bracket():
    base = Part.makeBox(500, 120, 30)                           # the arm under the shelf
    upright = Part.makeBox(30, 120, 420)                        # the leg against the wall
    gusset = Part.Face(Part.makePolygon([V(30, 45, 30), V(420, 45, 30), V(30, 45, 380),
                                         V(30, 45, 30)])).extrude(V(0, 30, 0))
    body = base.fuse([upright, gusset]).removeSplitter()
    body = body.makeFillet(12, [e for e in body.Edges
                                if abs(e.Length - 120) < 1e-6 and e.BoundBox.XMin > 100])
    for x in (120, 260, 400):                                   # bolt holes through the arm
        body = body.cut(Part.makeCylinder(6.5, 40, V(x, 60, -5)))
    for z in (120, 300):                                        # and through the leg
        body = body.cut(Part.makeCylinder(6.5, 40, V(-5, 60, z), V(1, 0, 0)))
    lightening = Part.makeCylinder(45, 40, V(140, 40, 140), V(0, 1, 0))
    return body.cut(lightening).removeSplitter()


if __name__ == "__main__":
    solid = shelf_bracket()
    assert solid.isValid() and len(solid.Solids) == 1, "the sample must be one valid solid"
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "shelf_bracket.step")
    from ChopperWorkbench.cad.export import write_step
    write_step(solid, "shelf_bracket", path)      # its product named, as FreeCAD then labels it
    box = solid.BoundBox
    print(f"{path}: {box.XLength:.0f} x {box.YLength:.0f} x {box.ZLength:.0f} mm, "
          f"{len(solid.Faces)} faces, {solid.Volume:.0f} mm³")
