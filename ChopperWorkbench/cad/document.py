"""Make the parametric result of a chop in a FreeCAD document: a Chop, its CutPlanes, its Pieces.

A failed or cancelled chop removes everything it added, so the document is left as it was."""

import dataclasses
import json
import time

import numpy as np

import FreeCAD as App

from ..core.part import prepare_mesh
from ..core.objectives import default_weights
from ..core.problem import AVOID_PENALTY, PREFER_PENALTY
from ..core.search import SearchSettings, search
from . import features, shapes


class ChopError(RuntimeError):
    """The chop could not be completed; the message says why."""


def is_mesh_object(obj):
    return obj.isDerivedFrom("Mesh::Feature")


def source_solid(obj):
    """The solid(s) of a document object that can be chopped, or ShapeError saying why not."""
    shape = getattr(obj, "Shape", None)
    if shape is None or shape.isNull():
        raise shapes.ShapeError(f"'{obj.Label}' has no shape to chop; select a solid")
    return shapes.validated_solid(shape, f"'{obj.Label}'")


def source_mesh(obj):
    """The closed mesh of a Mesh feature, repaired if it must be (the feature is not changed)."""
    from ..core import meshcut
    from . import meshes
    try:
        repaired, changes = meshcut.repair(meshes.to_trimesh(obj.Mesh))
        mesh = prepare_mesh(repaired.vertices, repaired.faces)
    except ValueError as error:
        raise shapes.ShapeError(f"'{obj.Label}': {error}") from None
    return mesh, changes


def plan_for(shape, settings, progress=None, should_stop=None, avoid=(), prefer=()):
    """Run the search on a tessellation of the solid. The printer is shrunk by the tessellation's
    chord error on each side, so that a piece that fits as a mesh also fits as a B-rep.
    ``avoid``/``prefer``: names of the shape's faces ("Face3") where seams should not / should go."""
    deflection = shapes.search_deflection(shape)
    vertices, faces, face_of = shapes.tessellate_faces(shape, deflection)
    mesh = prepare_mesh(vertices, faces)
    assert len(mesh.faces) == len(faces), "merging vertices must keep the triangles in order"
    margin = 2 * deflection
    printer = tuple(np.asarray(settings.printer, float) - margin)
    marks = seam_marks(shape, face_of, avoid, prefer)
    searched = dataclasses.replace(settings, printer=printer, face_penalty=marks)
    plan = search(mesh, searched, progress, should_stop)
    return plan, {"triangles": int(len(mesh.faces)), "deflection_mm": deflection}


def plan_for_mesh(mesh, settings, progress=None, should_stop=None):
    """Run the search on a closed mesh as it is: its pieces are cut from the same triangles, so
    the printer needs no margin beyond round-off."""
    margin = 1e-6 * float(np.linalg.norm(mesh.extents))
    searched = dataclasses.replace(settings,
                                   printer=tuple(np.asarray(settings.printer, float) - margin))
    plan = search(mesh, searched, progress, should_stop)
    return plan, {"triangles": int(len(mesh.faces)), "deflection_mm": 0.0}


def seam_marks(shape, face_of, avoid, prefer):
    """(m,) seam penalty per triangle from the marked B-rep faces, NaN where unmarked; None
    without marks."""
    if not avoid and not prefer:
        return None
    marks = np.full(len(face_of), np.nan)
    for names, penalty in ((prefer, PREFER_PENALTY), (avoid, AVOID_PENALTY)):
        for name in names:
            number = int(name[4:]) if name.startswith("Face") and name[4:].isdigit() else 0
            if not 1 <= number <= len(shape.Faces):
                raise shapes.ShapeError(f"no face '{name}' on the model (it has Face1 to "
                                        f"Face{len(shape.Faces)})")
            marks[face_of == number - 1] = penalty
    return marks


