"""Print-ready output of a recomputed chop: each piece's print pose (core.printpose), the plates
the pieces are packed onto (core.plates) and the assembly sheet (core.assembly_sheet)."""

import functools
import os

import numpy as np


from ..core import printpose
from . import features, shapes
from .document import connectors_of, pieces_of, planes_of, sections_of

PLATE_SPACING_MM, PLATE_MARGIN_MM = 5.0, 5.0


def pins_of(chop):
    return [c for c in connectors_of(chop) if c.Type == "Dowel"]


def piece_triangles(obj, deflection=None):
    """(vertices, faces, face index per triangle or None) of a piece, mesh piece or pin."""
    if isinstance(obj.Proxy, features.MeshPiece):
        from . import meshes
        mesh = meshes.to_trimesh(obj.Mesh)
        return np.asarray(mesh.vertices), np.asarray(mesh.faces), None
    return shapes.tessellate_faces(obj.Shape, deflection or shapes.search_deflection(obj.Shape))


def peg_directions(piece):
    """(k, 3): the directions the pegs and keys this piece carries point out of it."""
    return np.array([list(features.Connector.placement(c).Rotation.multVec(features.Z))
                     for c in piece.Connectors if c.Type in ("Pentagon", "Key")
                     and features.Connector.role(c, piece) == "male"], float).reshape(-1, 3)


class PrintPose:
    """An object's chosen pose (a printpose.Pose, .pose) with what the report says of it."""

    def __init__(self, obj, pose, plain, bed_face, cut_label, triangles):
        self.obj, self.pose, self.plain = obj, pose, plain
        self.bed_face, self.cut_label = bed_face, cut_label
        self.triangles = triangles          # (vertices, faces) the pose was chosen on

    def to_dict(self):
        pose = self.pose
        return {"rotation": pose.rotation.tolist(), "down": pose.down.tolist(),
                "bed_face": self.bed_face, "on_cut": self.cut_label,
                "bed_contact_mm2": pose.contact_mm2, "flat_face_down": pose.flat,
                "support_area_mm2": pose.support_mm2, "support_volume_mm3": pose.support_mm3,
                "overhang_max_deg": pose.overhang_max_deg,
                "extents_mm": pose.extents.tolist(), "fits": pose.fits,
                "plain_pose_support_area_mm2": self.plain.support_mm2,
                "plain_pose_on_a_peg": self.plain.on_peg,
                **({} if pose.flat else {"note": "no flat face on the bed: every pose with one "
                                                 "needs more support (or stands on a peg)"}),
                **({"tall": f"{pose.extents[2]:.0f} mm high on a narrow base: every pose "
                            f"on a wider one does not fit the printer or stands on a peg"}
                   if pose.tall else {})}


def print_poses(chop):
    """[PrintPose] of every piece (core.printpose.best_pose: never on a peg, a flat face down,
    least support past the Chop's OverhangAngle, a cut face where as good) and dowel pin
    (upright: its round section prints without support), in export order."""
    printer = features.Chop.printer(chop)
    overhang_deg = features.Chop.overhang(chop)
    chosen = []
    for piece in pieces_of(chop):
        deflection = None if isinstance(piece.Proxy, features.MeshPiece) \
            else shapes.search_deflection(piece.Shape)
        vertices, faces, face_of = piece_triangles(piece, deflection)
        cuts = features.Piece.cut_faces(piece)
        plain_rotation = features.Piece.print_rotation(piece)
        measure = None if deflection is None else functools.partial(
            _extents, piece.Shape, deflection)
        pose = printpose.best_pose(vertices, faces, printer, peg_directions(piece), cuts,
                                   [plain_rotation], measure, overhang_deg)
        tri = printpose.Triangles(vertices, faces)
        plain = printpose.evaluate(tri, plain_rotation, peg_directions(piece), cuts, overhang_deg)
        bed_face = None
        if face_of is not None and pose.contact_mm2 > 0:
            names, weights = np.unique(face_of[pose.on_bed], return_counts=True)
            bed_face = f"Face{int(names[np.argmax(weights)]) + 1}"
        cut_label = None if pose.cut is None else piece.Cuts[pose.cut].Label
        chosen.append(PrintPose(piece, pose, plain, bed_face, cut_label, (vertices, faces)))
    for pin in pins_of(chop):
        vertices, faces, _ = piece_triangles(pin)
        turn = np.array(pin.Placement.Rotation.toMatrix().A, float).reshape(4, 4)[:3, :3]
        tri = printpose.Triangles(vertices, faces)
        pose = printpose.evaluate(tri, turn.T, overhang_deg=overhang_deg, printer=printer)
        chosen.append(PrintPose(pin, pose, pose, None, None, (vertices, faces)))
    return chosen


