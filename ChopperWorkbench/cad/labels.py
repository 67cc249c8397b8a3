"""Piece numbers debossed into flat cut faces, where they do not show once the model is glued.

A label such as "7→3" (this piece is 7, the cut it sits on joins piece 3) is laid out in 2-D on
the cut face's plane, in a frame (u, v) that reads correctly from outside the piece, clear of the
face's edges and of the connectors by MinWall, then cut DEPTH_MM into the piece: as an exact
OCC cut for B-rep pieces, with manifold3d for mesh pieces. DejaVu Sans Bold (and
Part.makeWireString, from FreeCAD 0.20 on) draws the arrow U+2192; callers may use ">" with a
font that lacks it. Lengths in mm. A label that cannot be placed raises LabelSkipped, never fatal.
"""

import functools
import math
import os
import shutil
import subprocess

import numpy as np
import shapely
import shapely.ops
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

import FreeCAD as App
import Part

DEPTH_MM = 0.6
MIN_HEIGHT_MM = 5.0
MAX_HEIGHT_MM = 12.0
KEEPOUT_STEP_MM = 0.5       # a socket's clearance, as labels keep clear of it, is rounded up to this

_FONTS = ("/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf",
          "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf")
_ANGLES = (0.0, 90.0, -90.0, 45.0, -45.0, 30.0, -30.0, 60.0, -60.0)
# The tool starts this far outside the face, so the cut never has faces coplanar with the piece.
_LIFT = 0.2
# Fonts are drawn at this size and scaled: makeWireString's curves are discretised at this scale.
_DRAW_SIZE = 10.0
_RESOLUTION = 0.1       # the height search stops when the bracket is this narrow


class LabelSkipped(Exception):
    """The one-line reason a label was not placed."""


