"""Make the parametric result of a chop in a FreeCAD document: a Chop, its CutPlanes, its Pieces.

A failed or cancelled chop removes everything it added, so the document is left as it was."""

import dataclasses
import json
import logging
import time

import numpy as np
import trimesh

import FreeCAD as App

from ..core import connectors, joints as core_joints, meshcut
from ..core.connectors import ConnectorSettings
from ..core.part import prepare_mesh
from ..core.objectives import default_weights
from ..core.problem import AVOID_PENALTY, PREFER_PENALTY
from ..core.search import SearchSettings, search
from . import features, shapes, views

logger = logging.getLogger(__name__)


class ChopError(RuntimeError):
    """The chop could not be completed; the message says why."""


def is_mesh_object(obj):
    return obj.isDerivedFrom("Mesh::Feature")


def source_solid(obj):
    """The solid(s) of a document object that can be chopped, where the 3D view shows it (an
    App::Link's, a Body's in a placed App::Part: features.source_shape), or ShapeError saying
    why not."""
    try:
        shape = features.source_shape(obj)
    except Exception:       # Part.getShape: no shape at all (a group, a spreadsheet …)
        shape = None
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


def plan_for(shape, settings, progress=None, should_stop=None, avoid=(), prefer=(),
             should_hurry=None):
    """Run the search on a tessellation of the solid. The printer is shrunk by the tessellation's
    chord error on each side, so that a piece that fits as a mesh also fits as a B-rep.
    ``avoid``/``prefer``: names of the shape's faces ("Face3") where seams should not / should go;
    ``should_hurry``: see core.search.search. Returns (plan, info, the mesh searched)."""
    mesh, searched, info = search_input(shape, settings, avoid, prefer)
    return search(mesh, searched, progress, should_stop, should_hurry), info, mesh


def search_input(shape, settings, avoid=(), prefer=()):
    """(the mesh to search, the settings to search it with, info) for plan_for: the part that
    needs FreeCAD; the search itself reads only the mesh and the settings."""
    mesh, deflection, face_of, cracks = search_mesh(shape)
    printer = tuple(np.asarray(settings.printer, float) - 2 * deflection)
    marks = seam_marks(shape, face_of, avoid, prefer)
    searched = dataclasses.replace(settings, printer=printer, face_penalty=marks)
    return mesh, searched, {"triangles": int(len(mesh.faces)), "deflection_mm": deflection,
                            **({"tessellation_closed": cracks} if cracks else {})}


def search_mesh(shape):
    """(closed mesh, its distance from the solid at most (mm), (m,) B-rep face index of each
    triangle — -1 for a triangle closing a crack —, what was closed: "" or one line) of a
    solid. OCC's tessellation of a valid closed solid can leave cracks where two faces' meshes
    do not share their edge's points (NIST CTC-02: 2 slivers 0.8 mm long, 1e-4 mm wide, among
    45,000 triangles); the mesh is only the search's proxy (the pieces are cut from the solid),
    so cracks narrower than the chord error are closed, with a note, and wider holes refused."""
    deflection = shapes.search_deflection(shape)
    vertices, faces, face_of = shapes.tessellate_faces(shape, deflection)
    error = shapes.chord_error(shape, deflection)
    cracks = ""
    merged = trimesh.Trimesh(vertices, faces, process=True, validate=False)
    if not merged.is_watertight:
        allowed = max(error, max((e.Tolerance for e in shape.Edges), default=0.0))
        vertices, faces, cracks = close_cracks(merged, face_of, allowed)
        face_of = np.concatenate([face_of, np.full(len(faces) - len(face_of), -1, np.int64)])
    try:
        mesh = prepare_mesh(vertices, faces)
    except ValueError:      # its message speaks of a mesh to repair; this is the solid's
        raise shapes.ShapeError(
            "the search's tessellation of the solid has holes or non-manifold edges that "
            f"cannot be closed{shapes.check_summary(shape)}; check the solid with Part > Check "
            "geometry and fix the faces it names") from None
    assert len(mesh.faces) == len(faces), "merging vertices must keep the triangles in order"
    return mesh, error if shapes.has_curves(shape) else 0.0, face_of, cracks