def _extents(shape, deflection, rotation):
    """(3,) the B-rep's extents turned by ``rotation`` (shapes.rotated_box)."""
    low, high = shapes.rotated_box(shape, rotation, deflection)
    return high - low


def print_transform(obj, rotation):
    """(4, 4) rigid transform laying an object on the printer's bed: turned by ``rotation``
    (world → print) and moved so that its box's minimum corner is at the origin."""
    if isinstance(obj.Proxy, features.MeshPiece):
        from . import meshes
        vertices = meshes.to_trimesh(obj.Mesh).vertices @ np.asarray(rotation).T
        low = vertices.min(axis=0) if len(vertices) else np.zeros(3)
    else:
        low, _ = shapes.rotated_box(obj.Shape, rotation)
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = rotation, -low
    return matrix


def print_mesh(obj, matrix):
    """The object's triangles (trimesh) moved by ``matrix`` and onto z = 0 exactly (a solid's
    chords may sit inside its box)."""
    from . import meshes
    if isinstance(obj.Proxy, features.MeshPiece):
        mesh = meshes.to_trimesh(obj.Mesh)
    else:
        mesh = meshes.to_trimesh(shapes.fine_mesh(obj.Shape))    # as the piece's STL file
    mesh.apply_transform(matrix)
    mesh.apply_translation(-mesh.bounds[0])
    return mesh


def write_plates(chop, folder, poses, spacing=PLATE_SPACING_MM, margin=PLATE_MARGIN_MM):
    """plate_N.3mf and plate_N.stl in ``folder`` (made here) for the pieces and pins in their
    print poses; returns the report's "plates" entry."""
    from . import writers
    os.makedirs(folder, exist_ok=True)
    meshes = [print_mesh(p.obj, print_transform(p.obj, p.pose.rotation)) for p in poses]
    bed = features.Chop.printer(chop)[:2]
    written = writers.write_plates(folder, meshes, bed, spacing, margin,
                                 names=[p.obj.Label for p in poses])
    return {"bed_mm": bed.tolist(), "spacing_mm": spacing, "margin_mm": margin,
            "folder": os.path.basename(folder), "plates": written}


def support_summary(poses, overhang_deg):
    """The whole chop's support area in the chosen poses and in the plain fitting poses."""
    pieces = [p for p in poses if isinstance(p.obj.Proxy, features.Piece)]
    return {"overhang_deg": overhang_deg,
            "support_area_mm2": sum(p.pose.support_mm2 for p in pieces),
            "support_volume_mm3": sum(p.pose.support_mm3 for p in pieces),
            "plain_pose_support_area_mm2": sum(p.plain.support_mm2 for p in pieces),
            "pieces_on_a_flat_face": sum(p.pose.flat for p in pieces),
            "pieces_on_a_cut_face": sum(p.pose.cut is not None for p in pieces),
            "plain_poses_on_a_peg": sum(p.plain.on_peg for p in pieces),
            "pieces": len(pieces)}


SPREAD = 0.25       # exploded: the root cut moves each side this fraction of the diagonal


def explode_offsets(chop, factor=1.0):
    """{object name: (x, y, z) mm} each piece and connector moves when exploded: a piece
    side × normal × d_k summed over its cuts (root first, d_k = SPREAD × diagonal / 2^k, so the
    first cut opens widest and the hierarchy reads); a dowel pin halfway between its two pieces,
    a peg with the piece that carries it."""
    source = chop.Source
    box = (source.Mesh.BoundBox if source.isDerivedFrom("Mesh::Feature")
           else features.source_shape(source).BoundBox)
    reach = SPREAD * factor * box.DiagonalLength
    moved = {}
    for piece in pieces_of(chop):
        total = [0.0, 0.0, 0.0]
        for depth, (normal, _, side) in enumerate(features.Piece.steps(piece)):
            for i in range(3):
                total[i] += side * normal[i] * reach / 2 ** depth
        moved[piece.Name] = tuple(total)
    zero = (0.0, 0.0, 0.0)
    for connector in connectors_of(chop):
        male = moved.get(getattr(connector.Male, "Name", None), zero)
        female = moved.get(getattr(connector.Female, "Name", None), zero)
        moved[connector.Name] = (tuple((a + b) / 2 for a, b in zip(male, female))
                                 if connector.Type == "Dowel" else male)
    return moved


