#!/usr/bin/env python3
"""Render the README pictures of the demo chop with the real FreeCAD GUI under Xvfb.

    .venv/bin/python tools/render_images.py [out/demo/shelf_bracket.FCStd]

writes docs/images/demo_source.png, demo_pieces.png and demo_cuts.png (900x600, white).
FreeCAD runs with a throw-away HOME, so the user's own configuration is never read or written,
and the document is never saved (the clipped planes made for the cuts picture stay out of it).
"""

import sys
import tempfile
from pathlib import Path

import freecad_gui  # beside this script (run as a script, its folder is on sys.path)

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DOC = REPO / "out" / "demo" / "shelf_bracket.FCStd"
IMAGES = REPO / "docs" / "images"
NAMES = ("demo_source.png", "demo_pieces.png", "demo_cuts.png")
FREECAD = freecad_gui.FREECAD_CANDIDATES[0]  # named in the message when missing
TIMEOUT_S = 180
WIDTH, HEIGHT = 900, 600

# Runs inside FreeCAD's GUI; paths come in through the environment.
GUI_SCRIPT = r'''
import os, sys, traceback
import FreeCAD as App
import FreeCADGui as Gui
import Part

def kind(obj):
    return type(getattr(obj, "Proxy", None)).__name__

def draw():
    # saveImage renders offscreen, but the camera, fitAll and visibility changes only settle
    # after the event loop has run a few times.
    for _ in range(5):
        Gui.updateGui()

def camera(turn=0, tilt=0):
    """The isometric camera turned `turn` degrees about world Z and tilted `tilt` degrees
    about its own horizontal axis (positive: from lower down)."""
    view = Gui.ActiveDocument.ActiveView
    # FreeCAD 1.1 animates camera moves: a saveImage straight after one drew the
    # model from the front, as the animation had not run yet
    view.setAnimationEnabled(False)
    view.viewIsometric()
    return App.Rotation(App.Vector(0, 0, 1), turn).multiply(
        view.getCameraOrientation()).multiply(App.Rotation(App.Vector(1, 0, 0), tilt))

def shoot(name, visible, orientation=None):
    """Save the objects in `visible` alone, isometric unless told another camera orientation."""
    for obj in doc.Objects:
        if hasattr(obj, "ViewObject") and obj.ViewObject is not None:
            obj.ViewObject.Visibility = obj in visible
    view = Gui.ActiveDocument.ActiveView
    view.viewIsometric()
    if orientation is not None:
        view.setCameraOrientation(orientation)
    view.fitAll()
    draw()
    view.saveImage(os.path.join(os.environ["RENDER_OUT"], name), %(w)d, %(h)d, "White")

code = 1
try:
    doc = App.openDocument(os.environ["RENDER_DOC"])
    Gui.ActiveDocument.ActiveView.setAxisCross(False)
    pieces = [o for o in doc.Objects if kind(o) == "Piece"]
    planes = [o for o in doc.Objects if kind(o) == "CutPlane"]
    chop = next(o for o in doc.Objects if kind(o) == "Chop")
    source = chop.Source

    # Default grey makes a dull picture (and a PNG barely over 10 kB): a steel blue instead.
    source.ViewObject.ShapeColor = (0.55, 0.65, 0.8)
    shoot("demo_source.png", [source])

    # Exploded view: the workbench's own Chopper_Explode (a view-only offset per piece, along
    # the cut normals), so the picture shows what a user sees. Pegs stand on their pieces'
    # faces, sockets open in the faces they face.
    box = source.Shape.BoundBox
    from ChopperWorkbench.gui import explode
    for piece in pieces:
        piece.ViewObject.DisplayMode = "Flat Lines"
        piece.ViewObject.LineWidth = 1.5
    explode.set_exploded(chop, True)
    pins = [o for o in doc.Objects if kind(o) == "Connector" and o.Type == "Dowel"]
    shoot("demo_pieces.png", pieces + pins)
    explode.set_exploded(chop, False)

    # The cuts: a see-through source and red, half-transparent planes. A CutPlane is a square
    # sized for the whole model; each is clipped here to the box of the pieces it bounds (the
    # part of the BSP it splits), which shows where each cut really goes.
    source.ViewObject.ShapeColor = (0.75, 0.75, 0.75)  # grey: red planes stay red through it
    source.ViewObject.Transparency = 70
    shown = [source]
    for plane in planes:
        region = App.BoundBox()
        for piece in pieces:
            if plane in piece.Cuts:
                region.add(piece.Shape.BoundBox)
        if not region.isValid():  # a plane bounding no piece: show it over the whole model
            region = App.BoundBox(box)
        region.enlarge(0.03 * box.DiagonalLength)
        clip = Part.makeBox(region.XLength, region.YLength, region.ZLength,
                            App.Vector(region.XMin, region.YMin, region.ZMin))
        copy = doc.addObject("Part::Feature", plane.Name + "_clipped")
        copy.Shape = plane.Shape.common(clip)
        copy.ViewObject.ShapeColor = (0.9, 0.1, 0.1)
        copy.ViewObject.Transparency = 50
        shown.append(copy)
    # A plane seen edge-on is only a line (isometric shows one demo plane so). Take the camera
    # nearest to isometric from which every plane is at least ~17 degrees off edge-on
    # (|normal . view| >= 0.3), or else the one that shows the worst plane best.
    normals = [plane.Placement.Rotation.multVec(App.Vector(0, 0, 1)) for plane in planes]
    def worst(rotation):
        seen = rotation.multVec(App.Vector(0, 0, -1))
        return min([abs(n.dot(seen)) for n in normals] or [1.0])
    tries = sorted(((t, u) for t in range(-20, 21, 5) for u in range(-20, 21, 5)),
                   key=lambda tu: abs(tu[0]) + abs(tu[1]))
    views = [camera(*tu) for tu in tries]
    good = [i for i, v in enumerate(views) if worst(v) >= 0.3]
    pick = good[0] if good else max(range(len(views)), key=lambda i: worst(views[i]))
    App.Console.PrintMessage("cuts camera: turn %%d, tilt %%d, worst |n.d| %%.2f\n"
                             %% (tries[pick] + (worst(views[pick]),)))
    shoot("demo_cuts.png", shown, views[pick])
    code = 0
except Exception:
    traceback.print_exc()
sys.stdout.flush()
sys.stderr.flush()
# FreeCAD's own shutdown would ask whether to save the changed document.
os._exit(code)
''' % {"w": WIDTH, "h": HEIGHT}