def close_cracks(merged, face_of, allowed):
    """(vertices, faces with patches appended, the note) for a solid's tessellation ``merged``
    (vertices merged) with holes, ``face_of`` its triangles' B-rep faces; raises ShapeError when
    the holes are on average wider than ``allowed`` (the tessellation's chord error, or the
    shape's tolerance), which no crack between two faces' meshes is."""
    boundary = merged.edges_sorted[trimesh.grouping.group_rows(merged.edges_sorted,
                                                               require_count=1)]
    length = float(np.linalg.norm(np.subtract(*merged.vertices[boundary.T]), axis=1).sum())
    vertices = np.asarray(merged.vertices)
    faces, loops = meshcut.zip_cracks(vertices, merged.faces)
    added = faces[len(merged.faces):]
    area = float(trimesh.triangles.area(vertices[added]).sum())
    width = 2 * area / max(length, 1e-12)        # a crack is a sliver: two long sides
    if width > allowed:
        raise shapes.ShapeError(
            f"the search's tessellation of the solid has {len(loops)} hole(s) up to "
            f"{width:.3g} mm wide, more than its chord error ({allowed:.3g} mm): not a crack "
            "between faces; check the solid with Part > Check geometry and refine or fix it")
    sides = sorted({int(f) + 1 for f in face_of[np.isin(merged.faces, boundary).any(axis=1)]})
    note = (f"the search's tessellation of the solid had {len(loops)} crack(s) between the "
            f"meshes of Face{', Face'.join(map(str, sides[:4]))}{', …' if len(sides) > 4 else ''}"
            f" (about {width:.2g} mm wide), closed for the search; the pieces are cut from "
            "the solid itself")
    return vertices, faces, note


def plan_for_mesh(mesh, settings, progress=None, should_stop=None, should_hurry=None):
    """Run the search on a closed mesh as it is: its pieces are cut from the same triangles, so
    the printer needs no margin beyond round-off."""
    mesh, searched, info = mesh_search_input(mesh, settings)
    return search(mesh, searched, progress, should_stop, should_hurry), info, mesh


def mesh_search_input(mesh, settings):
    """(mesh, the settings to search it with, info) for plan_for_mesh."""
    margin = 1e-6 * float(np.linalg.norm(mesh.extents))
    searched = dataclasses.replace(settings,
                                   printer=tuple(np.asarray(settings.printer, float) - margin))
    return mesh, searched, {"triangles": int(len(mesh.faces)), "deflection_mm": 0.0}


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


