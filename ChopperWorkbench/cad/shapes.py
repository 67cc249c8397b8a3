"""The pure shape API: OCC cutting, tessellation and fit measurement on Part.Shape objects.
The document features call these; nothing here touches a document."""

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

import FreeCAD as App
import MeshPart
import Part

from ..core import obb
from .errors import ShapeError  # noqa: F401  (raised by everything here; callers catch shapes.ShapeError)


def validated_solid(shape, what):
    """The shape itself, after checking it is closed solid material."""
    solids = shape.Solids
    if not solids:
        raise ShapeError(f"{what} holds no solid (only faces or a shell that is not closed); "
                                "make it a closed solid first (Part > Convert to solid)")
    if not shape.isValid():
        raise ShapeError(f"{what} is not a valid solid; try Part > Check geometry and "
                                "Refine/Fix it first")
    box = shape.BoundBox
    if shape.Volume <= 1e-9 * max(box.XLength * box.YLength * box.ZLength, 1e-300):
        # a face crossing itself (a bow tie) passes OCC's validity check, but the halves of
        # the solid it bounds cancel: 2e-12 mm³ of a 100 x 50 x 20 mm slab
        raise ShapeError(f"{what} encloses no volume ({shape.Volume:.3g} mm³ in a "
                         f"{box.XLength:.4g} x {box.YLength:.4g} x {box.ZLength:.4g} mm box)"
                         f"{check_summary(shape)}; fix its faces, e.g. with Part > Check "
                         "geometry")
    return shape


def check_summary(shape):
    """What OCC's argument check (Part's check(True)) finds on a shape, as '' or
    "; OCC's check finds 2 self-intersecting faces, …" for a message."""
    found = {}
    for line in _check_errors(shape).splitlines():
        kind, _, problem = line.strip().partition(": BOPAlgo")
        if problem and kind.startswith("Error in "):
            what = (problem.strip(" _").replace("SelfIntersect", "self-intersecting")
                    .replace("InvalidCurveOnSurface", "with a curve off its surface"))
            key = (kind[len("Error in "):].lower(), what)
            found[key] = found.get(key, 0) + 1
    if not found:
        return ""
    return "; OCC's check finds " + ", ".join(
        f"{n} {what} {kind}{'s' if n > 1 else ''}" for (kind, what), n in found.items())


def _check_errors(shape):
    """What OCC's argument check (BOPAlgo_ArgumentAnalyzer, Part's check(True)) reports on a
    shape: "" when it finds nothing."""
    try:
        shape.check(True)
        return ""
    except Exception as error:      # Part raises a plain ValueError listing what it found
        return str(error) or "check failed"


def search_deflection(shape):
    """Chord deflection (mm) for the search's tessellation: fine enough that the mesh is within a
    fraction of a millimetre of the solid, coarse enough that a 500-face part stays at tens of
    thousands of triangles, not millions."""
    diagonal = shape.BoundBox.DiagonalLength
    return float(np.clip(diagonal * 2e-4, 0.01, 0.25))


def has_curves(shape):
    """Whether any face or edge of the shape is curved. Without, a tessellation is the shape
    itself (its triangles lie on the planar faces and its vertices are the shape's): the
    search's mesh then needs no margin for chord error (a 1.7 mm wall of a box lost 0.3 mm of
    it to that margin, and with it the keys it had room for)."""
    return not (all(isinstance(face.Surface, Part.Plane) for face in shape.Faces)
                and all(isinstance(edge.Curve, Part.Line) for edge in shape.Edges))


STL_DEFLECTION_MM = 0.05        # chord error of the pieces' STL/3MF files and plates


def fine_mesh(shape):
    """A FreeCAD Mesh of the shape at the STL files' deflection (the caller's own copy): the
    pieces' STL files, their plates and chop.scad's source are cut from it."""
    return _once(("fine",), shape, lambda: _faithful_mesh(shape, STL_DEFLECTION_MM, 0.2)[0]).copy()


# The export tessellates each piece several times the same way (its print pose, its fit on the
# bed, its plate, its STL file: 5 meshes of each vase piece, 6 s of 70): each is made once.
_TESSELLATIONS = OrderedDict()      # (kind, shape hash) -> (shape, result)
_TESSELLATIONS_KEPT = 16


