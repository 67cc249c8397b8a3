"""Check a `chopper chop` output folder independently of the run that wrote it: only files are
read — the input model itself and the pieces' files; report.json only for names, rotations,
cut planes and the connectors' stated sizes — never the run's document, and no volume is taken
from the report or measured with the product's code.

For each piece: it reads back as a valid closed solid from its STEP (CAD input) or as a
watertight mesh from its STL, whose 3MF holds the same volume (mesh input); it fits the printer
in its reported print_rotation; no two pieces (nor dowel pins) overlap; every peg, key and pin
stands free in its socket, groove or hole, the gap measured on the STEP pieces the smaller of its
clearances (± 0.01 mm). Then the material: the input, read again here, less all the pieces is
what the chop took away — each lump of it must be as thin as a joint's gap or a label's pocket
and lie by a cut plane (a real loss is thick, or far from the cuts); the pieces less the input
must be as thin (nothing added); and the pieces' volumes plus what was taken, less what was
added, must make the input's (≤ 1e-4 relative, measured here). A folder made from a file of
several solids is checked solid by solid, and its material against the whole input. Where the
input cannot be read again the same way (a mesh the chop repaired, an OpenSCAD model, a
document object that is gone), that is said, and the pieces' volumes are checked against the
report's figures instead.

    .venv/bin/python tools/verify.py OUT_DIR        # prints the problems, exit 1 if any"""

import functools
import itertools
import json
import os
import sys

import numpy as np

VOLUME_RTOL = 1e-4
GAP_MM = 0.01              # a joint's measured gap against its clearances
OVERLAP_RTOL = 1e-6        # pairwise common volume allowed, × the input's volume
FIT_MM = 1e-3
SLACK_MM = 0.02            # how far a joint's gap or a label's pocket may stray from its space
LUMP_MM3 = 1e-3            # lumps smaller than this, or thinner than NOISE_MM, are rounding
NOISE_MM = 0.005           # of the booleans (a mesh's floats, OCC's tolerances), not material


class Piece:
    def __init__(self, entry, vertices, solid, volume=None):
        self.name, self.entry = entry["name"], entry
        self.vertices, self.solid = vertices, solid         # solid: a Part shape or a manifold
        self.volume = volume        # a mesh's; a STEP piece's are measured when asked

    @property
    def is_mesh(self):
        return not hasattr(self.solid, "common")

    @property
    def occ_volume(self):
        return self.volume if self.volume is not None else float(self.solid.Volume)

    @functools.cached_property
    def volumes(self):
        """(OCC's, the tessellated one, a bound on its error), mm³ (see _volumes)."""
        if self.volume is not None:
            return np.array([self.volume, self.volume, 0.0])
        return _volumes(self.solid)


def check_folder(out, notes=None):
    """(report, problems: [str]) for an output folder; an index report (several solids) is
    returned with the problems of every solid's folder, prefixed by the folder's name.
    ``notes`` (a list) gets what could not be checked independently, and why."""
    with open(os.path.join(out, "report.json")) as f:
        report = json.load(f)
    folders = [("", report)]
    if "solids" in report:
        folders = []
        for entry in report["solids"]:
            with open(os.path.join(out, entry["folder"], "report.json")) as f:
                folders.append((entry["folder"], json.load(f)))
    problems, checked = [], []
    for folder, data in folders:
        pieces, found = check_pieces(os.path.join(out, folder), data)
        problems += [f"{folder}: {p}" if folder else p for p in found]
        checked.append((data, pieces))
    source, why_not = read_input(report["input"])
    if source is not None:
        try:
            problems += check_material(source, checked)
            return report, problems
        except NotOneRegion as error:
            why_not = str(error)
    if notes is not None:
        notes.append(f"the material is checked against report.json's volumes: {why_not}")
    for (folder, _), (data, pieces) in zip(folders, checked):
        problems += [f"{folder}: {p}" if folder else p for p in _volumes_by_report(data, pieces)]
    return report, problems