def build(doc, source_obj, plan, settings, avoid=(), prefer=(), layout=None, joints=None,
          labels=True):
    """Add the Chop, its planes, its pieces and (``layout``: a core.connectors.Layout made with
    ConnectorSettings ``joints``) its connectors for ``plan``, and recompute. Connectors whose
    B-rep check fails are removed again and their components say why; ``labels``: the pieces'
    numbers debossed into their cut faces (the Chop's Labels). Returns the Chop."""
    added = []
    try:
        chop = _add(doc, added, "App::FeaturePython", "Chop", features.Chop)
        chop.Label = f"{source_obj.Label} chopped"
        chop.Source = source_obj
        chop.PrinterX, chop.PrinterY, chop.PrinterZ = (float(v) for v in settings.printer)
        chop.BeamWidth = int(settings.beam_width)
        chop.PlaneSpacing = float(settings.plane_spacing)
        chop.TimeLimit = float(settings.time_limit or 0.0)
        chop.OverhangAngle = float(settings.overhang_deg)
        chop.SearchStopped = plan.stopped
        for name, prop in features.Chop.WEIGHTS.items():
            setattr(chop, prop, float(settings.weights.get(name, 0.0)))
        if settings.upright is not None:
            chop.Upright = App.Vector(*settings.upright)
        chop.AvoidSeams = [(source_obj, list(avoid))] if avoid else []
        chop.PreferSeams = [(source_obj, list(prefer))] if prefer else []
        chop.Plan = json.dumps(plan.to_dict())
        chop.Labels = bool(labels)
        is_mesh = is_mesh_object(source_obj)
        shown = None if is_mesh else features.source_shape(source_obj)
        if not is_mesh:
            chop.BooleanFuzz = shapes.boolean_fuzz(shown)
        if joints is not None:
            _set_connector_settings(chop, joints)
        box = source_obj.Mesh.BoundBox if is_mesh else shown.BoundBox
        size = 1.2 * box.DiagonalLength
        prefix = _label_prefix(doc, chop, len(plan.cuts), len(plan.leaves))
        axes, limits = (np.empty((0, 3)), np.empty(0)) if is_mesh else shapes.snap_axes(shown)
        centre = (box.Center.x, box.Center.y, box.Center.z)
        planes = []
        for k, cut in enumerate(plan.cuts):
            plane = _add(doc, added, "Part::FeaturePython", "CutPlane", features.CutPlane)
            plane.Label = f"{prefix}Cut {k + 1}"
            plane.Chop, plane.Splits, plane.Size = chop, cut.part, size
            normal, offset = shapes.snapped_plane(cut.normal, cut.offset, axes, limits, centre)
            n = App.Vector(*normal)
            plane.Placement = App.Placement(n * offset, App.Rotation(features.Z, n))
            planes.append(plane)
        pieces = {}
        for number, leaf in enumerate(plan.leaves, 1):
            piece = pieces[leaf] = (_add(doc, added, "Mesh::FeaturePython", "Piece", features.MeshPiece)
                     if is_mesh else
                     _add(doc, added, "Part::FeaturePython", "Piece", features.Piece))
            piece.Label = f"{prefix}Piece {number}"
            path = plan.path(leaf)
            piece.Chop = chop
            piece.Cuts = [planes[k] for k, _ in path]
            piece.Sides = [side for _, side in path]
            if leaf in plan.print_frames:
                piece.SearchFrame = [float(v) for v in np.ravel(plan.print_frames[leaf])]
        if layout is None:
            _recompute(doc, added)
        else:
            _settle_connectors(doc, added, chop, layout, planes, pieces)
        return chop
    except BaseException:
        for obj in reversed(added):
            doc.removeObject(obj.Name)
        raise


def _label_prefix(doc, chop, cuts, pieces):
    """"" when the chop's planes and pieces can be labelled Cut 1…, Piece 1…, else the Chop's
    label and a space. Labels are unique in a document: a second chop's "Piece 1" would become
    "Piece 004", and its export files and assembly sheet would count on from the first chop."""
    wanted = ({f"Cut {k}" for k in range(1, cuts + 1)} | {f"Piece {k}" for k in range(1, pieces + 1)}
              | {"Connector 1"})
    taken = {o.Label for o in doc.Objects if o != chop}
    return f"{chop.Label} " if wanted & taken else ""


def _prefix_of(chop):
    """The label prefix _label_prefix gave the chop's objects (its connectors take it too)."""
    planes = planes_of(chop)
    return f"{chop.Label} " if planes and planes[0].Label.startswith(f"{chop.Label} ") else ""


def _recompute(doc, added):
    doc.recompute()
    broken = [o for o in added if "Invalid" in o.State or "Error" in o.State]
    if broken:
        raise ChopError("recompute failed for " + "; ".join(
            f"{o.Label} ({o.getStatusString()})" for o in broken))


def _sections_json(layout):
    return json.dumps([c.to_dict() for c in layout.components])


def _set_connector_settings(chop, joints):
    chop.ConnectorType = joints.kind.capitalize()
    chop.Circumradius, chop.MinCircumradius = joints.radius, joints.min_radius
    chop.ConnectorLength = joints.full_length
    chop.Clearance, chop.DepthClearance = joints.clearance, joints.depth_clearance
    chop.MinWall, chop.Seed = joints.min_wall, int(joints.seed)