def _once(kind, shape, make):
    key = (kind, shape.hashCode())
    hit = _TESSELLATIONS.get(key)
    if hit is not None and hit[0].isEqual(shape):
        _TESSELLATIONS.move_to_end(key)
        return hit[1]
    result = make()
    _TESSELLATIONS[key] = (shape, result)    # held: its hash is not reused while it is kept
    while len(_TESSELLATIONS) > _TESSELLATIONS_KEPT:
        _TESSELLATIONS.popitem(last=False)
    return result


# OCC's mesher (BRepMesh, in FreeCAD 0.20 and 1.0 alike) does not always keep to the linear
# deflection asked on analytic faces: a sphere patch left by a union (fuzz example 268) came in
# 21 mm triangles up to 1.3 mm off the sphere at 0.135 and at 0.05 mm asked, following only the
# angular deflection; NIST FTC-06's spheres were 2× off, trimmed spheres up to 2.6×. Its
# B-spline and revolved faces kept within it (the corpus's STEP parts, measured by projecting
# onto the surfaces). So every tessellation's analytic faces are measured: what they are off is
# its chord error (the search's printer margin, the pieces' fit), and beyond OVERSHOOT × the
# deflection the angle is halved (a smaller angle refines every curved face: NIST's 17,810
# triangles became 117,250 to bring 2× down to 1×).
OVERSHOOT = 3.0
ANGULAR_FLOOR = 0.04     # rad (~2.3°): 0.044 brought example 268's sphere to 0.099 mm


def _faithful_mesh(shape, deflection, angular):
    """(FreeCAD Mesh with a segment per B-rep face, its chord error): meshed at ``deflection``
    (mm) and ``angular`` (rad), the angle halved down to ANGULAR_FLOOR while the analytic faces
    are further than OVERSHOOT × ``deflection`` from their triangles. The error is the larger
    of the deflection and the analytic faces' measured distance."""
    while True:
        mesh = MeshPart.meshFromShape(Shape=shape.copy(), LinearDeflection=deflection,
                                      AngularDeflection=angular, Relative=False, Segments=True)
        error = analytic_chord_error(shape, *_mesh_arrays(mesh))
        if error <= OVERSHOOT * deflection or angular <= ANGULAR_FLOOR:
            return mesh, max(float(deflection), error)
        angular = max(0.5 * angular, ANGULAR_FLOOR)


def _mesh_arrays(mesh):
    """(vertices (n, 3), faces (m, 3), (m,) B-rep face index of each triangle) of a Mesh made
    with Segments=True."""
    points, facets = mesh.Topology
    face_of = np.full(len(facets), -1, np.int64)
    for i in range(mesh.countSegments()):   # segment i is the i-th B-rep face
        face_of[np.asarray(mesh.getSegment(i), np.int64)] = i
    return (np.array([(p.x, p.y, p.z) for p in points], float).reshape(-1, 3),
            np.array(facets, np.int64).reshape(-1, 3), face_of)


# Points of each triangle where its distance from the surface is measured: a barycentric grid
# of 15 (corners, edge quarters, inside); a triangle's farthest point from a sphere, cylinder,
# cone or torus patch it spans is near one of them.
_SAMPLES = np.array([(i, j, 4 - i - j) for i in range(5) for j in range(5 - i)], float) / 4


def analytic_chord_error(shape, vertices, faces, face_of):
    """The largest distance (mm) of the triangles of the shape's spheres, cylinders, cones and
    tori from their surfaces (0.0 without such faces), sampled at _SAMPLES."""
    worst = 0.0
    for index, face in enumerate(shape.Faces):
        distance = _surface_distance(face.Surface)
        if distance is None:
            continue
        triangles = np.asarray(vertices, float)[faces[face_of == index]]
        if len(triangles):
            points = np.einsum("sk,tkd->tsd", _SAMPLES, triangles).reshape(-1, 3)
            worst = max(worst, float(np.abs(distance(points)).max()))
    return worst


def _surface_distance(surface):
    """points (p, 3) -> (p,) signed distance from an analytic surface; None for other kinds."""
    kind = type(surface).__name__
    if kind not in ("Sphere", "Cylinder", "Cone", "Toroid"):
        return None
    centre = np.array(surface.Center, float)
    if kind == "Sphere":
        return lambda p: np.linalg.norm(p - centre, axis=1) - surface.Radius
    axis = np.array(surface.Axis, float)

    def along_and_out(p):
        q = p - centre
        height = q @ axis
        return height, np.linalg.norm(q - height[:, None] * axis, axis=1)

    if kind == "Cylinder":
        return lambda p: along_and_out(p)[1] - surface.Radius
    if kind == "Cone":      # the meridian line through (0, Radius) at SemiAngle to the axis
        s, c = np.sin(surface.SemiAngle), np.cos(surface.SemiAngle)
        return lambda p: (lambda h, r: (r - surface.Radius) * c - h * s)(*along_and_out(p))
    major, minor = surface.MajorRadius, surface.MinorRadius
    return lambda p: (lambda h, r: np.hypot(r - major, h) - minor)(*along_and_out(p))


