"""Read a model file into one B-rep solid in mm, never touching the file itself."""

import os
from dataclasses import dataclass, field

import numpy as np

import FreeCAD as App
import Part

from ..core.part import prepare_mesh
from . import shapes

CAD_SUFFIXES = (".step", ".stp", ".brep", ".brp")
DOCUMENT_SUFFIXES = (".fcstd",)
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".3mf")
SUFFIXES = CAD_SUFFIXES + DOCUMENT_SUFFIXES + MESH_SUFFIXES


@dataclass
class Model:
    """A loaded model: a B-rep ``shape`` (CAD input) or a closed ``mesh`` (mesh input)."""
    label: str                    # a name for the source object
    warnings: list = field(default_factory=list)
    shape: object = None          # Part.Shape: a valid solid (or compound of solids) in mm
    mesh: object = None           # trimesh.Trimesh: closed, outward, mm

    def size(self):
        """(x, y, z) extents and volume, mm and mm³."""
        if self.mesh is not None:
            return tuple(self.mesh.extents), float(self.mesh.volume)
        box = self.shape.BoundBox
        return (box.XLength, box.YLength, box.ZLength), float(self.shape.Volume)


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
        return Model(label, warnings, mesh=_read_mesh(path, scale, warnings))
    shape = _read_document(path, object_label, warnings) if suffix in DOCUMENT_SUFFIXES \
        else _read_cad(path)
    shape = _pick_solid(shape, path, warnings)
    if scale != 1.0:
        shape = shape.copy()
        shape.scale(scale)
    return Model(label, warnings, shape=shapes.validated_solid(shape, path))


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
    """The closed mesh in ``path``, scaled; repaired where that can be done honestly (holes
    filled, normals fixed, duplicates dropped), with a warning saying what was changed."""
    import trimesh
    from ..core import meshcut
    try:
        if path.lower().endswith(".3mf"):
            loaded = trimesh.util.concatenate(list(meshcut.read_3mf(path).values()))
        else:
            loaded = trimesh.load(path, force="mesh")
    except Exception as error:
        raise shapes.ShapeError(f"could not read {path} as a mesh ({error})") from None
    if not hasattr(loaded, "faces") or len(loaded.faces) == 0:
        raise shapes.ShapeError(f"{path} holds no triangles")
    vertices = np.asarray(loaded.vertices, float) * scale
    if not np.isfinite(vertices).all():
        raise shapes.ShapeError(f"{path} has NaN or infinite coordinates; re-export it")
    try:
        repaired, changes = meshcut.repair(trimesh.Trimesh(vertices, loaded.faces, process=False))
        mesh = prepare_mesh(repaired.vertices, repaired.faces)
    except ValueError as error:
        raise shapes.ShapeError(f"{path}: {error}") from None
    if changes:
        warnings.append(f"{path} was repaired: " + "; ".join(changes))
    bodies = sum(1 for body in mesh.split(only_watertight=False) if body.volume > 0)
    if bodies > 1:
        warnings.append(f"{path} holds {bodies} separate bodies; they are chopped together as "
                        "one model")
    return mesh
