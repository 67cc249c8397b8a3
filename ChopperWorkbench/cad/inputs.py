"""Read a model file into one B-rep solid in mm, never touching the file itself."""

import os
from dataclasses import dataclass, field

import FreeCAD as App
import Part

from ..core.part import prepare_mesh
from . import shapes

CAD_SUFFIXES = (".step", ".stp", ".brep", ".brp")
DOCUMENT_SUFFIXES = (".fcstd",)
MESH_SUFFIXES = (".stl", ".obj", ".ply")
SUFFIXES = CAD_SUFFIXES + DOCUMENT_SUFFIXES + MESH_SUFFIXES


@dataclass
class Model:
    shape: object                 # Part.Shape: a valid solid (or compound of solids) in mm
    label: str                    # a name for the source object
    warnings: list = field(default_factory=list)


def load(path, scale=1.0, object_label=None):
    """The model in ``path`` as a validated solid, multiplied by ``scale``.
    Raises shapes.ShapeError with a one-line reason for anything that cannot be chopped."""
    if not os.path.isfile(path):
        raise shapes.ShapeError(f"input file not found: {path}")
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in SUFFIXES:
        raise shapes.ShapeError(f"unknown input type '{suffix or path}'; use one of "
                                + ", ".join(SUFFIXES))
    if not scale > 0:
        raise shapes.ShapeError("--scale must be a positive number")
    if os.path.getsize(path) == 0:
        raise shapes.ShapeError(f"{path} is empty")
    label = os.path.splitext(os.path.basename(path))[0]
    warnings = []
    if suffix in MESH_SUFFIXES:
        shape = _read_mesh(path, scale, warnings)
    else:
        shape = _read_document(path, object_label, warnings) if suffix in DOCUMENT_SUFFIXES \
            else _read_cad(path)
        shape = _pick_solid(shape, path, warnings)
        if scale != 1.0:
            shape = shape.copy()
            shape.scale(scale)
    return Model(shapes.validated_solid(shape, path), label, warnings)


def _read_cad(path):
    shape = Part.Shape()
    try:
        shape.read(path)
    except Exception as error:  # OCC says little more than "failed": name the file and the cause
        raise shapes.ShapeError(f"could not read {path} ({error or 'unreadable or corrupt'}); "
                                "check it opens in FreeCAD") from None
    if shape.isNull():
        raise shapes.ShapeError(f"{path} holds no geometry")
    return shape


def _read_document(path, object_label, warnings):
    try:
        doc = App.openDocument(path, True)   # hidden: never shown, never saved
    except Exception as error:
        raise shapes.ShapeError(f"could not open {path} as a FreeCAD document ({error})") from None
    try:
        candidates = [o for o in doc.Objects if hasattr(o, "Shape") and o.Shape.Solids]
        if object_label is not None:
            chosen = [o for o in candidates if object_label in (o.Label, o.Name)]
            if not chosen:
                names = ", ".join(sorted(o.Label for o in candidates)) or "none"
                raise shapes.ShapeError(f"no solid labelled '{object_label}' in {path} "
                                        f"(solids: {names})")
            return chosen[0].Shape.copy()
        if not candidates:
            raise shapes.ShapeError(f"{path} holds no solid object")
        largest = max(candidates, key=lambda o: o.Shape.Volume)
        if len(candidates) > 1:
            warnings.append(f"{len(candidates)} solid objects in {path}; chopping the largest, "
                            f"'{largest.Label}' (choose another with --object LABEL)")
        return largest.Shape.copy()
    finally:
        App.closeDocument(doc.Name)


def _pick_solid(shape, path, warnings):
    """The file's solids: one Solid, or all of them as a Compound chopped as one model (a piece
    may then hold parts of several bodies). Loose faces or shells beside them are reported."""
    solids = shape.Solids
    if len(solids) <= 1:
        return solids[0] if solids else shape
    if len(shape.Shells) > sum(len(s.Shells) for s in solids):
        warnings.append(f"{path} also holds faces or shells that are not solids; they are left out")
    warnings.append(f"{path} holds {len(solids)} separate solids; they are chopped together as "
                    "one model")
    return Part.makeCompound(solids)


def _read_mesh(path, scale, warnings):
    import trimesh
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as error:
        raise shapes.ShapeError(f"could not read {path} as a mesh ({error})") from None
    if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
        raise shapes.ShapeError(f"{path} holds no triangles")
    try:
        mesh = prepare_mesh(mesh.vertices * scale, mesh.faces)
    except ValueError as error:
        raise shapes.ShapeError(f"{path}: {error}") from None
    shape = shapes.solid_from_mesh(mesh)
    if len(shape.Solids) > 1:
        warnings.append(f"{path} holds {len(shape.Solids)} separate bodies; they are chopped "
                        "together as one model")
    return shape
