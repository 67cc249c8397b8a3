"""Write a chop's pieces (STEP, STL, 3MF; as assembled or laid on the printer), its document and
report.json, all or nothing.

Files go to a hidden staging folder beside the destination and are moved into place only once
every one is complete, so a failure never leaves a half-written output folder."""

import contextlib
import errno
import json
import logging
import os
import re
import shutil
import tempfile
import time
import zipfile

import FreeCAD as App
import Import
import Part

from ..core import joints as core_joints
from . import features, printing, shapes, writers
from .document import connectors_of, piece_bodies, pieces_of, planes_of, sections_of

logger = logging.getLogger(__name__)

REPORT_SCHEMA = "chopper-report/1"


# Below this much free space a failed write is put down to a full disk.
LOW_SPACE_BYTES = 1 << 20


class OutputError(shapes.ShapeError):
    """The output folder cannot be written (full disk, file size limit, no permission); the
    message says which folder and what to do."""


@contextlib.contextmanager
def staged_folder(destination, overwrite=False):
    """Yield a fresh folder to write into; on success it replaces ``destination``.
    Refuses a destination that holds files unless ``overwrite``. On any failure nothing is left:
    not the staging folder, nor the parent folders made for it. A write that fails for want of
    space or past the file size limit (or a file left incomplete by a writer that does not say
    so, as FreeCAD's document writer) raises OutputError saying so."""
    destination = os.path.abspath(destination)
    if os.path.exists(destination) and not os.path.isdir(destination):
        raise OutputError(f"--out {destination} is a file, not a folder; give the path of a "
                          "new or empty folder")
    if os.path.isdir(destination) and os.listdir(destination) and not overwrite:
        raise OutputError(f"--out {destination} already holds files; choose an empty or new "
                          "folder, or pass --overwrite to replace it")
    parent = os.path.dirname(destination)
    created = _missing_folders(parent)
    blocker = os.path.dirname(created[-1]) if created else parent
    if os.path.exists(blocker) and not os.path.isdir(blocker):
        raise OutputError(f"cannot make --out {destination}: {blocker} is a file, not a folder; "
                          "choose another --out folder")
    try:
        os.makedirs(parent, exist_ok=True)
    except OSError as error:
        _remove_folders(created)
        raise OutputError(_write_problem(error, parent, destination, guess=False) or
                          f"cannot make the folder {parent} ({error.strerror}); choose a "
                          "writable --out folder") from None
    try:
        staging = tempfile.mkdtemp(prefix=f".{os.path.basename(destination)}.", dir=parent)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(staging, 0o777 & ~umask)  # mkdtemp makes it private; the result should not be
    except OSError as error:
        _remove_folders(created)
        problem = _write_problem(error, parent, destination, guess=False)
        raise OutputError(problem or f"cannot write into {parent} ({error.strerror}); choose "
                          "a writable --out folder") from None
    lock = None
    try:
        lock = _take_lock(destination)
        try:
            yield staging
            _check_complete(staging, destination)
        except Exception as error:
            problem = _write_problem(error, staging, destination)
            if problem is None:
                raise
            raise OutputError(problem) from None
        if not overwrite and os.path.isdir(destination) and os.listdir(destination):
            raise OutputError(f"--out {destination} was filled by something else while the "
                              "pieces were made; nothing of it was replaced: choose another "
                              "--out folder, or pass --overwrite")
        try:
            _move_into_place(staging, destination)
        except OSError as error:
            raise OutputError(_write_problem(error, staging, destination) or
                              f"cannot move the pieces into {destination} ({error.strerror}); "
                              "check that you may write there, or choose another --out "
                              "folder") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        _release_lock(lock)
        lock = None
        _remove_folders(created)
        raise
    finally:
        _release_lock(lock)


def _take_lock(destination):
    """A lock file beside ``destination`` (``.<name>.lock``, holding our process id) that one
    run at a time can make; OutputError when a live run holds it. A lock left by a run that was
    killed is taken over."""
    path = os.path.join(os.path.dirname(destination), f".{os.path.basename(destination)}.lock")
    for _ in range(2):
        try:
            handle = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _lock_holder(path)
            if holder is not None:
                who = f"process {holder}" if isinstance(holder, int) else holder
                raise OutputError(f"another chopper run ({who}) is writing --out "
                                  f"{destination}; wait for it to finish, or choose another "
                                  "--out folder") from None
            with contextlib.suppress(OSError):
                os.remove(path)          # its run is gone
            continue
        with os.fdopen(handle, "w") as f:
            f.write(str(os.getpid()))
        return path
    raise OutputError(f"cannot take the lock {path} for --out {destination}; remove it if no "
                      "chopper run is writing there")


