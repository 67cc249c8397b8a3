"""Read a model file into one B-rep solid in mm, never touching the file itself."""

import os
from dataclasses import dataclass, field

import numpy as np

import FreeCAD as App
import Part

from ..core.part import prepare_mesh
from . import features, shapes

CAD_SUFFIXES = (".step", ".stp", ".brep", ".brp")
DOCUMENT_SUFFIXES = (".fcstd",)
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".3mf")
SCAD_SUFFIXES = (".scad",)
SUFFIXES = CAD_SUFFIXES + DOCUMENT_SUFFIXES + MESH_SUFFIXES + SCAD_SUFFIXES
STEP_SUFFIXES = (".step", ".stp")
# Beyond this distance from the origin (mm) the pieces' STL (32-bit floats, 7 digits) would be
# off by more than 0.01 mm, and OCC's 1e-7 mm confusion is lost in the coordinates' last digit.
FAR_MM = 1e5
# A model smaller than this (mm) along every axis is most likely in metres.
TINY_MM = 1.0


@dataclass
class Model:
    """A loaded model: a B-rep ``shape`` (CAD input) or a closed ``mesh`` (mesh input)."""
    label: str                    # a name for the source object
    warnings: list = field(default_factory=list)
    shape: object = None          # Part.Shape: a valid solid (or compound of solids) in mm
    mesh: object = None           # trimesh.Trimesh: closed, outward, mm
    kind: str = "cad"             # "cad", "document", "mesh", "scad-csg" or "scad-mesh"
    scad: object = None           # openscad.Source of a .scad input
    scale: float = 1.0            # the --scale it was read with
    solid: int = None             # its number among the file's separate solids, if it is one
    object: str = None            # the label of the document's object it is

    def size(self):
        """(x, y, z) extents and volume, mm and mm³."""
        if self.mesh is not None:
            return tuple(self.mesh.extents), float(self.mesh.volume)
        box = self.shape.BoundBox
        return (box.XLength, box.YLength, box.ZLength), float(self.shape.Volume)

    def solids(self):
        """One Model per separate solid (CAD) or body (mesh, with its voids), in file order,
        labelled '<label>-solid<N>'; [self] when there is only one. Each is chopped on its own:
        a cut through two bodies would give pieces holding bits of both."""
        if self.mesh is not None:
            from ..core import meshcut
            parts = [dict(mesh=prepare_mesh(b.vertices, b.faces))
                     for b in meshcut.bodies(self.mesh)]
        else:
            parts = [dict(shape=s) for s in self.shape.Solids]
        if len(parts) <= 1:
            return [self]
        # a solid of a .scad keeps no scad source: chop.scad's cells would hold bits of the
        # others from the whole model, so it rebuilds from that solid's own STL instead
        return [Model(f"{self.label}-solid{n}", list(self.warnings), kind=self.kind,
                      scale=self.scale, solid=n, object=self.object, **part)
                for n, part in enumerate(parts, 1)]


def load(path, scale=1.0, object_label=None, solid=None, openscad_options=None):
    """The model in ``path`` as a validated solid, multiplied by ``scale``; with ``solid`` N, only
    its Nth separate solid or body (1-based, file order); a .scad model is rendered with
    ``openscad_options`` (an openscad.Options; default: `openscad` on PATH). Raises
    shapes.ShapeError with a one-line reason for anything that cannot be chopped."""
    model = _load(path, scale, object_label, openscad_options)
    if solid is None:
        return model
    solids = model.solids()
    if not 1 <= solid <= len(solids):
        raise shapes.ShapeError(f"--solid {solid}: {path} holds {_solids(len(solids))}; give "
                                f"a number from 1 to {len(solids)}")
    if len(solids) == 1:
        return model
    chosen = solids[solid - 1]
    chosen.warnings.append(f"chopping solid {solid} of the {len(solids)} in {path} (--solid)")
    return chosen


def _solids(count):
    return "1 solid" if count == 1 else f"{count} separate solids"