def tessellate(shape, deflection, angular=0.35):
    """Triangle mesh of the shape (closed for a solid; faces keep their orientation):
    (vertices (n, 3) mm, faces (m, 3) int), within ``chord_error(shape, deflection)`` of it.
    Meshes a copy: OCC would otherwise store the triangulation in the caller's shape (the
    user's model)."""
    vertices, faces, _ = tessellate_faces(shape, deflection, angular)
    return vertices, faces


def tessellate_faces(shape, deflection, angular=0.35):
    """Like tessellate, with (m,) the index into shape.Faces of the face each triangle lies on.
    The arrays are shared by every caller (made once per shape): read-only."""
    return _tessellation(shape, deflection, angular)[:3]


def chord_error(shape, deflection, angular=0.35):
    """How far (mm) the shape's surface may lie from ``tessellate(shape, deflection, angular)``:
    the deflection, or more where OCC's mesher could not be brought within it."""
    return _tessellation(shape, deflection, angular)[3]


def _tessellation(shape, deflection, angular):
    def make():
        mesh, error = _faithful_mesh(shape, deflection, angular)
        arrays = _mesh_arrays(mesh)
        for array in arrays:
            array.setflags(write=False)
        return (*arrays, error)
    return _once(("faces", float(deflection), float(angular)), shape, make)


def model_size(shape):
    """core.estimate.ModelSize of a solid, from a coarse tessellation (diagonal / 200: the
    Chop panel measures it as it opens)."""
    from ..core.estimate import ModelSize
    copy = shape.copy()     # the tessellation stays on the copy, not in the user's model
    points, triangles = copy.tessellate(max(shape.BoundBox.DiagonalLength / 200, 1e-3))
    return ModelSize(np.array([(p.x, p.y, p.z) for p in points], float).reshape(-1, 3),
                     shape.Volume, len(triangles))


def precise_volume(shape):
    """Volume (mm³) by the divergence theorem, about the centre of the shape's box: each planar
    face exactly, (p − c)·n × its area / 3, and the curved faces on a fine tessellation. OCC's
    Shape.Volume (BRepGProp) is off by up to 4e-4 relative on some trimmed faces (corpus:
    trimesh_featuretype.step's B-spline face; a ball with a cone and a pocket, found by make
    fuzz); this agrees there with a tessellation of the whole to 3e-6, but the whole tessellated
    was itself 1.8e-4 short on a cylinder shell united with a ball, where OCC was right
    (checked against the volume integrated by hand). So anything that must add up is checked by
    both (volumes_add_up). Planar faces are not meshed: meshing a plate with 990 holes whole
    took minutes and 6 GB. The last results are kept, for the very same shape (isSame)."""
    key = shape.hashCode()
    for known, volume in _PRECISE_VOLUMES.get(key, ()):
        if known.isSame(shape):
            return volume
    centre = shape.BoundBox.Center
    volume, curved = 0.0, []
    for face in shape.Faces:
        if isinstance(face.Surface, Part.Plane):
            u0, u1, v0, v1 = face.ParameterRange
            normal = face.normalAt(0.5 * (u0 + u1), 0.5 * (v0 + v1))   # outward, as oriented
            volume += (face.Vertexes[0].Point - centre).dot(normal) * face.Area / 3.0
        else:
            curved.append(face)
    if curved:
        vertices, faces = tessellate(Part.Compound(curved), _volume_deflection(shape),
                                     angular=0.05)
        a, b, c = (vertices[faces[:, i]] - np.array(centre) for i in range(3))
        volume += float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
    if len(_PRECISE_VOLUMES) > 512:
        _PRECISE_VOLUMES.clear()
    _PRECISE_VOLUMES.setdefault(key, []).append((shape, volume))
    return volume


_PRECISE_VOLUMES = {}     # Shape.hashCode() → [(shape, volume)]


def _volume_deflection(shape):
    """The chord error (mm) of precise_volume's tessellation of curved faces."""
    return max(1e-3, shape.BoundBox.DiagonalLength * 1e-5)