def _lock_holder(path):
    """Who holds a lock file: its live process id, "a starting run" (made a moment ago, its id
    not written yet), or None (that process is gone)."""
    try:
        with open(path) as f:
            text = f.read().strip()
        age = time.time() - os.path.getmtime(path)
    except OSError:
        return None
    if not text.isdigit():
        return "a starting run" if age < 10 else None
    pid = int(text)
    if os.name == "nt":         # os.kill(pid, 0) would send Ctrl+C there: count it as alive
        return pid
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except OSError:
        return pid        # alive, another user's
    return pid


def _release_lock(path):
    if path:
        with contextlib.suppress(OSError):
            os.remove(path)


def _missing_folders(folder):
    """The folders makedirs(folder) would create, deepest first."""
    missing = []
    while folder and not os.path.exists(folder):
        missing.append(folder)
        folder = os.path.dirname(folder) if os.path.dirname(folder) != folder else ""
    return missing


def _remove_folders(folders):
    for folder in folders:          # deepest first; only while empty
        try:
            os.rmdir(folder)
        except OSError:
            break


def _move_into_place(staging, destination):
    if not os.path.isdir(destination):
        os.rename(staging, destination)
        return
    old = staging + ".old"
    os.rename(destination, old)
    try:
        os.rename(staging, destination)
    except OSError:
        os.rename(old, destination)      # put the user's folder back as it was
        raise
    shutil.rmtree(old, ignore_errors=True)


def _write_problem(error, folder, destination, guess=True):
    """A one-line reason and remedy when ``error`` is the disk filling up or the file size
    limit, else None. ``folder``: where the files were being written. ``guess``: also diagnose
    errors without an errno (FreeCAD's and OCC's writers, an incomplete file) from the free space
    and the files' sizes."""
    code = error.errno if isinstance(error, OSError) else None
    named = getattr(error, "filename", None)
    if isinstance(named, (str, bytes)) and named and not os.path.abspath(os.fsdecode(named)).startswith(folder):
        destination = os.fsdecode(named)      # the disk that filled up is another one
    # a FreeCAD or OCC writer names its file (FreeCAD 1.1's STEP writer only says "Cannot open
    # file:"); anything else is no failure to write there
    unnamed = str(error).strip().startswith("Cannot open file")
    if code not in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG) and not (
            guess and (isinstance(error, IncompleteFile) or folder in str(error) or unnamed)):
        return None
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        free = None
    limit = _file_size_limit()
    limited = limit is not None
    largest = max((os.path.getsize(os.path.join(folder, n)) for n in _files(folder)),
                  default=0) if guess else 0
    if code == errno.EDQUOT:
        return (f"disk quota exceeded while writing the pieces into {destination}; free some "
                "of your space there, or choose another --out folder")
    if code == errno.ENOSPC or code is None and free is not None and free < LOW_SPACE_BYTES:
        return (f"no space left on the device of {destination} while writing the pieces "
                f"({_bytes(free or 0)} free); free some space there, or choose another --out "
                "folder on a disk with room")
    if code == errno.EFBIG or code is None and limited and largest >= limit:
        if limited:
            return (f"file too large while writing the pieces into {destination}: this "
                    f"session's file size limit (ulimit -f) is {_bytes(limit)}; raise it "
                    "(ulimit -f unlimited) and run again")
        return (f"file too large for the file system of {destination}; choose an --out folder "
                "on another file system")
    return None


def _file_size_limit():
    """This process's file size limit in bytes (ulimit -f), or None: unlimited, or a platform
    without such limits (Windows has no `resource` module)."""
    try:
        import resource
    except ImportError:
        return None
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    return None if limit == resource.RLIM_INFINITY else limit


class IncompleteFile(RuntimeError):
    pass


def _files(folder):
    try:
        return [n for n in os.listdir(folder) if os.path.isfile(os.path.join(folder, n))]
    except OSError:
        return []


def _check_complete(folder, destination):
    """Every file written is whole: the document and 3MF zips read back, a STEP ends with its
    END-ISO-10303-21; trailer, a binary STL is as long as its triangle count says. FreeCAD's
    document writer and OCC's STEP writer can stop at a full disk without an error."""
    for root, _, names in os.walk(folder):
        for name in names:
            if not _complete(os.path.join(root, name)):
                shown = os.path.relpath(os.path.join(root, name), folder)
                raise IncompleteFile(f"{shown} was left incomplete while writing into "
                                     f"{destination}")