def main(argv):
    doc = Path(argv[1] if len(argv) > 1 else DEFAULT_DOC).resolve()
    if not doc.exists():
        print("%s does not exist: run `make demo` first." % doc, file=sys.stderr)
        return 2
    if not all(freecad_gui.find_binaries()):
        print("needs xvfb-run and %s (apt-get install xvfb freecad-python3)" % FREECAD,
              file=sys.stderr)
        return 2
    IMAGES.mkdir(parents=True, exist_ok=True)
    for name in NAMES:
        (IMAGES / name).unlink(missing_ok=True)

    # The workbench's proxies need trimesh & co.: let FreeCAD's Python see the venv.
    site = REPO / ".venv" / "lib" / ("python%d.%d" % sys.version_info[:2]) / "site-packages"
    sys.path.insert(0, str(REPO))
    from ChopperWorkbench.cad.freecad import ensure_freecad
    version = (int(v) for v in ensure_freecad().Version()[:2])
    with tempfile.TemporaryDirectory(prefix="chopper_render_") as tmp:
        try:
            returncode, output, elapsed = freecad_gui.run(
                GUI_SCRIPT, tmp, args=("-M", str(REPO)), timeout=TIMEOUT_S,
                packages=(freecad_gui.dependency_packages(site, version) if site.is_dir()
                          else None),
                env={"RENDER_DOC": str(doc), "RENDER_OUT": str(IMAGES)})
        except TimeoutError as error:
            print(error.output[-3000:], "\nFreeCAD did not finish in %d s" % TIMEOUT_S,
                  file=sys.stderr)
            return 1

    bad = [n for n in NAMES if not (IMAGES / n).exists() or (IMAGES / n).stat().st_size <= 10_000]
    if returncode != 0 or bad:
        print(output[-3000:], file=sys.stderr)
        print("FreeCAD exit %s; missing or too small: %s" % (returncode, ", ".join(bad)),
              file=sys.stderr)
        return 1
    for line in output.splitlines():
        if line.startswith("cuts camera:"):
            print(line)
    for name in NAMES:
        print(IMAGES / name)
    print("rendered in %.1f s" % elapsed)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