def check_pieces(out, report):
    """(pieces read back, problems) of one solid's folder: each piece valid, fitting, no two
    overlapping, every joint's gap as its clearances, pins where their connectors are."""
    problems = []
    if report.get("schema") != "chopper-report/1":
        problems.append(f"report schema is {report.get('schema')!r}")
    printer = np.array(report["printer_mm"], float)
    pieces = []
    for entry in report["pieces"]:
        if not (entry.get("fits") is True and entry.get("valid") is True):
            problems.append(f"{entry['name']}: the report says fits={entry.get('fits')}, "
                            f"valid={entry.get('valid')}")
        try:
            piece = _read(out, entry)
        except Exception as error:    # noqa: BLE001  (a piece that does not read back)
            problems.append(f"{entry['name']}: {error}")
            continue
        pieces.append(piece)
        if entry.get("pin"):
            continue
        turned = piece.vertices @ np.array(entry["print_rotation"], float).T
        extents = turned.max(axis=0) - turned.min(axis=0)
        if np.any(extents > printer + FIT_MM):
            problems.append(f"{piece.name} is {_mm(extents)} in its print rotation: it does "
                            f"not fit the {_mm(printer)} printer")
    by_name = {p.name: p for p in pieces}
    for c in report["connectors"]:      # a dowel pin stands centred on its connector's place
        pin = by_name.get(c.get("pin"))
        if pin is not None and pin.entry.get("step"):
            solids = pin.solid.Solids
            centre = sum(np.array(x.CenterOfMass) * x.Volume for x in solids) / sum(
                x.Volume for x in solids)
            if np.linalg.norm(centre - np.array(c["position_mm"])) > 0.01:
                problems.append(f"{pin.name} is centred at {_mm(centre)}, not at its "
                                f"connector's position {_mm(c['position_mm'])}")
    for c in report["connectors"]:
        problem = _joint_gap(c, by_name)
        if problem:
            problems.append(problem)
    total = sum(p.occ_volume for p in pieces)
    for a, b in itertools.combinations(pieces, 2):
        common = _common_volume(a, b)
        if common > OVERLAP_RTOL * total:
            problems.append(f"{a.name} and {b.name} overlap by {common:.4g} mm³")
    if len(report["cuts"]) != sum(not p.get("pin") for p in report["pieces"]) - 1:
        problems.append(f"{len(report['cuts'])} cuts for {len(report['pieces'])} pieces")
    return pieces, problems


# ---------------------------------------------------------------------------------------------
# The material: the input read again, against the pieces

def read_input(info):
    """(the input as this script reads it — a Part shape, or a manifold3d solid of a mesh — or
    None, and why not) from report.json's "input": its path, kind, scale, object and solid."""
    path, kind = info.get("path"), info.get("kind")
    if not path or not os.path.isfile(path):
        return None, f"the input {path!r} is not there to read again"
    if "scale" not in info:
        return None, "report.json does not say the --scale the input was read with"
    scale, solid = float(info["scale"]), info.get("solid")
    if kind == "cad":
        import Part
        shape = Part.Shape()
        shape.read(path)
        solids = shape.Solids
        if solid:
            solids = solids[solid - 1:solid]
        shape = solids[0] if len(solids) == 1 else Part.makeCompound(solids)
    elif kind == "document":
        import FreeCAD as App
        import Part
        doc = App.openDocument(path, True)
        try:
            found = doc.getObjectsByLabel(info.get("object") or "")
            if not found:
                return None, f"{path} holds no object labelled {info.get('object')!r}"
            shape = Part.getShape(found[0]).copy()
            if hasattr(found[0], "getGlobalPlacement"):   # where FreeCAD shows it: moved by
                shape.Placement = found[0].getGlobalPlacement()   # its App::Part and Body
        finally:
            App.closeDocument(doc.Name)
    elif kind == "mesh":
        import trimesh
        if solid:
            return None, ("one body of a mesh of several is not picked out again here (the "
                          "folder above checks them all against the input)")
        mesh = trimesh.load(path, force="mesh")
        if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
            return None, f"{path} is not a closed, outward mesh: the chop repaired it"
        # rounded as the pieces' STL files round theirs: surfaces the pieces keep coincide
        vertices = (np.asarray(mesh.vertices, float) * scale).astype(np.float32)
        return _to_manifold(vertices.astype(float), mesh.faces), None
    else:
        return None, f"an input read through OpenSCAD ({kind}) is not rendered again here"
    if scale != 1.0:
        shape = shape.copy()
        shape.scale(scale)
    return shape, None


class NotOneRegion(Exception):
    """The input mesh bounds no single region (its surface passes through itself), so exact
    mesh booleans with it measure nonsense: negative volumes."""