# Connector sizes follow the Chop's through expressions; the scaled ones keep their scale (a
# key's height is a fraction of a peg's length, core.joints.KEY_REACH).
_FOLLOWED = {"Circumradius": "Circumradius", "Length": "ConnectorLength",
             "Clearance": "Clearance", "DepthClearance": "DepthClearance",
             "TipChamfer": "TipChamfer", "MinWall": "MinWall"}


def _scale(joint, prop):
    """The factor a connector's property takes of the Chop's (1 for the unscaled)."""
    if prop == "Circumradius":
        return joint.scale
    if prop == "Length":
        return joint.scale * (core_joints.KEY_REACH if joint.kind == "key" else 1.0)
    return 1.0


def _add_connectors(doc, added, chop, joints, planes, pieces, first=1):
    """A Connector object for each core Connector of ``joints``, numbered from ``first``."""
    made = []
    prefix = _prefix_of(chop)
    for number, joint in enumerate(joints, first):
        obj = _add(doc, added, "Part::FeaturePython", "Connector", features.Connector)
        obj.Label = f"{prefix}Connector {number}"
        obj.Chop, obj.Cut, obj.Section = chop, planes[joint.cut], joint.component
        obj.Male, obj.Female = pieces[joint.male], pieces[joint.female]
        obj.Type = joint.kind.capitalize()       # the component's: pentagon, key or dowel
        if App.GuiUp and obj.Type == "Dowel":
            obj.ViewObject.Visibility = True     # the pin is a piece to print
        for prop, chop_prop in _FOLLOWED.items():
            scale = _scale(joint, prop)
            obj.setExpression(prop, f"{chop.Name}.{chop_prop}"
                              + (f" * {scale:.6g}" if abs(scale - 1) > 1e-9 else ""))
        obj.PlanePlacement = _on_plane(planes[joint.cut], joint.position, joint.axis,
                                       joint.direction)
        for piece in (obj.Male, obj.Female):
            piece.Connectors = piece.Connectors + [obj]
        made.append(obj)
    return made


def _on_plane(plane, position, axis, direction=None):
    """A connector's placement in its cut plane's coordinates: at ``position`` (world), with +z
    along ``axis`` (world: ± the plane's normal) and, given a ``direction`` (world, in the
    plane), +x along it."""
    inverse = plane.Placement.inverse()
    local = inverse.multVec(App.Vector(*position))
    local.z = 0.0
    z = 1.0 if plane.Placement.Rotation.multVec(features.Z).dot(App.Vector(*axis)) >= 0 else -1.0
    x = App.Vector(1, 0, 0)
    if direction is not None:
        x = inverse.Rotation.multVec(App.Vector(*direction))
        x.z = 0.0
        x.normalize()
    y = App.Vector(0, 0, z).cross(x)
    matrix = App.Matrix(x.x, y.x, 0, 0, x.y, y.y, 0, 0, 0, 0, z, 0, 0, 0, 0, 1)
    return App.Placement(local, App.Rotation(matrix))


def _settle_connectors(doc, added, chop, layout, planes, pieces):
    """Add the layout's connectors and recompute. Where a piece's B-rep check refuses one (the
    real piece has less room around its socket than the mesh the placement checked), remove
    it and place its component again on the next rung of its ladder (a smaller peg, then
    keys: Layout.place_again), until the pieces accept every connector or a component has
    no rung left; that one keeps the refusal as its reason."""
    # The Chop's properties are all set before each recompute: setting one afterwards would
    # leave the Chop touched, and the next recompute would redo every piece.
    made = _add_connectors(doc, added, chop, layout.connectors, planes, pieces)
    chop.Sections = _sections_json(layout)
    _recompute(doc, added)
    refusals, number = {}, len(made)
    while True:
        refused = _drop_refused_connectors(doc, added, made, pieces.values(), layout)
        if not refused:
            break
        refusals.update(refused)
        again = layout.place_again()
        made += _add_connectors(doc, added, chop, again, planes, pieces, number + 1)
        number += len(again)
        if not again:
            break
        _recompute(doc, added)
    joined = {j.component for j in layout.connectors}
    for k, issue in refusals.items():
        if k not in joined:
            layout.components[k].reason = "the B-rep check refused its connector: " + issue
    if refusals:
        chop.Sections = _sections_json(layout)
        _recompute(doc, added)