def _load(path, scale, object_label, openscad_options):
    path = os.fspath(path)
    if os.path.isdir(path):
        raise shapes.ShapeError(f"{path} is a folder, not a model file; give the model file "
                                "itself (" + ", ".join(SUFFIXES) + ")")
    if not os.path.exists(path):
        raise shapes.ShapeError(f"input file not found: {path}; check the path and the name")
    if not os.path.isfile(path):
        raise shapes.ShapeError(f"{path} is not a regular file (a device, pipe or socket); give "
                                "a model file")
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in SUFFIXES:
        raise shapes.ShapeError(f"unknown input type '{suffix or path}'; use one of "
                                + ", ".join(SUFFIXES))
    if not (scale > 0 and np.isfinite(scale)):
        raise shapes.ShapeError("--scale must be a positive number")
    try:
        with open(path, "rb"):
            pass
    except OSError as error:
        raise shapes.ShapeError(f"cannot read {path} ({error.strerror}); check that the file "
                                "is readable by you") from None
    if os.path.getsize(path) == 0:
        raise shapes.ShapeError(f"{path} is empty (0 bytes); re-export the model, or check that "
                                "the copy or download finished")
    label = os.path.splitext(os.path.basename(path))[0]
    warnings = []
    scad = shape = mesh = None
    if suffix in SCAD_SUFFIXES:
        from . import openscad
        shape, mesh, scad = openscad.read(
            path, openscad_options or openscad.Options(), warnings,
            lambda stl: _read_mesh(stl, scale, warnings, name=f"OpenSCAD's mesh of {path}"))
    elif suffix in MESH_SUFFIXES:
        mesh = _read_mesh(path, scale, warnings)
    elif suffix in DOCUMENT_SUFFIXES:
        shape, object_label = _read_document(path, object_label, warnings)
    else:
        shape = _read_cad(path)
    kind = scad.kind if scad else "mesh" if mesh is not None else \
        "document" if suffix in DOCUMENT_SUFFIXES else "cad"
    if mesh is not None:
        _check_size(path, mesh.bounds, scale, warnings)
        return Model(label, warnings, mesh=mesh, kind=kind, scad=scad, scale=scale)
    object_label = object_label if kind == "document" else None
    shape = _pick_solid(shape, path, warnings)
    if scale != 1.0:
        shape = shape.copy()
        shape.scale(scale)
    shape = shapes.validated_solid(shape, path)
    box = shape.BoundBox
    _check_size(path, np.array([[box.XMin, box.YMin, box.ZMin], [box.XMax, box.YMax, box.ZMax]]),
                scale, warnings)
    return Model(label, warnings, shape=shape, kind=kind, scad=scad, scale=scale,
                 object=object_label)


def _check_size(path, bounds, scale, warnings):
    """Refuse a model so far from the origin (or so big) that its pieces' files would lose its
    shape to rounding; warn about one so small that it is surely in metres."""
    bounds = np.asarray(bounds, float)
    far = float(np.abs(bounds).max())
    extent = bounds[1] - bounds[0]
    if far > FAR_MM:
        error = float(np.spacing(np.float32(far)))
        if extent.max() > FAR_MM / 2:
            raise shapes.ShapeError(
                f"{path} is {extent.max():.3g} mm across (after --scale {scale:g}), far more "
                "than anything printable; check its units and --scale (e.g. 0.001 for a model "
                "in micrometres)")
        raise shapes.ShapeError(
            f"{path} lies {far:.3g} mm from the origin, where the pieces' STL files (7 digits) "
            f"would be off by up to {error:.3g} mm; move it near the origin first (e.g. "
            "Edit > Placement in FreeCAD, or Center in a slicer) and export it again")
    if extent.max() < TINY_MM:
        size = " x ".join(f"{e:.3g}" for e in extent)
        warnings.append(f"{path} is only {size} mm (after --scale {scale:g}); if its units are "
                        f"metres, use --scale {scale * 1000:g}")