def check_material(source, checked):
    """Problems with what the chop took from the input or added to it. ``checked``: [(report,
    pieces)] of each solid's folder (all of them hold parts of ``source``)."""
    pieces = [p for _, pieces in checked for p in pieces]
    if not pieces:
        return []
    reports = [data for data, _ in checked]
    if hasattr(source, "common"):
        taken, added, volume = _lumps_of_shape(source, pieces, max(
            data["input"].get("boolean_fuzz_mm", 0.0) for data in reports))
    else:
        taken, added, volume = _lumps_of_mesh(source, pieces)
    connectors = [c for data in reports for c in data["connectors"]]
    labels = [label for data in reports for piece in data["pieces"]
              for label in piece.get("label_outlines", ())]
    planes = [(np.array(cut["normal"], float), float(cut["offset_mm"]))
              for data in reports for cut in data["cuts"]]
    from scipy.spatial import cKDTree
    corners = cKDTree(_corners(source))
    thickest = 2 * max([c[k] for c in connectors for k in ("clearance_mm", "depth_clearance_mm")]
                       + [label["depth"] for label in labels] + [0.0])
    problems = []
    for what, lumps in (("taken from", taken), ("added to", added)):
        for lump in lumps:
            if lump.volume < LUMP_MM3 or lump.thickness < NOISE_MM:
                continue
            # a mesh boolean leaves zero-thickness sheets where two pieces' cut faces meet, and
            # where a triangle a cut split lies a rounding off the input's (the STL's floats):
            # a point on a cut plane or at a corner of the input says nothing of where a lump's
            # material is; nor, on a mesh, one on the input's surface, if the lump is thin
            told = np.zeros(len(lump.points), bool)
            for n, d in planes:
                told |= np.abs(lump.points @ n - d) <= 1e-4
            told |= corners.query(lump.points, distance_upper_bound=1e-6)[0] <= 1e-6
            rest = lump.points[~told]
            rest = rest[_unexplained(rest, connectors, labels)]
            if what == "taken from" and (not len(rest) or (
                    volume is not None and lump.thickness <= thickest
                    and _on_surface(source, rest))):
                continue
            centre = lump.points.mean(axis=0)
            distance = min((abs(n @ centre - d) for n, d in planes), default=np.inf)
            problems.append(f"{lump.volume:.4g} mm³ {what} the input at {_mm(centre)}, "
                            f"{lump.thickness:.2f} mm thick, {distance:.1f} mm from the nearest "
                            "cut: " + ("nothing is ever added" if what == "added to" else
                                       "neither a joint's socket, groove or hole, nor a label"))
    # the lumps found must be all the difference: Σ pieces + taken − added = the input
    lumps = sum(lump.volume for lump in taken) - sum(lump.volume for lump in added)
    if volume is not None:      # a mesh's: exact
        total = sum(p.occ_volume for p in pieces)
        if abs(total + lumps - volume) > VOLUME_RTOL * volume:
            problems.append(f"the pieces hold {total:.7g} mm³ and the chop took {lumps:.4g} "
                            f"mm³, but the input holds {volume:.7g} mm³")
        return problems
    # a shape: by OCC's volumes; where they do not add up, by the tessellated ones and bounds
    total, volume = sum(p.occ_volume for p in pieces), float(source.Volume)
    if abs(total + lumps - volume) > VOLUME_RTOL * volume:
        parts, whole = np.sum([p.volumes for p in pieces], axis=0), _volumes(source)
        gap = abs(parts[1] + lumps - whole[1])
        if gap > max(VOLUME_RTOL * whole[1], parts[2] + whole[2]):
            problems.append(f"the pieces hold {parts[1]:.7g} mm³ and the chop took "
                            f"{lumps:.4g} mm³, but the input holds {whole[1]:.7g} mm³ "
                            f"(relative {gap / whole[1]:.2g}, by either measurement)")
    return problems


class Lump:
    """A solid of material the pieces lack of the input, or hold beyond it: its volume (mm³),
    its mean thickness (2 × volume / area: a slab's thickness) and points on its surface."""
    def __init__(self, volume, area, points):
        self.volume, self.thickness = float(volume), 2.0 * float(volume) / max(float(area), 1e-12)
        self.points = np.asarray(points, float).reshape(-1, 3)