def _complete(path):
    kind = os.path.splitext(path)[1].lower()
    size = os.path.getsize(path)
    try:
        with open(path, "rb") as f:
            if kind in (".fcstd", ".3mf"):
                with zipfile.ZipFile(f) as z:
                    return z.testzip() is None
            if kind in (".step", ".stp"):
                f.seek(max(0, size - 1024))
                return b"END-ISO-10303-21" in f.read().upper()
            if kind == ".stl":
                head = f.read(84)
                if len(head) == 84 and size == 84 + 50 * int.from_bytes(head[80:], "little"):
                    return True
                f.seek(max(0, size - 1024))
                return head.lstrip().startswith(b"solid") and b"endsolid" in f.read()
            if kind == ".json":
                json.load(f)
    except (OSError, EOFError, ValueError, zipfile.BadZipFile):
        return False
    return True


def _bytes(count):
    for unit in ("bytes", "kB", "MB", "GB"):
        if count < 1000 or unit == "GB":
            return f"{count:.0f} {unit}" if unit == "bytes" else f"{count:.1f} {unit}"
        count /= 1000


# Names Windows will not give a file, whatever its extension.
RESERVED_NAMES = {"CON", "PRN", "AUX", "NUL", *(f"COM{k}" for k in range(1, 10)),
                  *(f"LPT{k}" for k in range(1, 10))}
MAX_STEM = 100          # characters: room for the extension and a folder within any path limit


def file_stem(label):
    """A file name from a label, safe on every system: letters, digits, dot, dash and
    underscore only, not a name Windows reserves (CON, NUL, COM1…), at most MAX_STEM long."""
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", label).strip("_.") or "piece"
    stem = stem[:MAX_STEM].rstrip("_.") or "piece"
    return stem + "_" if stem.split(".")[0].upper() in RESERVED_NAMES else stem


def unique_stems(labels):
    """file_stem of each label, made unique within one folder even where the file system
    ignores case ("A/B" and "A_B", "Piece 1" and "piece_1" would share a file): the second and
    later get -2, -3, …"""
    taken, stems = set(), []
    for label in labels:
        base = file_stem(label)
        stem, n = base, 1
        while stem.lower() in taken:
            n += 1
            stem = f"{base[:MAX_STEM - len(str(n)) - 1]}-{n}"
        taken.add(stem.lower())
        stems.append(stem)
    return stems


FORMATS = ("step", "stl", "3mf")
POSES = ("assembly", "print")


def write_pieces(chop, folder, mesh_step=False, formats=None, pose="assembly", poses=None):
    """The files of each piece and dowel pin. ``formats`` None: .step and .stl for a solid piece;
    .stl and .3mf for a mesh piece (and .step when ``mesh_step``: a solid with one face per
    triangle); else exactly the formats given (a subset of FORMATS) for every piece. ``pose``
    "assembly": where the pieces sit in the model; "print": each laid on the printer's bed in
    its print pose (``poses``: printing.print_poses, made here when not given). Returns
    [{name, step, stl, 3mf}] in piece order, None for a file not written; in the print pose each
    entry also has ``print_transform`` (4 × 4, model → file; a solid's tessellation is moved on
    by up to its chord error, so that it too starts at 0)."""
    if pose not in POSES:
        raise ValueError(f"unknown pose '{pose}'; use one of {', '.join(POSES)}")
    unknown = set(formats or ()) - set(FORMATS)
    if unknown or formats is not None and not formats:
        raise ValueError(f"unknown or no formats {sorted(unknown)}; use {', '.join(FORMATS)}")
    written = []
    parts = pieces_of(chop) + printing.pins_of(chop)
    if pose == "print" and poses is None:
        poses = printing.print_poses(chop)
    rotation = {p.obj.Name: p.pose.rotation for p in poses or ()}
    for piece, stem in zip(parts, unique_stems(p.Label for p in parts)):
        is_mesh = isinstance(piece.Proxy, features.MeshPiece)
        wanted = formats or (("stl", "3mf") + (("step",) if mesh_step else ()) if is_mesh
                             else ("step", "stl"))
        files = {"name": piece.Label, "step": None, "stl": None, "3mf": None}
        for kind in FORMATS:
            if kind in wanted:
                files[kind] = f"{stem}.{kind}"
        matrix = printing.print_transform(piece, rotation[piece.Name]) if pose == "print" \
            else None
        if matrix is not None:
            files["print_transform"] = matrix.tolist()
        paths = {k: os.path.join(folder, files[k]) for k in FORMATS if files[k]}
        if is_mesh:
            _write_mesh(piece, paths, matrix)
        else:
            _write_solid(piece, paths, matrix)
        logger.debug("%s: wrote %s", piece.Label, ", ".join(sorted(files[k] for k in paths)))
        written.append(files)
    return written