def _drop_refused_connectors(doc, added, connectors, pieces, layout):
    """Remove the connectors the pieces' B-rep check refused (from ``connectors``, the layout
    and the document). Returns {component index: the refusal}."""
    failed = {}
    for piece in pieces:
        for issue in piece.ConnectorIssues:
            failed.setdefault(issue.split(":")[0], issue)
    by_label = {c.Label: (c, j) for c, j in zip(connectors, layout.connectors)}
    refused = {}
    for label, issue in failed.items():
        obj, joint = by_label[label]
        for piece in (obj.Male, obj.Female):
            piece.Connectors = [c for c in piece.Connectors if c != obj]
        layout.connectors.remove(joint)
        refused[joint.component] = issue.split(": ", 1)[1]
        connectors.remove(obj)
        added.remove(obj)
        doc.removeObject(obj.Name)
    return refused


def remove_chop(chop, keep_pieces=False, leave=()):
    """Delete a Chop with its planes, pieces and connectors (a repaired mesh copy it was cut
    from too); the source is shown again in the GUI. ``keep_pieces``: each piece and dowel pin
    stays as a plain solid (a Part::Feature, or a Mesh::Feature for a mesh piece) with its
    label, shape and colour, and the source stays hidden. ``leave``: objects the caller removes
    itself (Std_Delete removes the Chop, and whatever else is selected, after the view
    provider's onDelete). Returns the plain solids kept."""
    doc, source = chop.Document, chop.Source
    kept = []
    if keep_pieces:
        pins = [c for c in connectors_of(chop) if c.Type == "Dowel"]
        kept = [_plain_copy(doc, obj) for obj in pieces_of(chop) + pins]
    left = {o.Name for o in leave}
    for obj in connectors_of(chop) + pieces_of(chop) + planes_of(chop) + [chop]:
        if obj.Name not in left:
            doc.removeObject(obj.Name)
    for copy, label in kept:
        copy.Label = label                  # free now that the piece is gone
    if source is not None and source.Name.startswith("Repaired") and not source.InList:
        doc.removeObject(source.Name)
    elif source is not None and App.GuiUp and not keep_pieces:
        source.ViewObject.Visibility = True
    return [copy for copy, _ in kept]


def _plain_copy(doc, obj):
    """(a plain feature holding a copy of a piece's shape or mesh, the piece's label)."""
    mesh = obj.isDerivedFrom("Mesh::Feature")
    copy = doc.addObject("Mesh::Feature" if mesh else "Part::Feature", "Solid")
    if mesh:
        copy.Mesh = obj.Mesh.copy()
    else:
        copy.Shape = obj.Shape.copy()       # the feature takes the shape's placement
    if App.GuiUp:
        copy.ViewObject.ShapeColor = obj.ViewObject.ShapeColor
        copy.ViewObject.Visibility = obj.ViewObject.Visibility
    return copy, obj.Label


def connectors_of(chop):
    return features.members(chop, features.Connector)


def pieces_of(chop):
    """The chop's Piece objects in plan order."""
    return features.members(chop, features.Piece)


def piece_bodies(piece):
    """How many separate bodies a piece is: its solids, or a mesh piece's lumps."""
    if isinstance(piece.Proxy, features.MeshPiece):
        from ..core.part import lump_count
        from . import meshes
        mesh = meshes.to_trimesh(piece.Mesh)
        return lump_count(mesh.vertices, mesh.faces)
    return len(piece.Shape.Solids)


