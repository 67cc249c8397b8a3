"""The pose a piece prints best in: on the bed by a flat face (a cut face when it is as good),
with the least area that needs support, never standing on a peg, and fitting the printer.

Works on any piece's triangles (a solid's tessellation or a mesh piece): the candidates are the
directions the piece can rest on (its convex hull's facets, its cut faces' outward normals, the
axes of the pose the search fitted it in); each is scored by what a slicer would do with it."""

from dataclasses import dataclass, field

import numpy as np
import trimesh

from . import obb

# Faces leaning out more than this from vertical, facing down, need support: PrusaSlicer's stock
# profiles support slopes flatter than 50° from horizontal, so a 45° face gets support.
OVERHANG_DEG = 40.0
# A peg pointing down more than this below horizontal would stand on the bed or need support.
PEG_DOWN_DEG = 15.0
HULL_DIRECTIONS = 32    # the largest convex-hull facets tried as the face on the bed
# Support volumes (support_volume: what the slicer fills) within SUPPORT_TIE_MM3 or
# SUPPORT_TIE_FRACTION of the piece's box (round-off), or within SUPPORT_CLOSE of the least,
# count as equal: then a cut face on the bed, a larger face on the bed win.
SUPPORT_TIE_MM3, SUPPORT_TIE_FRACTION, SUPPORT_CLOSE = 100.0, 1e-4, 0.1
TALL_RATIO = 3.0        # a pose higher than this × its base's short side is avoided
FLAT_FRACTION = 0.002   # a bed contact below this fraction of the piece's area is not a flat face


@dataclass
class Pose:
    """rotation: (3, 3) world → print coordinates (the bed is z = min, facing +z);
    down: the world direction that points into the bed; contact_mm2: area of the faces lying
    on the bed; cut: index of the cut face on the bed (into the ``cuts`` given), or None;
    support_mm2: area of the faces that need support (steeper than OVERHANG_DEG from vertical,
    facing down, not on the bed); overhang_max_deg: the steepest downward face not on the bed
    (0: none faces down); extents: (3,) mm on the printer; fits; on_peg: a peg points down;
    flat: the contact is a face, not a point or an edge; support_mm3: support_volume;
    tall: higher than TALL_RATIO × the short side of what rests on the bed (it may topple or
    wobble while printing)."""
    rotation: np.ndarray
    down: np.ndarray
    contact_mm2: float
    cut: object
    support_mm2: float
    overhang_max_deg: float
    extents: np.ndarray
    fits: bool
    on_peg: bool
    flat: bool = True
    support_mm3: float = 0.0
    tall: bool = False
    on_bed: np.ndarray = field(default=None, repr=False)     # (m,) the triangles on the bed


class Triangles:
    """A piece's triangles with what every pose needs of them: unit normals, areas."""

    def __init__(self, vertices, faces):
        self.vertices = np.asarray(vertices, float)
        self.faces = np.asarray(faces, np.int64).reshape(-1, 3)
        corners = self.vertices[self.faces]
        cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        doubled = np.linalg.norm(cross, axis=1)
        self.areas = doubled / 2
        self.normals = cross / np.where(doubled > 0, doubled, 1.0)[:, None]
        self.total_area = float(self.areas.sum())
        # a face on the bed: all its corners within this of the lowest point
        self.bed_tolerance = max(1e-3, 1e-5 * float(np.ptp(self.vertices, axis=0).max()
                                                    if len(self.vertices) else 0.0))


def rotation_down(down, points):
    """A rotation (3, 3, world → print) that turns ``down`` onto −z, its in-plane axes along the
    minimum-area rectangle of the points seen from above (obb.frame_with_axis)."""
    frame = obb.frame_with_axis(-np.asarray(down, float), points)   # rows: up, a, b
    rotation = np.stack([frame[1], frame[2], frame[0]])
    if np.linalg.det(rotation) < 0:
        rotation[1] = -rotation[1]
    return rotation


