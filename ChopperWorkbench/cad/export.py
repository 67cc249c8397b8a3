"""Write a chop's pieces (STEP, STL), its document and report.json, all or nothing.

Files go to a hidden staging folder beside the destination and are moved into place only once
every one is complete, so a failure never leaves a half-written output folder."""

import contextlib
import os
import re
import shutil
import tempfile

import FreeCAD as App
import Import
import MeshPart

from . import features, shapes
from .document import pieces_of

REPORT_SCHEMA = "chopper-report/1"
STL_DEFLECTION_MM = 0.05


@contextlib.contextmanager
def staged_folder(destination, overwrite=False):
    """Yield a fresh folder to write into; on success it replaces ``destination``.
    Refuses a destination that holds files unless ``overwrite``."""
    destination = os.path.abspath(destination)
    if os.path.exists(destination) and not os.path.isdir(destination):
        raise shapes.ShapeError(f"--out {destination} is a file, not a folder")
    if os.path.isdir(destination) and os.listdir(destination) and not overwrite:
        raise shapes.ShapeError(f"--out {destination} already holds files; choose an empty or new "
                                "folder, or pass --overwrite to replace it")
    parent = os.path.dirname(destination)
    try:
        os.makedirs(parent, exist_ok=True)
        staging = tempfile.mkdtemp(prefix=f".{os.path.basename(destination)}.", dir=parent)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(staging, 0o777 & ~umask)  # mkdtemp makes it private; the result should not be
    except OSError as error:
        raise shapes.ShapeError(f"cannot write into {parent} ({error.strerror}); choose a "
                                "writable --out folder") from None
    try:
        yield staging
        if os.path.isdir(destination):
            old = staging + ".old"
            os.rename(destination, old)
            os.rename(staging, destination)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(staging, destination)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def file_stem(label):
    """A file name from a label: letters, digits, dot, dash and underscore only."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", label).strip("_") or "piece"


def write_pieces(chop, folder):
    """One .step and one .stl per piece. Returns [{name, step, stl}] in piece order."""
    written = []
    for piece in pieces_of(chop):
        stem = file_stem(piece.Label)
        step, stl = stem + ".step", stem + ".stl"
        Import.export([piece], os.path.join(folder, step))
        mesh = MeshPart.meshFromShape(Shape=piece.Shape, LinearDeflection=STL_DEFLECTION_MM,
                                      AngularDeflection=0.2, Relative=False)
        mesh.write(os.path.join(folder, stl))
        written.append({"name": piece.Label, "step": step, "stl": stl})
    return written


def report(chop, input_path, files, timings, extra=None):
    """The report.json dictionary (schema chopper-report/1) for a recomputed chop."""
    source = chop.Source.Shape
    box = source.BoundBox
    plan = features.plan_of(chop)
    pieces = []
    by_name = {f["name"]: f for f in files}
    for piece in pieces_of(chop):
        extents = piece.PrintExtents
        pieces.append({**by_name.get(piece.Label, {"name": piece.Label}),
                       "volume_mm3": shapes.precise_volume(piece.Shape),
                       "occ_volume_mm3": piece.Shape.Volume,
                       "print_rotation": features.Piece.print_rotation(piece).tolist(),
                       "print_extents_mm": [extents.x, extents.y, extents.z],
                       "fits": bool(piece.FitsPrinter),
                       "valid": bool(piece.Shape.isValid())})
    cuts = []
    for plane in sorted((o for o in chop.InList if isinstance(getattr(o, "Proxy", None),
                                                             features.CutPlane)),
                        key=lambda o: o.Name):
        normal, offset = features.CutPlane.plane(plane)
        cuts.append({"name": plane.Label, "normal": list(normal), "offset_mm": offset,
                     "piece": plane.Splits})
    return {"schema": REPORT_SCHEMA,
            "input": {"path": os.path.abspath(input_path),
                      "volume_mm3": shapes.precise_volume(source), "occ_volume_mm3": source.Volume,
                      "bbox_mm": [box.XLength, box.YLength, box.ZLength]},
            "printer_mm": features.Chop.printer(chop).tolist(),
            "pieces": pieces,
            "cuts": cuts,
            "objective": {k: (None if v != v else v) for k, v in plan.objective.items()},
            "timings_s": timings,
            **(extra or {})}


def freecad_version():
    return ".".join(App.Version()[:3])