def separate_bodies_warnings(chop):
    """A line for each piece the cuts leave in several separate bodies (the search counts each
    as a part, and takes such a cut only where no cut with fewer objects to print does)."""
    return [f"{piece.Label} is {count} separate bodies (its cuts leave them apart): print each; "
            "they go in as one piece" for piece in pieces_of(chop)
            for count in [piece_bodies(piece)] if count > 1]


def planes_of(chop):
    return features.members(chop, features.CutPlane)


def sections_of(chop):
    """The Chop's cross-section components (its Sections), each with "pieces": the labels of
    the pieces below and above it."""
    sections = json.loads(chop.Sections) if chop.Sections else []
    label_of = dict(zip(features.plan_of(chop).leaves, (p.Label for p in pieces_of(chop))))
    for section in sections:
        section["pieces"] = [label_of.get(section["below"]), label_of.get(section["above"])]
    return sections


def default_settings(joints, printer=(200.0, 200.0, 200.0)):
    """The search's settings for a printer and ConnectorSettings: the paper's, with room kept
    for the smallest connector (none for glue only)."""
    return SearchSettings(printer=tuple(printer), weights=default_weights(joints.kind != "none"),
                          **joints.search_room())


class ChopJob:
    """One chop in two halves: ``run`` (the search and the connector placement: slow, reads only
    copies taken here, so it may run in a worker thread) and ``build`` (adds the result to the
    document: main thread). Until ``build`` the document is untouched. Inside FreeCAD the
    search runs in a worker process of its own, on every core (cad.search_process)."""

    def __init__(self, source_obj, settings=None, joints=None, avoid=(), prefer=(),
                 labels=True):
        self.source = source_obj
        self.joints = joints or ConnectorSettings()
        self.settings = settings or default_settings(self.joints)
        self.avoid, self.prefer = list(avoid), list(prefer)
        self.labels = bool(labels)
        self.worker = None          # the search's worker process while it runs (search_process)
        self.changes = []
        if is_mesh_object(source_obj):
            self.mesh, self.changes = source_mesh(source_obj)
            self.shape = None
            solids = len(meshcut.bodies(self.mesh))
            note = meshcut.voids_note(self.mesh, solids)
        else:
            self.shape, self.mesh = source_solid(source_obj).copy(), None
            solids, note = len(self.shape.Solids), ""
        if solids > 1:   # one cut through several bodies would give pieces holding bits of each
            raise shapes.ShapeError(
                f"'{source_obj.Label}' holds {solids} separate solids{note}; chop them one at a "
                "time: "
                "split it (Part > Compound > Explode compound, or Meshes > Split by components) "
                "and select one")
        self.plan = self.layout = None
        self.hurried = False         # hurry(): the search finishes its best tree now
        self.seconds = 0.0
        self.stages = {}             # seconds of each stage: search, connectors, cutting

    def run(self, progress=None, should_stop=None, plan=None):
        """Search (unless given the ``plan`` an earlier search with these settings found: see
        ``search``) and place the connectors; raises SearchError, Cancelled or ShapeError."""
        started = time.perf_counter()
        mesh, searched, info = self._search_input()
        self.plan = plan if plan is not None else self._search(mesh, searched, progress,
                                                               should_stop)
        if info.get("tessellation_closed"):
            logger.warning(info["tessellation_closed"])
        searched_at = time.perf_counter()
        self.layout = connector_layout(mesh, self.plan, self.settings.printer, self.joints,
                                       info["deflection_mm"])
        self.seconds = time.perf_counter() - started
        if plan is None:        # given a plan, this run did not search
            self.stages["search"] = searched_at - started
        self.stages["connectors"] = self.seconds - (searched_at - started)

    def search(self, progress=None, should_stop=None):
        """Only the search: returns the plan (``run(plan=...)`` then places the connectors)."""
        started = time.perf_counter()
        mesh, searched, _ = self._search_input()
        self.plan = self._search(mesh, searched, progress, should_stop)
        self.stages["search"] = time.perf_counter() - started
        return self.plan

    def _search_input(self):
        if self.shape is None:
            return mesh_search_input(self.mesh, self.settings)
        return search_input(self.shape, self.settings, self.avoid, self.prefer)

    def _search(self, mesh, searched, progress, should_stop):
        from ..core.search import Cancelled
        from . import search_process
        if should_stop and should_stop():
            raise Cancelled("search cancelled")
        try:
            plan = search_process.search(mesh, searched, progress, should_stop,
                                         started=lambda worker: setattr(self, "worker", worker),
                                         should_hurry=lambda: self.hurried)
        finally:
            self.worker = None
        if should_stop and should_stop():
            raise Cancelled("search cancelled")
        return plan

    def hurry(self):
        """Have the search finish its best tree now, greedily (from any thread): the
        chop then goes on as usual with that plan."""
        self.hurried = True

    def stop(self):
        """End the search's worker process now, if one runs (from any thread); ``run`` then
        raises Cancelled once its ``should_stop`` says so."""
        worker = self.worker
        if worker is not None:
            worker.stop()

    def build(self, doc):
        """Add the Chop for the result of ``run``; returns it. The source is hidden in the GUI,
        never modified; a mesh that had to be repaired is chopped from a repaired copy."""
        repaired = None
        if self.changes:
            from . import meshes
            logger.warning("'%s' repaired: %s", self.source.Label, "; ".join(self.changes))
            repaired = doc.addObject("Mesh::Feature", "Repaired")
            repaired.Label = f"{self.source.Label} (repaired)"
            repaired.Mesh = meshes.to_freecad(self.mesh)
        started = time.perf_counter()
        try:
            chop = build(doc, repaired or self.source, self.plan, self.settings, self.avoid,
                         self.prefer, layout=self.layout, joints=self.joints,
                         labels=self.labels)
        except BaseException:
            if repaired is not None:
                doc.removeObject(repaired.Name)
            raise
        self.stages["cutting"] = time.perf_counter() - started
        logger.info("%d pieces, %d connectors; %s", len(self.plan.leaves),
                    len(self.layout.connectors),
                    ", ".join(f"{stage} {seconds:.1f} s" + (search_note(self.plan)
                                                            if stage == "search" else "")
                              for stage, seconds in self.stages.items()))
        for component, reason in self.layout.missing():
            logger.warning("cut %d: a section of %.0f mm² has no connector: %s",
                           component.cut + 1, component.area, reason)
        if App.GuiUp:
            for obj in (self.source, repaired):
                if obj is not None:
                    obj.ViewObject.Visibility = False
        return chop