def _read_cad(path):
    if path.lower().endswith(STEP_SUFFIXES):
        _check_step_text(path)
    shape = Part.Shape()
    try:
        shape.read(path)
    except Exception as error:  # OCC says little more than "failed": name the file and the cause
        raise shapes.ShapeError(f"could not read {path} ({_reason(error)}); it is corrupt or "
                                "not a model: re-export it, or check it opens in FreeCAD") from None
    if (shape.isNull() or not shape.isValid()) and path.lower().endswith(STEP_SUFFIXES) \
            and _tessellated_only(path):   # OCC 7.6 reads nothing of it, 7.8 an invalid solid
        raise shapes.ShapeError(
            f"{path} holds only tessellated geometry (STEP AP242 TESSELLATED_ shapes, of which "
            "OCC's reader makes no valid solid); export the model as STL, or as STEP with B-rep "
            "solids")
    if shape.isNull():
        raise shapes.ShapeError(f"{path} holds no geometry; re-export the model with its solids")
    return shape


def _tessellated_only(path):
    """Whether a STEP file describes its shapes as AP242 tessellations (triangles), not B-rep."""
    with open(path, "rb") as f:
        text = f.read(1 << 24).upper()
    return b"TESSELLATED_" in text and b"MANIFOLD_SOLID_BREP" not in text


def _check_step_text(path):
    """A STEP file starts with ISO-10303-21; and ends with END-ISO-10303-21; : without the end it
    was cut short (an interrupted export, copy or download), and OCC would read whatever part of
    it came first without a word."""
    with open(path, "rb") as f:
        head = f.read(64)
        f.seek(max(0, os.path.getsize(path) - 1024))
        tail = f.read()
    if not head.lstrip(b"\xef\xbb\xbf \t\r\n").upper().startswith(b"ISO-10303-21"):
        raise shapes.ShapeError(f"could not read {path}: it is not a STEP file (it does not "
                                "begin with ISO-10303-21;); re-export the model as STEP")
    if b"END-ISO-10303-21" not in tail.upper():
        raise shapes.ShapeError(f"could not read {path}: it is cut short (it does not end with "
                                "END-ISO-10303-21;), as after an interrupted export or download; "
                                "export or download it again")


def _reason(error):
    """The text of a FreeCAD/OCC exception: its args may be a dict with the message in it."""
    arg = error.args[0] if error.args else None
    if isinstance(arg, dict):
        arg = arg.get("sErrMsg") or arg.get("swhat")
    return str(arg or error or type(error).__name__).strip() or "unreadable"


def _read_document(path, object_label, warnings):
    try:
        doc = App.openDocument(path, True)   # hidden: never shown, never saved
    except Exception as error:
        raise shapes.ShapeError(f"could not open {path} as a FreeCAD document "
                                f"({_reason(error)}); check it opens in FreeCAD, or export the "
                                "solid as STEP") from None
    try:
        solids = [o for o in doc.Objects if _has_solid(o)]
        if object_label is not None:
            chosen = [o for o in solids if object_label in (o.Label, o.Name)]
            if not chosen:
                names = ", ".join(sorted(o.Label for o in _models(solids))) or "none"
                raise shapes.ShapeError(f"no solid labelled '{object_label}' in {path} "
                                        f"(solids: {names})")
            return features.source_shape(chosen[0]), chosen[0].Label   # where FreeCAD shows it
        candidates = _models(solids)
        if not candidates:
            raise shapes.ShapeError(f"{path} holds no solid object (only sketches, faces or "
                                    "shells); make the model a closed solid in FreeCAD (e.g. "
                                    "Part > Convert to solid) and save it again")
        largest = max(candidates, key=lambda o: o.Shape.Volume)
        if len(candidates) > 1:
            warnings.append(f"{len(candidates)} solid objects in {path}; chopping the largest, "
                            f"'{largest.Label}' (choose another with --object LABEL)")
        return features.source_shape(largest), largest.Label
    finally:
        App.closeDocument(doc.Name)


def _has_solid(obj):
    try:
        return hasattr(obj, "Shape") and bool(obj.Shape.Solids)
    except Exception:      # a feature whose module failed to load, or a broken link
        return False


# Objects that gather others (their shape is their members'): a model is one of the members.
_CONTAINERS = ("App::Part", "App::DocumentObjectGroup", "PartDesign::Body")