def precise_volume_error(shape):
    """A bound (mm³) on precise_volume's error: the curved faces' area × the chord error of
    their tessellation (what lies between a surface and its chords is no thicker than that)."""
    curved = sum(f.Area for f in shape.Faces if not isinstance(f.Surface, Part.Plane))
    return curved * _volume_deflection(shape)


def volumes(shape):
    """(OCC's volume, precise_volume, a bound on precise_volume's error) of a shape, mm³: two
    measurements that fail differently, and how far the second can be off."""
    return np.array([float(shape.Volume), precise_volume(shape), precise_volume_error(shape)])


def volumes_add_up(parts, whole, rtol, change=0.0):
    """Whether the volumes (see ``volumes``) of ``parts`` sum to ``whole``'s plus ``change`` (mm³:
    what connectors add) by either measurement: OCC's within ``rtol``, or precise_volume within
    ``rtol`` or within the bound of its own error, whichever is larger (on a thin curved shell the
    bound is the larger: 2.8e-3 of a 3 mm-walled B-spline vase's volume, where OCC's volumes of
    its pieces and of the whole differ by 3e-4).
    Material really lost shows in both, beyond the bound. Returns (ok, the smaller relative
    error)."""
    total = np.sum(np.reshape(parts, (-1, 3)), axis=0) if len(parts) else np.zeros(3)
    whole = np.asarray(whole, float)
    wanted = whole[:2] + change
    gaps = np.abs(total[:2] - wanted)
    allowed = np.array([rtol * abs(wanted[0]), max(rtol * abs(wanted[1]), total[2] + whole[2])])
    return bool(np.any(gaps <= allowed)), float(np.min(gaps / np.abs(wanted)))


@dataclass
class Balance:
    """How the volumes of parts add up to a whole's: ``ok`` and the relative ``error`` by the
    measurement ``method`` ("occ": OCC's integration; "tessellated": precise_volume, when OCC's
    did not add up), whose volumes these are (mm³; ``whole_error``: the bound on the whole's
    tessellated volume, None for OCC's)."""
    ok: bool
    error: float
    method: str
    whole: float
    parts: list
    whole_error: float = None


def shapes_add_up(parts, whole, rtol, change=0.0):
    """volumes_add_up for shapes, measuring precisely only when OCC's volumes do not add up
    within ``rtol`` (a fine tessellation of a large curved shell takes a minute). A Balance."""
    occ = [float(p.Volume) for p in parts]
    wanted = float(whole.Volume) + change
    gap = abs(sum(occ) - wanted) / abs(wanted)
    if gap <= rtol:
        return Balance(True, gap, "occ", float(whole.Volume), occ)
    measured = [volumes(p) for p in parts]
    whole_volumes = volumes(whole)
    ok, error = volumes_add_up(measured, whole_volumes, rtol, change)
    return Balance(ok, error, "tessellated", float(whole_volumes[1]),
                   [float(m[1]) for m in measured], float(whole_volumes[2]))


def solid_from_mesh(mesh):
    """B-rep solid(s) from a closed, outward-oriented trimesh, one planar face per triangle.
    Each separate body becomes a solid (a shell must be connected); an inward-facing body is a
    void inside another and is cut out of it. Returns a Solid or a Compound of solids."""
    import Mesh
    material, voids = [], []
    for body in mesh.split(only_watertight=False):
        shell = Part.Shape()
        shell.makeShapeFromMesh(Mesh.Mesh(body.vertices[body.faces].tolist()).Topology, 1e-6)
        solid = Part.Solid(Part.Shell(shell.Faces))
        if solid.Volume < 0:
            solid.reverse()
        # The mesh's orientation, not the solid's (OCC orients a closed shell outward), tells
        # a void from material.
        (voids if body.volume < 0 else material).append(solid)
    shape = material[0] if len(material) == 1 else Part.makeCompound(material)
    if voids:
        shape = shape.cut(voids)
        shape = shape.Solids[0] if len(shape.Solids) == 1 else Part.makeCompound(shape.Solids)
    return shape