def search_note(plan):
    """When the first complete plan was known and how the search ended, for a stage line."""
    notes = [] if plan.first_plan_s is None else [f"first plan after {plan.first_plan_s:.1f} s"]
    notes += {"time limit": ["time limit reached: its best plan then was kept"],
              "asked": ["stopped early: its best plan then was kept"]}.get(plan.stopped, [])
    return f" ({'; '.join(notes)})" if notes else ""


def chop_selected(doc, source_obj, settings=None, progress=None, should_stop=None, joints=None):
    """Chop a document object with the given (default: 200 mm cube printer) search settings and
    ConnectorSettings (default: pentagonal pegs), in one go. Returns the Chop."""
    job = ChopJob(source_obj, settings, joints)
    job.run(progress, should_stop)
    return job.build(doc)


_SEARCH = {f.name: f.default for f in dataclasses.fields(SearchSettings)}
_JOINTS = ConnectorSettings()       # the defaults are declared there, and in SearchSettings


def chop_job(source, printer=(200.0, 200.0, 200.0), beam_width=_SEARCH["beam_width"],
             plane_spacing=_SEARCH["plane_spacing"], weights=None, upright=None, avoid=(),
             prefer=(), connector=_JOINTS.kind, connector_radius=_JOINTS.radius,
             min_connector_radius=_JOINTS.min_radius, connector_length=_JOINTS.length,
             clearance=_JOINTS.clearance, depth_clearance=_JOINTS.depth_clearance,
             min_wall=_JOINTS.min_wall, seed=_JOINTS.seed, labels=True, time_limit=None,
             overhang=_SEARCH["overhang_deg"]):
    """The ChopJob for a chop of ``source`` with the settings the task panel and the command
    line offer (their names and defaults: see `chopper chop --help`); ``weights``: {objective:
    α} over the defaults. Raises ValueError for a bad setting, ShapeError for a bad source."""
    joints = ConnectorSettings(connector, connector_radius,
                               min(min_connector_radius, connector_radius), connector_length,
                               clearance, depth_clearance, min_wall, int(seed))
    joints.validate()
    settings = default_settings(joints, tuple(float(v) for v in printer))
    settings.beam_width, settings.plane_spacing = int(beam_width), float(plane_spacing)
    settings.time_limit = float(time_limit) if time_limit else None     # 0 or None: no limit
    settings.overhang_deg = float(overhang)
    settings.weights = {**default_weights(connector != "none", upright is not None),
                        **(weights or {})}
    if upright is not None:
        if not any(upright):
            raise ValueError("the up direction cannot be zero")
        settings.upright = tuple(float(v) for v in upright)
    settings.validate()
    return ChopJob(source, settings, joints, avoid, prefer, labels)