def _unexplained(points, connectors, labels):
    """Which of ``points`` lie where report.json says nothing may be taken: in no connector's
    space and no label's pocket (the gaps of joints side by side, and a label beside them, can
    touch: one lump)."""
    unexplained = np.ones(len(points), bool)
    for inside, spaces in ((_in_joint_space, connectors), (_in_label, labels)):
        for space in spaces:
            if not unexplained.any():
                return unexplained
            unexplained[unexplained] = ~inside(points[unexplained], space)
    return unexplained


def _on_surface(source, points):
    """Whether every one of ``points`` lies on the surface of the input mesh (a manifold)."""
    import trimesh
    mesh = source.to_mesh64() if hasattr(source, "to_mesh64") else source.to_mesh()
    surface = trimesh.Trimesh(np.asarray(mesh.vert_properties, float)[:, :3],
                              np.asarray(mesh.tri_verts, np.int64), process=False)
    return bool(np.all(trimesh.proximity.closest_point(surface, points)[1] <= 1e-6))


def _in_label(points, label):
    """Which of ``points`` lie in a label's pocket: behind its face by up to its depth (and the
    lift above it that the cut is made from), inside its outline."""
    import shapely
    origin, u, v, n = (np.array(a, float) for a in label["frame"])
    local = points - origin
    height = local @ n
    inside = (height >= -label["depth"] - SLACK_MM) & (height <= label["lift"] + SLACK_MM)
    if inside.any():
        outline = shapely.MultiPolygon([(rings[0], rings[1:]) for rings in label["polygons"]])
        near = outline.buffer(SLACK_MM)
        inside[inside] = shapely.contains_xy(near, local[inside] @ u, local[inside] @ v)
    return inside


def _in_joint_space(points, connector):
    """Which of ``points`` lie in the space a connector may take from the input, as report.json
    states its sizes: a peg's socket (a cylinder round its pentagon: the pentagon's turn about
    the axis is not stated), a key's groove (a box), a pin's hole through both pieces."""
    r, length = connector["circumradius_mm"], connector["length_mm"]
    c, dc = connector["clearance_mm"], connector["depth_clearance_mm"]
    axis = np.array(connector["axis"], float)
    axis /= np.linalg.norm(axis)
    local = points - np.array(connector["position_mm"], float)
    along = local @ axis
    kind = connector.get("type")
    low = -(length + dc) if kind == "dowel" else -0.05
    inside = (along >= low - SLACK_MM) & (along <= length + dc + SLACK_MM)
    if kind == "key":
        direction = np.array(connector["direction"], float)
        direction -= (direction @ axis) * axis
        direction /= np.linalg.norm(direction)
        across = np.cross(axis, direction)
        return inside & (np.abs(local @ direction) <= r + c + SLACK_MM) & (
            np.abs(local @ across) <= 0.5 * connector["width_mm"] + c + SLACK_MM)
    radius = r + c if kind == "dowel" else r + c / np.cos(np.pi / 5)
    radial = np.linalg.norm(local - np.outer(along, axis), axis=1)
    return inside & (radial <= radius + SLACK_MM)


def _corners(source):
    """(n, 3) the vertices of the input (a shape's, or a manifold's)."""
    if hasattr(source, "Vertexes"):
        return np.array([tuple(v.Point) for v in source.Vertexes], float).reshape(-1, 3)
    mesh = source.to_mesh64() if hasattr(source, "to_mesh64") else source.to_mesh()
    return np.asarray(mesh.vert_properties, float)[:, :3]


def _lumps_of_shape(source, pieces, fuzz):
    """([Lump] the pieces lack of the input, [Lump] they hold beyond it, None) — Part shapes."""
    import MeshPart
    tools = [p.solid for p in pieces]
    taken = source.cut(tools, fuzz) if fuzz else source.cut(tools)
    added = [s for t in tools for s in (t.cut(source, fuzz) if fuzz else t.cut(source)).Solids]

    def lump(solid):
        mesh = MeshPart.meshFromShape(Shape=solid.copy(), LinearDeflection=0.01,
                                      AngularDeflection=0.2, Relative=False)
        points = [(p.x, p.y, p.z) for p in mesh.Points] + [tuple(v.Point) for v in
                                                          solid.Vertexes]
        return Lump(solid.Volume, solid.Area, points)
    return [lump(s) for s in taken.Solids], [lump(s) for s in added], None