def _write_mesh(piece, paths, matrix):
    from . import meshes
    mesh = meshes.to_trimesh(piece.Mesh)
    if matrix is not None:
        mesh.apply_transform(matrix)
    if "stl" in paths:
        writers.write_stl(paths["stl"], mesh)
    if "3mf" in paths:
        writers.write_3mf(paths["3mf"], {piece.Label: mesh})
    if "step" in paths:
        write_step(shapes.solid_from_mesh(mesh), piece.Label, paths["step"])


def _write_solid(piece, paths, matrix):
    shape = piece.Shape
    if matrix is not None:
        shape = shape.copy()
        shape.transformShape(shapes.to_matrix(matrix[:3, :3], matrix[:3, 3]))
    if "step" in paths:
        if matrix is None and piece.Placement.isIdentity():
            Import.export([piece], paths["step"])   # keeps the piece's name and colour
        else:
            write_step(shape, piece.Label, paths["step"])
    if "stl" in paths or "3mf" in paths:
        mesh = shapes.fine_mesh(piece.Shape)        # (the plates' mesh of it too)
        if matrix is not None:   # a chord inside a curved face: the mesh's own box goes to 0
            mesh.transform(shapes.to_matrix(matrix[:3, :3], matrix[:3, 3]))
            box = mesh.BoundBox
            mesh.translate(-box.XMin, -box.YMin, -box.ZMin)
        if "stl" in paths:
            mesh.write(paths["stl"])
        if "3mf" in paths:
            from . import meshes
            writers.write_3mf(paths["3mf"], {piece.Label: meshes.to_trimesh(mesh)})


def write_step(shape, label, path):
    """A STEP file of ``shape`` whose product is named ``label`` (Shape.exportStep names it
    "Open CASCADE STEP translator 7.6 1"): Import.export of a feature in a hidden scratch
    document. The shape goes in inside a compound, so that its placement is in the B-rep:
    FreeCAD 0.20's Import.export drops a feature's own Placement (a dowel pin's, a piece laid
    in its print pose)."""
    active = App.ActiveDocument
    scratch = App.newDocument("ChopperStep", hidden=True, temp=True)
    try:
        obj = scratch.addObject("Part::Feature", "Piece")
        obj.Label = label
        obj.Shape = Part.makeCompound([shape])
        Import.export([obj], path)
    finally:
        App.closeDocument(scratch.Name)
        if active is not None and App.ActiveDocument != active:
            App.setActiveDocument(active.Name)


def export_chop(chop, folder, formats=("step", "stl"), pose="assembly", overwrite=False,
                scad=False, print_ready=True):
    """Write every piece and dowel pin of a recomputed chop in ``formats`` and ``pose`` (see
    write_pieces), and report.json, into ``folder``, all or nothing (staged_folder: a folder
    holding files is refused unless ``overwrite``, and is then replaced); with ``scad``, also
    chop.scad and the source's STL it rebuilds the pieces from (scad_out); with
    ``print_ready``, the plates and the assembly sheet (printing.write_print_ready). Returns
    the paths written (plates/ as one folder)."""
    stale = [o.Label for o in pieces_of(chop) + connectors_of(chop)
             if {"Touched", "Invalid", "Error"} & set(o.State)]
    if stale:
        raise shapes.ShapeError(f"{', '.join(stale)} not up to date or broken; recompute the "
                                "document first")
    folder = os.path.abspath(folder)
    if os.path.isdir(folder) and os.listdir(folder) and not overwrite:
        raise shapes.ShapeError(f"{folder} already holds files; choose an empty or new folder, "
                                "or allow replacing it")
    with staged_folder(folder, overwrite) as staging:
        poses = printing.print_poses(chop)
        files = write_pieces(chop, staging, formats=tuple(formats), pose=pose, poses=poses)
        extra = {"pose": pose, "formats": list(formats), "freecad": freecad_version()}
        if print_ready:
            extra.update(printing.write_print_ready(chop, staging, poses, chop.Label))
        if scad:
            from . import scad_out
            extra["chop_scad"] = scad_out.write(chop, staging)
        source = chop.Document.FileName or chop.Source.Label
        data = report(chop, source, files, {}, extra, poses=poses)   # a label when unsaved
        data["input"]["object"] = chop.Source.Label
        with open(os.path.join(staging, "report.json"), "w") as out:
            json.dump(data, out, indent=1)
        names = sorted(os.listdir(staging))
    return [os.path.join(folder, name) for name in names]