def chop(source, plan=None, **options):
    """Chop ``source`` (a solid or mesh object) in one go, as the Chop command does (its macro
    records this call), with chop_job's options; ``plan``: the Plan (or its to_dict()) a
    search with these options found, to build it without searching again. Returns the Chop."""
    from ..core.plan import Plan
    job = chop_job(source, **options)
    job.run(plan=Plan.from_dict(plan) if isinstance(plan, dict) else plan)
    return job.build(source.Document)


def connector_layout(mesh, plan, printer, joints, deflection=0.0):
    """Where the connectors go (core.connectors.layout) for a plan searched on a mesh with chord
    error ``deflection``: pegs may not push a piece past the printer (as shrunk for the search)."""
    printer = np.asarray(printer, float) - 2 * deflection
    return connectors.layout(mesh, plan, joints, printer=printer, margin=deflection)


def place_connectors(chop):
    """Place a Chop's connectors again, for its cut planes as they are now and its connector
    properties (ConnectorType, Circumradius, …): after the user moved a cut. Replaces the old
    connectors (overrides on them are lost) and recomputes. Returns the Layout. When the new
    placement cannot be computed, the error leaves the old connectors as they were."""
    doc = chop.Document
    plan = current_plan(chop)
    joints = connector_settings(chop)
    if is_mesh_object(chop.Source):
        mesh, deflection = source_mesh(chop.Source)[0], 0.0
    else:
        mesh, deflection, _, _ = search_mesh(source_solid(chop.Source))
    layout = connector_layout(mesh, plan, features.Chop.printer(chop), joints, deflection)
    pieces = dict(zip(plan.leaves, pieces_of(chop)))
    for piece in pieces.values():
        piece.Connectors = []
    for old in connectors_of(chop):
        doc.removeObject(old.Name)
    _settle_connectors(doc, [], chop, layout, planes_of(chop), pieces)
    return layout


def current_plan(chop):
    """The Chop's plan with each cut where its CutPlane is now."""
    plan = features.plan_of(chop)
    for cut, plane in zip(plan.cuts, planes_of(chop)):
        cut.normal, cut.offset = features.CutPlane.plane(plane)
    return plan


def connector_settings(chop):
    """The ConnectorSettings a Chop's properties hold."""
    return ConnectorSettings(chop.ConnectorType.lower(), chop.Circumradius.Value,
                             chop.MinCircumradius.Value, chop.ConnectorLength.Value,
                             chop.Clearance.Value, chop.DepthClearance.Value,
                             chop.MinWall.Value, int(chop.Seed))


def _add(doc, added, kind, name, proxy_class):
    obj = doc.addObject(kind, name)
    added.append(obj)
    proxy_class(obj)
    if App.GuiUp:
        views.attach(obj)
    return obj