# Cut normals near a face's axis are made exactly parallel or perpendicular to it: OCC's
# analytic plane/quadric intersections lose the curve for planes a hair off those directions,
# and the search's normals, from the tessellation's boxes, are off the CAD axes by 1e-8 to 1e-3
# rad. Measured (swept by hand on OCC 7.6): a cone's hyperbola is lost for planes ~1e-10 to
# ~3e-8 rad off parallel to its axis (fuzz example 90, a turned frustum); a cylinder's two lines
# from ~1.6e-5 rad (below that OCC takes the plane as parallel) up to where the ellipse's
# semi-major axis R/angle falls under ~1e6 × the face's height (fuzz example 174, a 1.3 mm
# spherical shell with a hole: R 61.2 mm, a 1.5 mm band, lost at 1.6e-5 to 4e-5 rad; R 400 mm at
# up to 2.5e-4). Plane normals snap within SNAP_RAD, which moves a plane at most 1 µm per metre
# (a model without curved faces is searched with no margin); the axes of curved faces within
# the search's chord error over the model's diagonal: the plane then moves no point of the
# model further than the tessellation the search chopped may lie from the solid, which the
# search's printer margin already allows for (the connectors are placed on the plane as moved
# and checked on the B-rep).
SNAP_RAD = 1e-6


def snap_axes(shape):
    """The directions cut normals are snapped to, and how near (rad) they must be: ((k, 3)
    unit directions, (k,) angles) — the normals of the solid's planes (SNAP_RAD) and the axes
    of its cylinders, cones and tori (the search's chord error / the diagonal, at least
    SNAP_RAD), one of each, either sign."""
    curved_rad = max(SNAP_RAD, search_deflection(shape) / max(shape.BoundBox.DiagonalLength, 1e-9))
    found, limits = [], []
    for face in shape.Faces:
        kind = type(face.Surface).__name__
        if kind in ("Plane", "Cylinder", "Cone", "Toroid"):
            axis = face.Surface.Axis
            d = np.array([axis.x, axis.y, axis.z], float)
            d /= np.linalg.norm(d)
            limit = SNAP_RAD if kind == "Plane" else curved_rad
            same = [k for k, e in enumerate(found) if abs(d @ e) > 1 - 1e-15]
            if same:
                limits[same[0]] = max(limits[same[0]], limit)
            else:
                found.append(d)
                limits.append(limit)
    return np.array(found).reshape(-1, 3), np.array(limits, float)