def piece_volume(piece):
    """Volume (mm³) of a piece: integrated on a fine tessellation (solid), or of its mesh."""
    if isinstance(piece.Proxy, features.MeshPiece):
        from . import meshes
        return float(meshes.to_trimesh(piece.Mesh).volume)
    return shapes.precise_volume(piece.Shape)


def expected_volume(chop):
    """Volume (mm³) the pieces together must hold: the input's, plus what the pegs add, minus
    what their (slightly larger) sockets, any dowel holes and the labels take away."""
    return source_volume(chop)[0] + volume_change(chop)


def volume_change(chop):
    """What the connectors add (pegs less sockets and holes) less what the labels take."""
    return (sum(features.Connector.volume_change(c) for c in connectors_of(chop))
            - sum(p.LabelVolume for p in pieces_of(chop)))


VOLUME_RTOL = 1e-4     # the pieces hold the input's volume and the connectors' change to this


def volume_check(chop, rtol=VOLUME_RTOL):
    """A shapes.Balance: whether the pieces hold the input's volume and the connectors' change,
    by OCC's volumes or, failing that, the tessellated ones, each within its error
    (shapes.shapes_add_up); a mesh chop by its meshes' volumes (method "mesh")."""
    source = chop.Source
    if source.isDerivedFrom("Mesh::Feature"):
        parts = [piece_volume(p) for p in pieces_of(chop)]
        whole = source_volume(chop)[0]
        expected = whole + volume_change(chop)
        error = abs(sum(parts) - expected) / expected
        return shapes.Balance(error <= rtol, error, "mesh", whole, parts)
    return shapes.shapes_add_up([p.Shape for p in pieces_of(chop)],
                                features.source_shape(source), rtol, volume_change(chop))


def source_volume(chop):
    source = chop.Source
    if source.isDerivedFrom("Mesh::Feature"):
        from . import meshes
        return float(meshes.to_trimesh(source.Mesh).volume), source.Mesh.BoundBox
    shape = features.source_shape(source)
    return shapes.precise_volume(shape), shape.BoundBox