def evaluate(tri, rotation, pegs=(), cuts=(), overhang_deg=OVERHANG_DEG, extents=None,
             printer=None):
    """The Pose of the piece turned by ``rotation`` (world → print). ``pegs``: (k, 3) the
    directions its pegs and keys point out of it; ``cuts``: [(outward normal, offset)] of its
    cut faces; ``extents``: the real extents there (a B-rep's, default the triangles')."""
    rotation = np.asarray(rotation, float)
    down = -rotation[2]
    heights = tri.vertices @ down                  # larger: lower on the bed
    lowest = heights.max() if len(heights) else 0.0
    on_bed_vertex = heights >= lowest - tri.bed_tolerance
    facing = tri.normals @ down                    # sin of the angle below horizontal
    on_bed = on_bed_vertex[tri.faces].all(axis=1) & (facing > np.cos(np.radians(1.0)))
    hanging = (facing > 0) & ~on_bed & (tri.areas > 0)
    steep = hanging & (facing > np.sin(np.radians(overhang_deg)))
    overhang = float(np.degrees(np.arcsin(np.clip(facing[hanging].max(), -1, 1)))) \
        if hanging.any() else 0.0
    contact = float(tri.areas[on_bed].sum())
    cut = None
    for k, (normal, offset) in enumerate(cuts):
        if np.dot(normal, down) > 1 - 1e-9 and abs(offset - lowest) <= tri.bed_tolerance \
                and contact > 0:
            cut = k
            break
    pegs = np.asarray(pegs, float).reshape(-1, 3)
    on_peg = bool(len(pegs) and (pegs @ down > np.sin(np.radians(PEG_DOWN_DEG))).any())
    if extents is None:
        turned = tri.vertices @ rotation.T
        extents = np.ptp(turned, axis=0) if len(turned) else np.zeros(3)
    extents = np.asarray(extents, float)
    fits = printer is None or bool(np.all(extents <= np.asarray(printer, float) + 1e-6))
    base = tri.vertices[tri.faces[on_bed].ravel()] @ rotation[:2].T
    short = float(np.ptp(base, axis=0).min()) if len(base) else 0.0
    return Pose(rotation, down, contact, cut, float(tri.areas[steep].sum()), overhang, extents,
                fits, on_peg, contact >= FLAT_FRACTION * tri.total_area,
                _held_volume(tri, heights, lowest, facing, overhang_deg),
                extents[2] > TALL_RATIO * short, on_bed)


def support_volume(tri, down, overhang_deg=OVERHANG_DEG):
    """mm³ a slicer fills with support under the piece resting on its lowest point with ``down``
    (3,) into the bed: each face leaning out more than ``overhang_deg`` from vertical and facing
    down, not on the bed, times the height of its centre above the bed, over its area seen from
    below. What support costs grows with that volume: a face held up 100 mm from the bed takes
    ten times the filament of one at 10 mm."""
    down = np.asarray(down, float)
    heights = tri.vertices @ down
    return _held_volume(tri, heights, heights.max() if len(heights) else 0.0,
                        tri.normals @ down, overhang_deg)


def _held_volume(tri, heights, lowest, facing, overhang_deg):
    """support_volume from the pose's vertex heights along down, the lowest of them and each
    face's normal · down."""
    steep = facing > np.sin(np.radians(overhang_deg))
    above = lowest - heights[tri.faces].mean(axis=1)
    held = steep & (above > tri.bed_tolerance)
    return float(np.sum(tri.areas[held] * facing[held] * above[held]))


def search_cost(tri, pose):
    """mm³ of support the search counts for a pose: its support volume, or, when it rests on a
    point or an edge rather than a face (not flat: the slicer must hold up its underside from
    the first layer), the volume under every face that faces down at all."""
    return pose.support_mm3 if pose.flat else support_volume(tri, pose.down, 0.0)


def frame_support(tri, frame, extents, printer, overhang_deg=OVERHANG_DEG):
    """search_cost (mm³) of the best of the six poses that lay a box ``frame`` (rows: axes) of
    ``extents`` on the printer with a face of it on the bed, among those the box fits in (all
    six when ``printer`` is None); inf when it fits in none."""
    best = np.inf
    for axis in range(3):
        bed = np.sort(np.delete(np.asarray(extents, float), axis))
        if printer is not None and (extents[axis] > printer[2] + 1e-6
                                    or np.any(bed > np.sort(printer[:2]) + 1e-6)):
            continue
        for sign in (1.0, -1.0):
            down = sign * np.asarray(frame[axis], float)
            a, b = (np.asarray(frame[k], float) for k in range(3) if k != axis)
            rotation = np.stack([a, b, -down])
            if np.linalg.det(rotation) < 0:
                rotation[0] = -rotation[0]
            best = min(best, search_cost(tri, evaluate(tri, rotation, overhang_deg=overhang_deg)))
    return best