def build(doc, source_obj, plan, settings, avoid=(), prefer=()):
    """Add the Chop, its planes and its pieces for ``plan`` and recompute. Returns the Chop."""
    added = []
    try:
        chop = _add(doc, added, "App::FeaturePython", "Chop", features.Chop)
        chop.Label = f"{source_obj.Label} chopped"
        chop.Source = source_obj
        chop.PrinterX, chop.PrinterY, chop.PrinterZ = (float(v) for v in settings.printer)
        chop.BeamWidth = int(settings.beam_width)
        chop.PlaneSpacing = float(settings.plane_spacing)
        for name, prop in features.Chop.WEIGHTS.items():
            setattr(chop, prop, float(settings.weights.get(name, 0.0)))
        if settings.upright is not None:
            chop.Upright = App.Vector(*settings.upright)
        chop.AvoidSeams = [(source_obj, list(avoid))] if avoid else []
        chop.PreferSeams = [(source_obj, list(prefer))] if prefer else []
        chop.Plan = json.dumps(plan.to_dict())
        is_mesh = is_mesh_object(source_obj)
        box = source_obj.Mesh.BoundBox if is_mesh else source_obj.Shape.BoundBox
        size = 1.2 * box.DiagonalLength
        planes = []
        for k, cut in enumerate(plan.cuts):
            plane = _add(doc, added, "Part::FeaturePython", "CutPlane", features.CutPlane)
            plane.Label = f"Cut {k + 1}"
            plane.Chop, plane.Splits, plane.Size = chop, cut.part, size
            n = App.Vector(*cut.normal)
            plane.Placement = App.Placement(n * cut.offset, App.Rotation(features.Z, n))
            planes.append(plane)
        for number, leaf in enumerate(plan.leaves, 1):
            piece = (_add(doc, added, "Mesh::FeaturePython", "Piece", features.MeshPiece)
                     if is_mesh else
                     _add(doc, added, "Part::FeaturePython", "Piece", features.Piece))
            piece.Label = f"Piece {number}"
            path = plan.path(leaf)
            piece.Chop = chop
            piece.Cuts = [planes[k] for k, _ in path]
            piece.Sides = [side for _, side in path]
            if leaf in plan.print_frames:
                piece.SearchFrame = [float(v) for v in np.ravel(plan.print_frames[leaf])]
        doc.recompute()
        broken = [o.Label for o in added if "Invalid" in o.State or "Error" in o.State]
        if broken:
            raise ChopError(f"recompute failed for {', '.join(broken)}")
        return chop
    except BaseException:
        for obj in reversed(added):
            doc.removeObject(obj.Name)
        raise


def pieces_of(chop):
    """The chop's Piece objects in plan order."""
    found = [o for o in chop.InList if _is(o, features.Piece)]
    return sorted(found, key=lambda o: o.Name)


def planes_of(chop):
    found = [o for o in chop.InList if _is(o, features.CutPlane)]
    return sorted(found, key=lambda o: o.Name)


def chop_selected(doc, source_obj, settings=None, progress=None, should_stop=None):
    """Chop a document object with the given (default: 200 mm cube printer) settings. Returns the
    Chop; the source object is hidden in the GUI, never modified."""
    # Until connectors are built the pieces are glued: no room for connectors is needed.
    settings = settings or SearchSettings(printer=(200.0, 200.0, 200.0),
                                          weights=default_weights(connector=False))
    started = time.perf_counter()
    repaired = None
    if is_mesh_object(source_obj):
        mesh, changes = source_mesh(source_obj)
        plan, _ = plan_for_mesh(mesh, settings, progress, should_stop)
        if changes:  # the pieces are cut from a repaired copy; the user's mesh stays as it was
            from . import meshes
            App.Console.PrintWarning(f"Chopper: '{source_obj.Label}' repaired: "
                                     + "; ".join(changes) + "\n")
            repaired = doc.addObject("Mesh::Feature", "Repaired")
            repaired.Label = f"{source_obj.Label} (repaired)"
            repaired.Mesh = meshes.to_freecad(mesh)
    else:
        plan, _ = plan_for(source_solid(source_obj), settings, progress, should_stop)
    try:
        chop = build(doc, repaired or source_obj, plan, settings)
    except BaseException:
        if repaired is not None:
            doc.removeObject(repaired.Name)
        raise
    App.Console.PrintMessage(f"Chopper: {len(plan.leaves)} pieces in "
                             f"{time.perf_counter() - started:.1f} s\n")
    if App.GuiUp:
        for obj in (source_obj, repaired):
            if obj is not None:
                obj.ViewObject.Visibility = False
    return chop


def _add(doc, added, kind, name, proxy_class):
    obj = doc.addObject(kind, name)
    added.append(obj)
    proxy_class(obj)
    if App.GuiUp:
        from ..gui.view_providers import attach
        attach(obj)
    return obj


def _is(obj, proxy_class):
    proxy = getattr(obj, "Proxy", None)
    return isinstance(proxy, proxy_class)