def _lumps_of_mesh(source, pieces):
    """_lumps_of_shape for a mesh input (manifold3d), with the input's volume."""
    import manifold3d
    tools = [_manifold(p) for p in pieces]
    together = manifold3d.Manifold.batch_boolean(tools, manifold3d.OpType.Add)

    def lumps(solid):
        found = []
        for part in solid.decompose():
            mesh = part.to_mesh64() if hasattr(part, "to_mesh64") else part.to_mesh()
            found.append(Lump(part.volume(), part.surface_area(),
                              np.asarray(mesh.vert_properties, float)[:, :3]))
        return found
    taken, added = lumps(source - together), lumps(together - source)
    negative = sum(lump.volume for lump in taken + added if lump.volume < 0)
    if negative < -LUMP_MM3:
        raise NotOneRegion(f"the input mesh bounds no single region (its surface passes "
                           f"through itself: a boolean with it measured {negative:.4g} mm³)")
    return taken, added, source.volume()


def _volumes(shape):
    """(OCC's volume, one by the divergence theorem on a fine tessellation, a bound on that
    one's error), mm³: two measurements that fail differently — OCC's integration is off by a
    few 1e-4 on some trimmed B-spline faces, a tessellation by up to the curved faces' area ×
    its chord error. Planar faces are taken exactly, (p − c)·n × area / 3, not meshed."""
    import Part
    centre = shape.BoundBox.Center
    chord = max(1e-3, shape.BoundBox.DiagonalLength * 1e-5)
    exact, curved = 0.0, []
    for face in shape.Faces:
        if isinstance(face.Surface, Part.Plane):
            u0, u1, v0, v1 = face.ParameterRange
            normal = face.normalAt(0.5 * (u0 + u1), 0.5 * (v0 + v1))
            exact += (face.Vertexes[0].Point - centre).dot(normal) * face.Area / 3.0
        else:
            curved.append(face)
    tessellated, bound = 0.0, 0.0
    if curved:
        import MeshPart       # its mesher, not Shape.tessellate: 2 s where that took 36
        mesh = MeshPart.meshFromShape(Shape=Part.Compound(curved).copy(),
                                      LinearDeflection=chord, AngularDeflection=0.05,
                                      Relative=False)
        points, triangles = mesh.Topology
        points = np.array([[p.x, p.y, p.z] for p in points]) - np.array(centre)
        a, b, c = (points[np.array(triangles, int)[:, i]] for i in range(3))
        tessellated = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
        bound = sum(f.Area for f in curved) * chord
    return np.array([float(shape.Volume), exact + tessellated, bound])


def _volumes_by_report(report, pieces):
    """Where the input cannot be read again: the pieces' volumes against the input's and the
    connectors' and labels' as report.json states them."""
    change = (sum(c.get("volume_change_mm3", 0.0) for c in report["connectors"])
              - sum(p.get("label_volume_mm3", 0.0) for p in report["pieces"]))
    volume = report["input"]["volume_mm3"]
    whole = np.array([report["input"].get("volume_occ_mm3", volume), volume,
                      report["input"].get("volume_error_mm3", 0.0)])
    parts = np.sum([p.volumes for p in pieces if not p.entry.get("pin")] or [np.zeros(3)],
                   axis=0)
    gaps = np.abs(parts[:2] - (whole[:2] + change))
    if gaps[0] <= VOLUME_RTOL * abs(whole[0]) or gaps[1] <= max(VOLUME_RTOL * abs(whole[1]),
                                                              parts[2] + whole[2]):
        return []
    return [f"the pieces hold {parts[1]:.7g} mm³, but the input and its connectors "
            f"{whole[1] + change:.7g} mm³ (relative {gaps.min() / abs(whole[1]):.2g}, by "
            "either measurement)"]


def _read(out, entry):
    if entry.get("step"):
        import Part
        shape = Part.Shape()
        shape.read(os.path.join(out, entry["step"]))
        if not shape.Solids or not shape.isValid() or not all(
                shell.isClosed() for solid in shape.Solids for shell in solid.Shells):
            raise ValueError(f"{entry['step']} is not a valid closed solid")
        points, _ = shape.tessellate(0.02)
        return Piece(entry, np.array([[p.x, p.y, p.z] for p in points]), shape)
    import trimesh
    mesh = trimesh.load(os.path.join(out, entry["stl"]), force="mesh")
    if not mesh.is_watertight or mesh.volume <= 0:
        raise ValueError(f"{entry['stl']} is not a closed, outward mesh")
    if entry.get("3mf"):
        again = trimesh.load(os.path.join(out, entry["3mf"]), force="mesh")
        if abs(again.volume - mesh.volume) > 1e-6 * mesh.volume:
            raise ValueError(f"{entry['3mf']} holds {again.volume:.7g} mm³, its STL "
                             f"{mesh.volume:.7g}")
    return Piece(entry, np.asarray(mesh.vertices, float),
                 _to_manifold(mesh.vertices, mesh.faces), float(mesh.volume))