def font_path():
    """The font file: DejaVu Sans Bold (Debian's fonts-dejavu-core), else what fontconfig finds
    for it, else None (then labels are skipped, saying so)."""
    for path in _FONTS:
        if os.path.isfile(path):
            return path
    if shutil.which("fc-match"):
        try:
            found = subprocess.run(["fc-match", "-f", "%{file}", "DejaVu Sans:bold"],
                                   capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return None
        if found and os.path.isfile(found):
            return found
    return None


def plane_frame(normal, offset):
    """(origin (3,), u (3,), v (3,), n (3,)): a right-handed frame on the plane n·x = offset,
    n the face's OUTWARD normal (pointing out of the piece), u × v = n, so text laid along u/v
    reads correctly when you look at the face from outside the piece: v is as near world +z as
    the plane allows (+y on horizontal faces), u is then the viewer's right."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    up = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = up - up.dot(n) * n
    v /= np.linalg.norm(v)
    return offset * n, np.cross(v, n), v, n


def _to_uv(points, frame):
    origin, u, v, _ = frame
    rel = np.asarray(points, float) - origin
    return np.column_stack([rel @ u, rel @ v])


def cut_face_region(shape, normal, offset, tolerance=1e-6, deflection=0.01):
    """The union (shapely Polygon/MultiPolygon in the frame's (u, v)) of the B-rep faces of
    `shape` (a Part solid or compound) that lie on the plane n·x = offset (planar faces whose
    plane coincides within tolerance and whose outward normal is n), holes included. Curved
    edges are discretised to `deflection`."""
    frame = plane_frame(normal, offset)
    n = frame[3]
    polygons = []
    for face in shape.Faces:
        if not isinstance(face.Surface, Part.Plane):
            continue
        points = np.array([tuple(p.Point) for p in face.Vertexes])
        if (np.abs(points @ n - offset).max() > tolerance
                or np.dot(tuple(face.normalAt(0, 0)), n) < 1 - 1e-9):
            continue
        rings = [_to_uv([tuple(p) for p in wire.discretize(Deflection=deflection)], frame)
                 for wire in face.Wires]
        # even-odd over the face's wires: the outer one encloses, the others are holes
        area = _even_odd([_ring(r) for r in rings])
        polygons.append(shapely.make_valid(area) if not area.is_valid else area)
    return _polygonal(shapely.union_all(polygons) if polygons else Polygon())


def mesh_cut_face_region(mesh, normal, offset, tolerance=1e-6):
    """Same for a trimesh.Trimesh: the union of its triangles lying in the plane (facing n)."""
    frame = plane_frame(normal, offset)
    n = frame[3]
    triangles = np.asarray(mesh.triangles, float)
    on_plane = (np.abs(triangles @ n - offset).max(axis=1) <= tolerance) & \
               (np.asarray(mesh.face_normals) @ n > 0.5)
    if not on_plane.any():
        return Polygon()
    flat = _to_uv(triangles[on_plane].reshape(-1, 3), frame).reshape(-1, 3, 2)
    return _polygonal(shapely.union_all(shapely.polygons(flat)))


def _ring(points):
    """The polygon a closed wire's discretisation bounds. Its last point repeats the first up to
    round-off (1e-13 on a bracket's face), which would close the ring with a spike, making the
    polygon invalid and GEOS's overlay fail: points closer than that to the one before go."""
    points = np.asarray(points, float)
    scale = 1e-9 * max(1.0, float(np.abs(points).max())) if len(points) else 0.0
    keep = np.ones(len(points), bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > scale
    points = points[keep]
    if len(points) > 1 and np.linalg.norm(points[-1] - points[0]) <= scale:
        points = points[:-1]
    if len(points) < 3:
        return Polygon()
    polygon = Polygon(points)
    return polygon if polygon.is_valid else _polygonal(shapely.make_valid(polygon))


def _even_odd(polygons):
    """The area inside an odd number of the polygons: a glyph's or face's wires, outer and holes
    (and islands in holes) alike, whatever their orientation."""
    return functools.reduce(shapely.symmetric_difference, polygons, Polygon())


def _polygonal(geometry):
    """Only the areal part of a geometry (a union can leave stray lines or points)."""
    if isinstance(geometry, (Polygon, MultiPolygon)):
        return geometry
    parts = [g for g in getattr(geometry, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
    return shapely.union_all(parts) if parts else Polygon()


def text_outline(text, height, font=None):
    """shapely (Multi)Polygon of the text's glyphs (Part.makeWireString, wires → faces; holes of
    letters like 0, 4, 6, 8, 9 kept as holes) scaled so that the outline's box is `height` tall,
    its box's centre at (0, 0)."""
    font = font or font_path()
    if not font:
        raise LabelSkipped("no font for labels (install fonts-dejavu-core)")
    glyphs = []
    for glyph in Part.makeWireString(text, font, _DRAW_SIZE, 0.0):
        rings = [np.array([(p.x, p.y) for p in wire.discretize(Deflection=_DRAW_SIZE * 5e-4)])
                 for wire in glyph]
        shape = _even_odd([_ring(r) for r in rings])
        glyphs.append(shape if shape.is_valid else shapely.make_valid(shape))
    outline = _polygonal(shapely.union_all(glyphs)) if glyphs else Polygon()
    if outline.is_empty:
        raise LabelSkipped(f"the font draws nothing for {text!r}")
    x0, y0, x1, y1 = outline.bounds
    scale = height / (y1 - y0)
    outline = affinity.translate(outline, -(x0 + x1) / 2, -(y0 + y1) / 2)
    return affinity.scale(outline.simplify(_DRAW_SIZE * 2e-4), scale, scale, origin=(0, 0))


def place(region, keepouts, text, min_wall, min_height=MIN_HEIGHT_MM, max_height=MAX_HEIGHT_MM,
          font=None):
    """Where the text goes: (outline polygon placed in (u, v), height), the largest height in
    [min_height, max_height] (bisection) for which some pose fits: the placed outline buffered
    by min_wall lies inside `region` minus the `keepouts` (shapely geometries in (u, v): the
    connectors' footprints, already grown by their own walls by the caller).

    Poses tried: the angles of _ANGLES (upright first, so it wins at equal height) and the clear
    area's long axis, each at the points of a grid over the clear area, nearest its middle first
    (its centroid, or its pole of inaccessibility when the centroid is near an edge or outside).
    Among the poses of the final height and angle, the one farthest from the edges and
    connectors is taken, so the label sits in the middle of its room. Raises LabelSkipped when
    even min_height does not fit."""
    free = _polygonal(region.difference(shapely.union_all(list(keepouts))) if keepouts
                      else region)
    # the outline's vertices must lie in `clear`: a cheap necessary test before the exact one
    clear = _polygonal(free.buffer(-min_wall)) if not free.is_empty else free
    base = text_outline(text, 1.0, font)
    fit = None
    if not clear.is_empty:
        fit = _fit(free, clear, base, max_height, min_wall) or \
            _fit(free, clear, base, min_height, min_wall)
    if fit is None:
        across = 2 * _inradius(clear) if not clear.is_empty else 0.0
        raise LabelSkipped(f"no room for a label of at least {min_height:g} mm on the cut face: "
                           f"its widest spot {min_wall:g} mm clear of the edges and connectors "
                           f"is {across:.1f} mm across")
    if fit[1] < max_height:
        low, high = min_height, max_height
        while high - low > _RESOLUTION:
            middle = (low + high) / 2
            attempt = _fit(free, clear, base, middle, min_wall)
            low, high, fit = (middle, high, attempt) if attempt else (low, middle, fit)
    # The pose of that height and angle farthest from the edges; its finer grid of centres may
    # miss the narrow room the first pose found (a thin shell's cut face): then that one.
    centred = _fit(free, clear, base, fit[1], min_wall, angles=(fit[2],), centre=True)
    return (centred or fit)[:2]


def _inradius(area):
    largest = max(getattr(area, "geoms", [area]), key=lambda g: g.area)
    return shapely.ops.polylabel(largest, 0.05).distance(largest.exterior) if largest.area else 0


def _angles(clear):
    """_ANGLES and the clear area's long axis, folded into [-90°, 90°) so the text is never
    upside down."""
    corners = np.array(clear.minimum_rotated_rectangle.exterior.coords)[:3]
    sides = np.diff(corners, axis=0)
    long = sides[np.argmax(np.hypot(*sides.T))]
    axis = round((np.degrees(np.arctan2(long[1], long[0])) + 90) % 180 - 90, 6)
    return _ANGLES + (() if np.isclose(_ANGLES, axis).any() else (axis,))


def _fit(free, clear, base, height, min_wall, angles=None, centre=False):
    """(placed outline, height, angle) of the first pose of `height` that fits (trying
    `angles`, default _angles), or of the one farthest from the edges when `centre`; None if
    none fits."""
    largest = max(getattr(clear, "geoms", [clear]), key=lambda g: g.area)
    pole = shapely.ops.polylabel(largest, 0.05)
    # a convex face's pole may lie anywhere along its midline; its centroid is the middle
    middle = largest.centroid
    if not largest.contains(middle) or \
            middle.distance(largest.boundary) < 0.5 * pole.distance(largest.boundary):
        middle = pole
    middle = np.array(middle.coords[0])
    x0, y0, x1, y1 = clear.bounds
    step = max(height / (8 if centre else 4), np.sqrt(clear.area / 4000))
    grid = np.stack(np.meshgrid(np.arange(x0, x1 + step, step), np.arange(y0, y1 + step, step)),
                    -1).reshape(-1, 2)
    centres = np.vstack([middle, grid[shapely.contains_xy(clear, grid[:, 0], grid[:, 1])]])
    centres = centres[np.argsort(np.hypot(*(centres - middle).T), kind="stable")]
    shapely.prepare(clear)
    for angle in angles or _angles(clear):
        outline = affinity.rotate(affinity.scale(base, height, height, origin=(0, 0)), angle,
                                  origin=(0, 0))
        vertices = shapely.get_coordinates(outline.boundary)
        sample = vertices[:: max(1, len(vertices) // 24)]
        candidates = centres
        for batch in (sample, vertices):     # most candidates fail on the sample already
            points = (candidates[:, None, :] + batch[None, :, :]).reshape(-1, 2)
            inside = shapely.contains_xy(clear, points[:, 0], points[:, 1])
            candidates = candidates[inside.reshape(len(candidates), -1).all(axis=1)]
            if not len(candidates):
                break
        if centre and len(candidates):
            points = (candidates[:, None, :] + sample[None, :, :]).reshape(-1, 2)
            room = shapely.distance(shapely.points(points), free.boundary).reshape(
                len(candidates), -1)
            # the most room to the nearest edge first; among (nearly) equal ones (along a long
            # face) the one nearest the middle
            order = np.lexsort((np.hypot(*(candidates - middle).T),
                                -np.round(room.min(axis=1), 1)))
            candidates = candidates[order]
        for offset in candidates[:50]:
            placed = affinity.translate(outline, *offset)
            if placed.buffer(min_wall).within(free):
                return placed, height, angle
    return None


def _polygons(outline):
    return list(getattr(outline, "geoms", [outline]))


def _prisms(normal, offset, outline, top, bottom):
    """The outline's polygons as prisms from ``top`` to ``bottom`` (mm along the outward normal,
    from the plane): exact B-rep, faces from the rings, extruded."""
    origin, u, v, n = plane_frame(normal, offset)
    start = origin + top * n

    def wire(ring):
        points = [App.Vector(*(start + x * u + y * v)) for x, y in np.asarray(ring.coords)]
        return Part.makePolygon(points[:-1] + points[:1])

    push = App.Vector(*((bottom - top) * n))
    return [Part.Face([wire(p.exterior)] + [wire(r) for r in p.interiors],
                      "Part::FaceMakerBullseye").extrude(push) for p in _polygons(outline)]


def solid_behind(shape, normal, offset, outline, depth, wall, fuzz=0.0):
    """Whether the solid holds ``wall`` mm of material all the way behind a label ``depth`` deep:
    the slab under the label lies wholly in it (a common of the small slab: a third of the
    time of cutting the piece)."""
    slab = _prisms(normal, offset, outline, -depth, -depth - wall)
    inside = shape.common(slab, fuzz).Volume if fuzz else shape.common(slab).Volume
    return inside >= (1 - 1e-3) * sum(s.Volume for s in slab)


def deboss_solids(shape, labels, depth=DEPTH_MM, fuzz=0.0):
    """deboss_solid for several placed labels [(normal, offset, outline)] in one cut; ``fuzz``:
    the Chop's BooleanFuzz (0: exact)."""
    tools = [t for normal, offset, outline in labels
             for t in _prisms(normal, offset, outline, _LIFT, -depth)]
    result = shape.cut(tools, fuzz) if fuzz else shape.cut(tools)
    if len(result.Solids) == 1:
        result = result.Solids[0]
    if not result.isValid():
        raise LabelSkipped("the labels' cut made an invalid solid")
    return result


def deboss_solid(shape, normal, offset, outline, depth=DEPTH_MM):
    """The solid `shape` with the placed outline (from `place`) cut `depth` into it from the
    plane (into the piece, i.e. along −normal). Exact B-rep: faces from the outline's rings on
    the plane (lifted clear of it), extruded along −normal, one cut. Returns the new shape (the
    solid itself when the cut leaves one); raises LabelSkipped if OCC's result is not valid."""
    return deboss_solids(shape, [(normal, offset, outline)], depth)


def _mesh_prism(normal, offset, outline, top, bottom):
    """The outline as a manifold3d prism from ``top`` to ``bottom`` (mm along the outward
    normal, from the plane)."""
    import manifold3d
    origin, u, v, n = plane_frame(normal, offset)
    # manifold3d fills with the positive rule: outer rings counter-clockwise, holes clockwise
    rings = [np.asarray(ring.coords)[:-1] for p in _polygons(outline)
             for oriented in [orient(p, 1.0)] for ring in [oriented.exterior, *oriented.interiors]]
    prism = manifold3d.Manifold.extrude(manifold3d.CrossSection(rings), top - bottom)
    # local z runs from bottom to top along n: (u, v, n) is right-handed, so no mirroring
    return prism.transform(np.column_stack([u, v, n, origin + bottom * n]))


ARROW = "\u2192"       # "7→3": piece 7, joined to piece 3 across this face


def keepouts(normal, offset, connectors):
    """Discs (u, v) around the connectors on a cut plane, [(centre (3,) mm, circumradius,
    clearance, peg: bool)]: their holes or pegs with clearance (a key: round its length), which
    a label must stay MinWall clear of."""
    frame = plane_frame(normal, offset)
    discs = []
    for centre, radius, clearance, peg in connectors:
        # a peg's footprint is its own size; a socket, groove or hole (a dowel's, on either
        # piece) is a clearance larger: rounded up to KEEPOUT_STEP_MM, so that an edit of the
        # clearance by a tenth leaves the labels where they were, and their cuts with them
        grown = 0.0 if peg else math.ceil(clearance / KEEPOUT_STEP_MM) * KEEPOUT_STEP_MM
        discs.append(shapely.Point(_to_uv([tuple(centre)], frame)[0]).buffer(radius + grown))
    return discs


def _memoized(memo, key, make):
    """make(), or what it gave (or raised: a LabelSkipped) for ``key`` before in ``memo``."""
    if memo is None:
        return make()
    if key not in memo:
        try:
            memo[key] = make()
        except LabelSkipped as reason:
            memo[key] = reason
    if isinstance(memo[key], LabelSkipped):
        raise memo[key]
    return memo[key]


def label_piece(piece, shape, faces, mesh=None, height=MAX_HEIGHT_MM, depth=DEPTH_MM,
                memo=None):
    """The piece's shape (or ``mesh``, a trimesh, for a mesh piece) with a label debossed into
    each of its cut ``faces`` ([(cut plane, outward normal, offset, text, connectors on it)]:
    features.Piece.label_faces), clear of connectors (keepouts) and edges by the chop's MinWall
    and with at least MinWall of material behind it; returns (shape or mesh, notes, removed volume mm³,
    placed), placed: per label {"text", "frame": [origin, u, v, n], "depth", "lift",
    "polygons": [[outer ring, hole rings…]]} (chop.scad cuts the same). A label without room is
    a note ("Cut 2: skipped: …"), never an error. Each label keeps MinWall from its own face's
    edges, so labels on faces that meet never touch: a solid's are placed on the piece as it is
    and cut in one boolean. ``memo``: a dict kept with this very B-rep ``shape``, in which each
    region, placement, check and cut is done once for the same inputs (an edit of a clearance
    moves a label only if its keep-outs now reach it)."""
    wall = piece.Chop.MinWall.Value
    if mesh is not None:
        memo = None
    notes, found = [], []
    for plane, normal, offset, text, connectors in faces:
        try:
            plane_key = (*map(float, normal), float(offset))
            region = _memoized(memo, ("region", plane_key), lambda: (
                mesh_cut_face_region(mesh, normal, offset) if mesh is not None
                else cut_face_region(shape, normal, offset)))
            if region.is_empty:
                continue        # an earlier cut's plane that this piece does not reach
            discs = keepouts(normal, offset, connectors)
            outline, size = _memoized(
                memo, ("place", region.wkb, tuple(d.wkb for d in discs), text, wall, height),
                lambda: place(region, discs, text, wall, max_height=max(height, MIN_HEIGHT_MM)))
            found.append((plane, normal, offset, text, outline, size))
        except LabelSkipped as reason:
            notes.append(f"{plane.Label}: '{text}' skipped: {reason}")
    if mesh is not None and found:
        from ..core import meshcut
        solid = meshcut.to_manifold(mesh)       # once for every label's check
    fuzz = 0.0 if mesh is not None else piece.Chop.BooleanFuzz.Value
    kept = [f for f in found if _memoized(
        memo, ("behind", *map(float, f[1]), float(f[2]), f[4].wkb, depth, wall, fuzz),
        lambda: _thick_behind(shape, solid if mesh is not None else None, f, depth, wall, fuzz))]
    for plane, _, _, text, _, _ in found:
        if not any(k[0] is plane for k in kept):
            notes.append(f"{plane.Label}: '{text}' skipped: less than {depth:g} + {wall:g} mm "
                         "(MinWall) of material behind the cut face")
    removed = 0.0
    if kept and mesh is not None:   # manifold3d rounds the outline (Clipper2): measure it
        from ..core import meshcut
        solid = meshcut.to_manifold(mesh)
        for _, normal, offset, _, outline, _ in kept:
            solid = solid - _mesh_prism(normal, offset, outline, _LIFT, -depth)
        before, mesh = mesh.volume, meshcut.from_manifold(solid)
        removed = before - mesh.volume
    elif kept:
        try:
            cuts = [(n, d, outline) for _, n, d, _, outline, _ in kept]
            key = tuple((*map(float, n), float(d), o.wkb) for n, d, o in cuts)
            shape = _memoized(memo, ("deboss", key, depth, fuzz),
                              lambda: deboss_solids(shape, cuts, depth, fuzz))
            removed = sum(outline.area for *_, outline, _ in kept) * depth
        except LabelSkipped as reason:
            notes += [f"{plane.Label}: '{text}' skipped: {reason}" for plane, _, _, text, _, _
                      in kept]
            kept = []
    placed = []
    for plane, normal, offset, text, outline, size in kept:
        notes.append(f"{plane.Label}: '{text}' {size:.1f} mm")
        placed.append({"text": text, "depth": depth, "lift": _LIFT,
                       "frame": [list(map(float, a)) for a in plane_frame(normal, offset)],
                       "polygons": [[np.asarray(r.coords)[:-1].tolist()
                                     for r in (p.exterior, *p.interiors)]
                                    for p in _polygons(outline)]})
    return (mesh if mesh is not None else shape), notes, removed, placed


def _thick_behind(shape, solid, found, depth, wall, fuzz=0.0):
    """Whether a label (found: plane, normal, offset, text, outline, size) has ``wall`` of
    material behind it in the B-rep ``shape``, or the manifold3d ``solid`` of a mesh piece."""
    _, normal, offset, _, outline, _ = found
    if solid is not None:
        slab = _mesh_prism(normal, offset, outline, -depth, -depth - wall)
        return (solid ^ slab).volume() >= (1 - 1e-3) * slab.volume()
    return solid_behind(shape, normal, offset, outline, depth, wall, fuzz)