def report(chop, input_path, files, timings, extra=None, kind="document", scad=None,
           poses=None):
    """The report.json dictionary (schema chopper-report/1) for a recomputed chop. Volumes are
    the measurement by which they add up (volume_check: OCC's, unless only the tessellated
    ones do; input.volume_method says which). ``kind``: how the input was read (inputs.Model's
    kind; the GUI's source is a "document" object); ``scad``: an openscad.Source; ``poses``:
    printing.print_poses (each piece's and pin's print_pose, and the chop's support area).
    ``input_path``: the input file's absolute path, or the source's label (an unsaved document)."""
    balance = volume_check(chop)
    box = chop.Source.Mesh.BoundBox if chop.Source.isDerivedFrom("Mesh::Feature") \
        else features.source_shape(chop.Source).BoundBox
    plan = features.plan_of(chop)
    planes = planes_of(chop)
    pieces = []
    by_name = {f["name"]: f for f in files}
    pose_of = {p.obj.Name: {"print_pose": p.to_dict()} for p in poses or ()}
    for number, (piece, volume) in enumerate(zip(pieces_of(chop), balance.parts), 1):
        extents = piece.PrintExtents
        pieces.append({**by_name.get(piece.Label, {"name": piece.Label}), "number": number,
                       "volume_mm3": volume,
                       "print_rotation": features.Piece.print_rotation(piece).tolist(),
                       "print_extents_mm": [extents.x, extents.y, extents.z],
                       "fits": bool(piece.FitsPrinter),
                       "valid": piece_valid(piece), "bodies": piece_bodies(piece),
                       "labels": list(piece.LabelNotes),
                       "label_volume_mm3": piece.LabelVolume,
                       "label_outlines": json.loads(piece.LabelOutlines or "[]"),
                       **pose_of.get(piece.Name, {})})
    for pin in (c for c in connectors_of(chop) if c.Type == "Dowel"):
        pieces.append({**by_name.get(pin.Label, {"name": pin.Label}), "pin": True,
                       "volume_mm3": shapes.precise_volume(pin.Shape), "valid": pin.Shape.isValid(),
                       "fits": True, **pose_of.get(pin.Name, {})})
    joined = []
    for c in connectors_of(chop):
        placement = features.Connector.placement(c)
        axis = placement.Rotation.multVec(features.Z)
        joined.append({"name": c.Label, "cut": planes.index(c.Cut), "component": c.Section,
                       "type": c.Type.lower(),
                       **({"pin": c.Label} if c.Type == "Dowel" else {"male": c.Male.Label}),
                       "female": c.Female.Label,
                       "pieces": [c.Male.Label, c.Female.Label],
                       "position_mm": list(placement.Base), "axis": list(axis),
                       "circumradius_mm": c.Circumradius.Value, "length_mm": c.Length.Value,
                       **({"width_mm": 2 * core_joints.KEY_HALF_WIDTH * c.Circumradius.Value,
                           "direction": list(placement.Rotation.multVec(App.Vector(1, 0, 0)))}
                          if c.Type == "Key" else {}),
                       "clearance_mm": c.Clearance.Value,
                       "depth_clearance_mm": c.DepthClearance.Value,
                       "volume_change_mm3": features.Connector.volume_change(c)})
    sections = sections_of(chop)
    cuts = []
    for plane in planes:
        normal, offset = features.CutPlane.plane(plane)
        cuts.append({"name": plane.Label, "normal": list(normal), "offset_mm": offset,
                     "piece": plane.Splits})
    return {"schema": REPORT_SCHEMA,
            "input": {"path": input_path, "kind": kind,
                      **({"scad": scad.to_dict()} if scad else {}),
                      "volume_mm3": balance.whole,
                      "volume_method": balance.method,
                      **({} if chop.Source.isDerivedFrom("Mesh::Feature") else
                         {"volume_occ_mm3": float(chop.Source.Shape.Volume)}),
                      **({} if balance.whole_error is None else
                         {"volume_error_mm3": balance.whole_error}),
                      "bbox_mm": [box.XLength, box.YLength, box.ZLength],
                      "scale": 1.0, "boolean_fuzz_mm": chop.BooleanFuzz.Value},
            "printer_mm": features.Chop.printer(chop).tolist(),
            "pieces": pieces,
            "cuts": cuts,
            "connectors": joined,
            "sections": sections,
            "sections_without_connector": [s for s in sections if s.get("reason")],
            "labels": {"depth_mm": chop.LabelDepth.Value if chop.Labels else 0.0},
            "objective": {k: (None if v != v else v) for k, v in plan.objective.items()},
            **({"print": printing.support_summary(poses, features.Chop.overhang(chop))}
               if poses else {}),
            "timings_s": timings,
            **(extra or {})}


def solids_report(model, input_path, printer, reports, seconds):
    """The report.json index of an input with several separate solids, each chopped on its own
    into a folder: ``reports`` [(folder name, that folder's report)]."""
    (sx, sy, sz), volume = model.size()
    return {"schema": REPORT_SCHEMA,
            "input": {"path": os.path.abspath(input_path), "kind": model.kind,
                      **({"scad": model.scad.to_dict()} if model.scad else {}),
                      "volume_mm3": volume, "bbox_mm": [sx, sy, sz], "solids": len(reports),
                      "scale": model.scale, "object": model.object},
            "printer_mm": [float(v) for v in printer],
            "solids": [{"solid": number, "folder": folder,
                        "report": f"{folder}/report.json",
                        "volume_mm3": data["input"]["volume_mm3"],
                        "bbox_mm": data["input"]["bbox_mm"],
                        "pieces": [f"{folder}/{p['name']}" for p in data["pieces"]],
                        "connectors": len(data["connectors"]),
                        "sections_without_connector": len(data["sections_without_connector"])}
                       for number, (folder, data) in enumerate(reports, 1)],
            "timings_s": {"load": seconds - sum(data["timings_s"]["total"] for _, data in reports),
                          **{stage: sum(data["timings_s"][stage] for _, data in reports)
                             for stage in ("search", "connectors", "cad", "export")},
                          "total": seconds}}


def piece_valid(piece):
    """A solid piece is a valid closed B-rep; a mesh piece a watertight mesh."""
    if isinstance(piece.Proxy, features.MeshPiece):
        from . import meshes
        return bool(meshes.to_trimesh(piece.Mesh).is_watertight)
    return bool(piece.Shape.isValid() and piece.Shape.Solids
                and all(s.isClosed() for s in piece.Shape.Solids))


def freecad_version():
    return ".".join(App.Version()[:3])