def _joint_gap(connector, by_name):
    """A problem with one connector, or None: the gap between what goes in (the male piece's
    peg or key, or the pin) and the piece it goes into, within a cylinder around the connector's
    axis that holds its socket, groove or hole and no other connector's, must be the smaller of
    its clearances: the sides and the bottom are that far apart, nothing nearer. STEP pieces
    only (a mesh piece's faces are its triangles)."""
    inner = by_name.get(connector.get("pin") or connector.get("male"))
    outers = [by_name.get(name) for name in
              (connector["pieces"] if connector.get("pin") else [connector["female"]])]
    if inner is None or any(o is None for o in outers) or not all(
            p.entry.get("step") for p in [inner, *outers]):
        return None
    import FreeCAD as App
    import Part
    r, reach = connector["circumradius_mm"], connector["length_mm"]
    clearance, depth = connector["clearance_mm"], connector["depth_clearance_mm"]
    axis = App.Vector(*connector["axis"]).normalize()
    base = App.Vector(*connector["position_mm"])
    # a pentagon's socket corner lies r + 1.24 clearance out, a key's groove corner less; the
    # next connector's peg is at least a wall beyond
    radius = 1.05 * r + 1.3 * clearance + 0.5
    start = -(reach + depth + 1.0) if connector.get("pin") else 0.05
    cylinder = Part.makeCylinder(radius, reach + depth + 1.0 - start, base + axis * start, axis)
    tongue = inner.solid if connector.get("pin") else inner.solid.common(cylinder)
    expected = min(clearance, depth)
    for outer in outers:
        if not tongue.Volume > 0:
            return f"{connector['name']}: nothing of {inner.name} stands in its socket"
        gap = tongue.distToShape(outer.solid.common(cylinder))[0]
        if abs(gap - expected) > GAP_MM:
            return (f"{connector['name']}: {inner.name} is {gap:.3f} mm from {outer.name}, "
                    f"where its clearances make {expected:.3f} mm")
    return None


def _common_volume(a, b):
    low = np.maximum(a.vertices.min(axis=0), b.vertices.min(axis=0))
    high = np.minimum(a.vertices.max(axis=0), b.vertices.max(axis=0))
    if np.any(low >= high):
        return 0.0
    if not (a.is_mesh or b.is_mesh):
        return float(a.solid.common(b.solid).Volume)
    return float((_manifold(a) ^ _manifold(b)).volume())


def _manifold(piece):
    """A piece as a manifold3d solid (a STEP pin of a mesh chop: its fine tessellation)."""
    if piece.is_mesh:
        return piece.solid
    points, triangles = piece.solid.tessellate(0.02)
    return _to_manifold([[p.x, p.y, p.z] for p in points], triangles)


def _to_manifold(vertices, faces):
    import manifold3d
    if hasattr(manifold3d, "Mesh64"):       # double precision where manifold3d has it
        data = manifold3d.Mesh64(vert_properties=np.array(vertices, np.float64, order="C"),
                                 tri_verts=np.array(faces, np.uint64, order="C"))
    else:
        data = manifold3d.Mesh(vert_properties=np.array(vertices, np.float32, order="C"),
                               tri_verts=np.array(faces, np.uint32, order="C"))
    return manifold3d.Manifold(data)


def _mm(values):
    return " x ".join(f"{v:.2f}" for v in values) + " mm"


def main(argv=None):
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from ChopperWorkbench.cad.freecad import ensure_freecad
    ensure_freecad()
    (out,) = argv if argv is not None else sys.argv[1:]
    notes = []
    _, problems = check_folder(out, notes)
    for line in notes:
        print(f"note: {line}")
    for problem in problems:
        print(problem)
    print(f"{out}: {'OK' if not problems else f'{len(problems)} problem(s)'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