def _models(solids):
    """Of a document's objects with solids, the ones that are models as the user sees them: a
    PartDesign Body (not the features inside it, whose shapes are its history), a Part feature
    that no other feature consumes (a Cut, not its Base and Tool), an App::Link; not an App::Part
    (it gathers models) nor a piece of an earlier chop."""
    def is_model(obj):
        if obj.TypeId in _CONTAINERS[:2] or _is_chopper(obj):
            return False
        parent = obj.getParentGeoFeatureGroup()
        if obj.TypeId != "PartDesign::Body" and parent is not None \
                and parent.TypeId == "PartDesign::Body":
            return False
        return not any(_consumes(user, obj) for user in obj.InList)
    return [o for o in solids if is_model(o)]


def _consumes(user, obj):
    """Whether ``user``'s shape is made from ``obj``'s (a boolean of it, a fillet on it), so that
    ``obj`` is no model of its own: containers gather, links show again, a chop leaves it be."""
    return (hasattr(user, "Shape") and user.TypeId not in _CONTAINERS
            and not user.isDerivedFrom("App::Link") and not _is_chopper(user))


def _is_chopper(obj):
    return str(getattr(getattr(obj, "Proxy", None), "TYPE", "")).startswith("Chopper::")


def _pick_solid(shape, path, warnings):
    """The file's solids: one Solid, or all of them as a Compound (Model.solids() parts them).
    Loose faces or shells beside them are reported."""
    solids = shape.Solids
    if len(solids) <= 1:
        return solids[0] if solids else shape
    if len(shape.Shells) > sum(len(s.Shells) for s in solids):
        warnings.append(f"{path} also holds faces or shells that are not solids; they are left out")
    return Part.makeCompound(solids)


def _read_mesh(path, scale, warnings, name=None):
    """The closed mesh in ``path``, scaled; repaired where that can be done honestly (holes
    filled, normals fixed, duplicates dropped), with a warning saying what was changed. Messages
    call it ``name`` (default: its path)."""
    shown = name or path
    import trimesh
    from ..core import meshcut
    is_3mf = path.lower().endswith(".3mf")
    try:
        if is_3mf:
            loaded = trimesh.util.concatenate(list(meshcut.read_3mf(path).values()))
        else:   # not processed: that would silently drop the faces at NaN or infinite vertices
            loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as error:
        raise shapes.ShapeError(f"could not read {shown} as a mesh ({_reason(error)}); it is "
                                "corrupt or not a mesh: re-export it") from None
    if not hasattr(loaded, "faces") or len(loaded.faces) == 0:
        raise shapes.ShapeError(f"{shown} holds no triangles; re-export it as a triangle mesh "
                                "(a point cloud or an empty export cannot be chopped)")
    raw = np.asarray(loaded.vertices, float)
    with np.errstate(over="ignore", invalid="ignore"):
        bad = ~np.isfinite(raw * scale).all(axis=1)
    if bad.any():
        raise shapes.ShapeError(f"{shown} has NaN or infinite coordinates ({int(bad.sum())} of "
                                f"{len(raw)} vertices); re-export it, or repair it in "
                                "MeshLab or FreeCAD's Mesh workbench")
    faces = np.asarray(loaded.faces)
    if faces.min() < 0 or faces.max() >= len(raw):
        raise shapes.ShapeError(f"{shown} has triangles whose corners are not among its "
                                f"{len(raw)} vertices; the file is corrupt: re-export it")
    if not is_3mf:   # now merge the corners an STL repeats, as a processed load does
        loaded.process(validate=False)
        raw = np.asarray(loaded.vertices, float)
    vertices = raw * scale
    try:
        # repaired: closed and outward already, its vertices merged except where a
        # non-manifold edge was split (merging them again would join it up)
        mesh, changes = meshcut.repair(trimesh.Trimesh(vertices, loaded.faces, process=False))
    except ValueError as error:
        raise shapes.ShapeError(f"{shown}: {error}") from None
    if changes:
        warnings.append(f"{shown} was repaired: " + "; ".join(changes))
    return mesh