def piece_numbers(chop):
    """{piece label: its number, 1…}: the number a piece is known by on the sheet, its label and
    the plates, in plan order."""
    return {p.Label: k for k, p in enumerate(pieces_of(chop), 1)}


def assembly_steps(chop, sections):
    """The assembly order, the reverse of the cuts: per cut (last first) the pieces it joins on
    either side ("joins": ["1", "4, 5"], by number, from the sections across it), its connectors
    by type and its glued sections.
    ``sections``: the report's sections (each with "cut", "pieces", "reason")."""
    numbers = piece_numbers(chop)
    planes = planes_of(chop)
    steps = []
    for step, index in enumerate(reversed(range(len(planes))), 1):
        across = [s for s in sections if s["cut"] == index]
        sides = [sorted({numbers[s["pieces"][side]] for s in across
                         if s["pieces"][side] in numbers}) for side in (0, 1)]
        kinds = {}
        for c in connectors_of(chop):
            if c.Cut == planes[index]:
                kinds[c.Type.lower()] = kinds.get(c.Type.lower(), 0) + 1
        steps.append({"step": step, "cut": planes[index].Label,
                      "joins": [", ".join(map(str, side)) for side in sides],
                      "connectors": kinds,
                      "glued": sum(1 for s in across if s.get("reason"))})
    return steps


def write_assembly_sheet(chop, folder, poses, title):
    """assembly.svg and assembly.html in ``folder``: the exploded pieces (their triangles from
    ``poses``) with their numbers and the table of assembly_steps. Returns the report's
    "assembly" entry."""
    from . import writers
    moved = explode_offsets(chop)
    triangles = {p.obj.Name: p.triangles for p in poses}
    pieces = []
    for number, piece in enumerate(pieces_of(chop), 1):
        vertices, faces = triangles[piece.Name]
        pieces.append({"number": number, "label": piece.Label, "vertices": vertices,
                       "faces": faces, "offset": moved[piece.Name]})
    steps = assembly_steps(chop, sections_of(chop))
    svg, html = writers.write_sheet(folder, pieces, steps, title)
    return {"svg": svg, "html": html, "steps": steps}


FILAMENT_MM = 1.75      # filament diameter for the print list's solid length


def write_print_list(chop, folder, poses, plates):
    """print_list.csv in ``folder``: a row per piece and pin in plate order — plate, number on
    the assembly sheet, what lies on the bed, height and footprint in the pose, volume, the
    filament it would take solid (a slicer's sparse infill takes less) and the support volume
    the pose needs (core.printpose.support_volume). Returns the file's name."""
    import csv
    pose_of = {p.obj.Label: p for p in poses}
    numbers = piece_numbers(chop)
    section = np.pi * FILAMENT_MM ** 2 / 4
    name = "print_list.csv"
    with open(os.path.join(folder, name), "w", newline="", encoding="utf-8") as f:
        out = csv.writer(f)
        out.writerow(["plate", "object", "number", "on the bed", "height_mm", "footprint_mm",
                      "volume_cm3", "solid_filament_m", "support_volume_cm3"])
        for plate in plates["plates"]:
            for label in plate["pieces"]:
                chosen = pose_of[label]
                pose = chosen.pose
                volume = (abs(chosen.obj.Mesh.Volume)
                          if isinstance(chosen.obj.Proxy, features.MeshPiece)
                          else chosen.obj.Shape.Volume)
                bed = chosen.cut_label or chosen.bed_face or ("a flat face" if pose.flat
                                                              else "an edge or a point")
                out.writerow([plate["plate"], label, numbers.get(label, ""), bed,
                              f"{pose.extents[2]:.1f}",
                              f"{pose.extents[0]:.1f} x {pose.extents[1]:.1f}",
                              f"{volume / 1000:.2f}", f"{volume / section / 1000:.2f}",
                              f"{pose.support_mm3 / 1000:.2f}"])
    return name


def write_print_ready(chop, folder, poses, title):
    """The plates (folder/plates), the print list and the assembly sheet of a chop whose pieces
    are in ``poses``; returns the report's "plates", "print_list" and "assembly" entries."""
    plates = write_plates(chop, os.path.join(folder, "plates"), poses)
    return {"plates": plates, "print_list": write_print_list(chop, folder, poses, plates),
            "assembly": write_assembly_sheet(chop, folder, poses, title)}