def cut_face_support(tri, downs, printer, overhang_deg=OVERHANG_DEG):
    """search_cost (mm³) of the best pose among those that rest the piece on one of ``downs``
    (outward normals of its cut faces) and fit the printer (either turn in the bed's plane; any
    pose when ``printer`` is None); inf when none does."""
    best = np.inf
    for down in downs:
        rotation = rotation_down(down, tri.vertices)
        for turn in (rotation, np.stack([rotation[1], -rotation[0], rotation[2]])):
            pose = evaluate(tri, turn, overhang_deg=overhang_deg, printer=printer)
            if pose.fits:
                best = min(best, search_cost(tri, pose))
    return best


def candidate_downs(tri, cuts=(), frames=()):
    """Unit directions the piece may rest on: its cut faces' outward normals, the largest facets
    of its convex hull (the only faces that can lie flat on a bed) and ± each axis of the given
    frames (rows)."""
    downs = [np.asarray(n, float) for n, _ in cuts]
    try:
        hull = trimesh.convex.convex_hull(tri.vertices)
        areas = hull.facets_area if len(hull.facets) else np.zeros(0)
        normals = hull.facets_normal if len(hull.facets) else np.zeros((0, 3))
        # triangles of the hull that are in no facet are facets of their own
        single = np.setdiff1d(np.arange(len(hull.faces)),
                              np.concatenate(hull.facets) if len(hull.facets) else [])
        areas = np.concatenate([areas, hull.area_faces[single]])
        normals = np.concatenate([normals, hull.face_normals[single]])
        for i in np.argsort(-areas)[:HULL_DIRECTIONS]:
            downs.append(normals[i])
    except Exception:   # a flat or degenerate point set has no hull: the frames remain
        pass
    for frame in frames:
        for axis in np.asarray(frame, float):
            downs += [axis, -axis]
    unique = []
    for d in downs:
        d = d / np.linalg.norm(d)
        if not any(np.dot(d, u) > 1 - 1e-9 for u in unique):
            unique.append(d)
    return unique


def best_pose(vertices, faces, printer, pegs=(), cuts=(), rotations=(), measure=None,
              overhang_deg=OVERHANG_DEG):
    """The Pose to print the piece in. Candidates: each of candidate_downs (with ``rotations``'
    axes: the pose the search fitted it in) with its in-plane turn and that turn swapped, and the
    ``rotations`` themselves. Of those that fit (``measure(rotation)``: the real extents, checked
    for the chosen one only; default the triangles'), prefer in order: not standing on a peg,
    a flat face on the bed (a piece balanced on an edge does not slice without supports), not
    tall, the least support volume (ties: SUPPORT_TIE_MM3, SUPPORT_TIE_FRACTION,
    SUPPORT_CLOSE), a cut face on the bed, the larger face on the bed. When nothing fits
    (cannot happen for a piece the chop made) the least oversize pose is returned, fits
    False."""
    tri = Triangles(vertices, faces)
    printer = np.asarray(printer, float)
    turns = [np.asarray(r, float) for r in rotations]
    for down in candidate_downs(tri, cuts, turns):
        turns.append(rotation_down(down, tri.vertices))
    poses = [evaluate(tri, t, pegs, cuts, overhang_deg, printer=printer)
             for r in turns for t in (r, np.stack([r[1], -r[0], r[2]]))]
    fitting = [p for p in poses if p.fits]
    box = float(np.prod(np.ptp(tri.vertices, axis=0))) if len(tri.vertices) else 0.0
    while fitting:
        rank = min((p.on_peg, not p.flat, p.tall) for p in fitting)
        pool = [p for p in fitting if (p.on_peg, not p.flat, p.tall) == rank]
        tie = max(SUPPORT_TIE_MM3, SUPPORT_TIE_FRACTION * box)
        least = min(p.support_mm3 for p in pool)
        near = [p for p in pool if p.support_mm3 <= least + max(tie, SUPPORT_CLOSE * least)]
        choice = min(near, key=lambda p: (p.cut is None, -p.contact_mm2, p.support_mm3))
        if measure is None:
            return choice
        real = np.asarray(measure(choice.rotation), float)
        if np.all(real <= printer + 1e-6):
            choice.extents = real
            return choice
        fitting = [p for p in fitting if p is not choice]
    oversize = min(poses, key=lambda p: np.prod(np.maximum(p.extents / printer, 1.0)))
    oversize.fits = False
    return oversize