def snapped_plane(normal, offset, axes, limits, pivot):
    """The plane n·x = offset with n made exactly parallel to an axis it is within that axis's
    limit (rad) of, or else exactly perpendicular to those it is within their limits of being
    perpendicular to, turned about the point of the plane nearest ``pivot`` (the model's centre:
    about the origin, a model far from it would move). Returns (normal (3,), offset)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    pivot = np.asarray(pivot, float)
    limits = np.broadcast_to(np.asarray(limits, float), (len(axes),))
    point = pivot - (n @ pivot - offset) * n
    dots = axes @ n if len(axes) else np.empty(0)
    parallel = np.flatnonzero(np.abs(dots) >= np.cos(limits))
    if len(parallel):
        snapped = np.sign(dots[parallel[0]]) * axes[parallel[0]]
    else:
        snapped = n.copy()
        basis = []
        for d in axes[np.abs(dots) <= np.sin(limits)]:      # Gram-Schmidt of the close ones
            for b in basis:
                d = d - (d @ b) * b
            if np.linalg.norm(d) > 1e-9:
                basis.append(d / np.linalg.norm(d))
        for b in basis:
            snapped -= (snapped @ b) * b
        snapped /= np.linalg.norm(snapped)
    return snapped, float(snapped @ point)


def halfspace(normal, offset, side, around):
    """The half-space side·(n·x − offset) ≥ 0 as an OCC solid. OCC builds it from a finite plane
    face, which must cover the shape being cut: the face is centred on the projection of the
    BoundBox ``around`` onto the plane and reaches past its diagonal."""
    n = App.Vector(*normal)
    centre = around.Center
    centre = centre - n * (n.dot(centre) - offset)
    size = around.DiagonalLength + 1.0
    face = Part.makePlane(2 * size, 2 * size, App.Vector(-size, -size, 0))
    face.Placement = App.Placement(centre, App.Rotation(App.Vector(0, 0, 1), n))
    return face.makeHalfSpace(centre + n * (side * size))


def boolean_fuzz(shape):
    """0.0 when OCC's exact booleans can be trusted on the solid, else the fuzzy value (mm) to
    cut it with: twice the largest tolerance of its vertices and edges, at least 1e-5 mm. OCC's
    own argument check (BOPAlgo_ArgumentAnalyzer, Part's check(True)) decides: on a solid it
    flags — NIST CTC-02, valid and closed, has self-intersecting vertices and curves 8 µm off
    their faces — exact commons gave all of a part, none of it, or 43 % too much; fuzzy ones
    at 16 µm (1e-3 was not enough) add up to the solid within 3e-6."""
    if not _check_errors(shape):
        return 0.0
    tolerances = [v.Tolerance for v in shape.Vertexes] + [e.Tolerance for e in shape.Edges]
    return max(2 * max(tolerances, default=0.0), 1e-5)


def cut_piece(source, steps, fuzzy=0.0):
    """The source solid intersected with a BSP cell: steps = [(normal, offset, side)], side −1 for
    the n·x ≤ offset half; ``fuzzy`` > 0: OCC's fuzzy booleans at that tolerance (mm; see
    boolean_fuzz). Returns a Solid, or a Compound of solids when the cell holds several."""
    shape = source.copy()  # OCC's booleans add p-curves to their arguments' edges in place
    for normal, offset, side in steps:
        tool = halfspace(normal, offset, side, source.BoundBox)
        kept = shape.common(tool, fuzzy) if fuzzy else shape.common(tool)
        if not kept.Solids:
            raise ShapeError("the cut planes leave nothing of this piece; move or delete a plane")
        shape = kept
    solids = shape.Solids
    return solids[0] if len(solids) == 1 else Part.makeCompound(solids)


def rotated_box(shape, rotation, deflection=None):
    """(low (3,), high (3,)): an axis-aligned box around the shape after the rotation (3, 3), the
    tighter, per side, of two. OCC's optimal box bounds the surfaces themselves (its quick
    BoundBox bounds their control nets and overstated a turned piece by 7 mm on the sample
    bracket), but bounds a face by the box of its trimmed parameter range: a sphere patch cut by
    planes was bounded as 236 mm of sphere for a 114 mm piece (found by make fuzz). The
    tessellation at ``deflection`` (default search_deflection) lies on the surface, within its
    chord_error of every point of it."""
    deflection = deflection or search_deflection(shape)
    vertices, _ = tessellate(shape, deflection)
    error = chord_error(shape, deflection)
    turned = shape.copy()
    turned.transformShape(to_matrix(rotation))
    box = turned.optimalBoundingBox()
    points = np.asarray(vertices, float) @ np.asarray(rotation, float).T
    low = np.maximum([box.XMin, box.YMin, box.ZMin], points.min(axis=0) - error)
    high = np.minimum([box.XMax, box.YMax, box.ZMax], points.max(axis=0) + error)
    return low, high


def to_matrix(rotation, translation=(0.0, 0.0, 0.0)):
    """A FreeCAD Matrix from a rotation (3, 3) and translation (3,)."""
    r, t = np.asarray(rotation, float), translation
    return App.Matrix(*r[0], t[0], *r[1], t[1], *r[2], t[2], 0.0, 0.0, 0.0, 1.0)


def print_pose(shape, printer, known_frames=(), added=(), memo=None):
    """How the piece ``shape`` with the solids ``added`` fused on (its pegs and keys) goes on the
    printer's bed (see core.obb.print_pose): frames are chosen on the tessellation, extents
    measured on the B-rep. The added solids are measured on their own: what a later boolean
    takes out (a socket) only lowers the extents, so these bound the joined piece's (and equal
    them but where a socket breaks through an extreme face). ``memo``: a dict kept with this
    very ``shape``, where its tessellation and its boxes wait for the next connector edit
    (a 25-piece chair spent 2.2 s of a 5.8 s clearance edit remeasuring unchanged pieces)."""
    memo = {} if memo is None else memo
    if "vertices" not in memo:
        deflection = search_deflection(shape)
        memo["vertices"] = tessellate(shape, deflection)[0]
        memo["deflection"] = deflection
    added_points = [np.array([v.Point for v in solid.Vertexes], float).reshape(-1, 3)
                    for solid in added]
    vertices = np.vstack([memo["vertices"], *added_points])
    boxes = memo.setdefault("boxes", {})

    def extents(rotation):
        key = np.asarray(rotation, float).tobytes()
        if key not in boxes:
            boxes[key] = rotated_box(shape, rotation, memo["deflection"])
        low, high = boxes[key]
        for solid in added:
            turned = solid.copy()
            turned.transformShape(to_matrix(rotation))
            box = turned.optimalBoundingBox()
            low = np.minimum(low, [box.XMin, box.YMin, box.ZMin])
            high = np.maximum(high, [box.XMax, box.YMax, box.ZMax])
        return high - low

    return obb.print_pose(vertices, printer, known_frames, measure=extents)
