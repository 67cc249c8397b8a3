"""All cuts of one part along one normal, measured together (paper §3.1: the objectives are
evaluated for every offset of a normal at once, outside the offset loop).

For each offset d the part splits into ``below`` (n·x <= d) and ``above``. Without building the
halves we get, exactly:
- their volumes, by the divergence theorem about a point on the plane, where the cap contributes
  nothing: whole triangles through prefix sums, straddling ones clipped;
- their extents in a few frames, from prefix extrema of the vertices sorted along n plus the points
  where edges cross the plane (together they are exactly the halves' vertices);
- the seam: the segments where straddling triangles meet the plane, with their penalty;
and, approximately (on a grid in the plane, against the distance field):
- interior samples of each cross-section, its connected components and connector sites;
- whether the cut leaves a thin fin (fragility)."""

from dataclasses import dataclass

import math

import numpy as np
import shapely
from scipy import ndimage
from shapely.geometry import MultiPolygon, Polygon

from . import obb
from .part import MeshArrays


@dataclass
class Sections:
    """Grid samples inside the cross-sections of one batch (all offsets of one normal)."""
    points: np.ndarray      # (K, 3) mm, on the planes, inside the part
    index: np.ndarray       # (K,) which offset each sample is on
    component: np.ndarray   # (K,) connected component, numbered across the whole batch
    feasible: np.ndarray    # (K,) a connector fits here, with material on both sides
    cell_area: float        # mm² each sample stands for (the grid spacing squared)
    missed: np.ndarray      # (m,) components of this plane's section too thin for any sample
    walls: list = None      # (m,) lists of the components of the planes whose every
                            # component is too thin for a peg (no samples taken there) but not
                            # too thin for a key, each (polygon, where a key can be centred:
                            # _thin_planes); the narrower ones are ``missed``
    deferred: dict = None   # {plane: its components} of such planes whose walls are not
                            # measured yet (CandidateBatch.row measures them when asked)


@dataclass
class CandidateBatch:
    normal: np.ndarray          # (3,)
    offsets: np.ndarray         # (m,) mm
    volume: np.ndarray          # (2, m) below, above, mm³
    theta: np.ndarray           # (2, m) Θ of below, above
    frame: np.ndarray           # (2, m) index into frames of the box reaching theta
    frames: np.ndarray          # (f, 3, 3) frames the halves were measured in
    seam: np.ndarray            # (m,) ∫ p dx along the cross-section's boundary, mm
    seams: "Seams" = None       # the boundary segments themselves
    sections: Sections = None   # None when no objective needs them
    fragile: np.ndarray = None  # (m,) bool: the cut leaves a thin fin; None when not evaluated

    def __len__(self):
        return len(self.offsets)

    def row(self, j, part, settings):
        """Candidate j alone as a batch of one, with its cross-section samples: what the search
        measures for the few candidates that can reach the beam. Each plane's samples depend on
        that plane only, so they are those the whole batch would give it."""
        keep = self.seams.index == j
        seams = Seams(np.zeros(int(keep.sum()), int), self.seams.start[keep],
                      self.seams.end[keep], self.seams.start_edge[keep], self.seams.end_edge[keep])
        one = CandidateBatch(self.normal, self.offsets[j:j + 1], self.volume[:, j:j + 1],
                             self.theta[:, j:j + 1], self.frame[:, j:j + 1], self.frames,
                             self.seam[j:j + 1], seams, None,
                             None if self.fragile is None else self.fragile[j:j + 1])
        whole = self.sections
        if whole is not None and whole.deferred and j in whole.deferred:
            self._measure_walls(j, part, settings)
        if whole is not None:               # measured for the whole batch already: its plane
            mine = whole.index == j
            one.sections = Sections(whole.points[mine], np.zeros(int(mine.sum()), int),
                                    whole.component[mine], whole.feasible[mine],
                                    whole.cell_area, whole.missed[j:j + 1], whole.walls[j:j + 1])
        elif settings.needs_sections:
            one.sections = _sections(part, self.normal, one.offsets, seams, settings)
        return one

    def measure_sections(self, part, settings):
        """Add the cross-section samples of every plane at once (one projection of the part for
        all of them: cheaper than one by one once a few of its candidates are measured). The
        walls of the planes too thin for a peg cost per plane more than per projection: they
        are measured when ``row`` asks for one, with its nearest such planes (WALL_ROWS), which
        are likeliest to be asked next (measuring every plane's walls, the 3 mm vase of
        bench/shells took 41 s to search on 2 cores instead of 33 s)."""
        if self.sections is None and settings.needs_sections:
            self.sections = _sections(part, self.normal, self.offsets, self.seams, settings,
                                      defer_walls=True)

    def _measure_walls(self, j, part, settings):
        """Measure the deferred walls of plane j and of the WALL_ROWS - 1 deferred planes
        nearest it, into the batch's sections."""
        sections = self.sections
        pending = np.array(sorted(sections.deferred))
        rows = np.sort(pending[np.argsort(np.abs(pending - j), kind="stable")[:WALL_ROWS]])
        walls, narrow = _key_walls(part, self.normal, part.arrays().vertices @ self.normal,
                                   self.offsets[rows],
                                   [sections.deferred.pop(row) for row in rows], settings)
        for row, wall, count in zip(rows, walls, narrow):
            sections.walls[row] = wall
            sections.missed[row] += count


def offsets_along(heights, spacing):
    """Offsets at ``spacing`` strictly inside the range of heights, centred in it so that the cuts
    nearest the ends are equally far in; the midpoint when the range is shorter than one spacing."""
    low, high = float(heights.min()), float(heights.max())
    span = high - low
    count = int(np.floor(span / spacing - 1e-9))
    if count < 1:
        return np.array([0.5 * (low + high)]) if span > 0 else np.empty(0)
    start = low + 0.5 * (span - (count - 1) * spacing)
    return start + spacing * np.arange(count)


# A piece cut to a whole number of printer sizes keeps this fraction of a size to spare.
FIT_SPARE = 1e-3


def candidate_offsets(heights, spacing, sizes):
    """The offsets tried along a normal: every ``spacing`` mm (offsets_along), and the planes
    that leave a whole number of printer ``sizes`` (mm), less FIT_SPARE, on either side. On the
    grid alone, a part 395 mm long on a 200 mm printer has no cut into two pieces that fit: it
    needs one in a window 4.8 mm wide, and the search shaved it piece by piece instead.
    A part within FIT_SPARE per piece of a whole number of sizes (made to two beds: 600 mm on
    a 300 mm printer) leaves too much beyond such a plane; there the plane tried is the middle
    of the window that leaves at most a size on one side and the rest on the other (the even
    split, for two). Without it the search cut corners off, and a 141 × 600 × 376 mm box on a
    297 × 300 × 242 mm printer came out in 25 pieces, not 4."""
    uniform = offsets_along(heights, spacing)
    low, high = float(heights.min()), float(heights.max())
    span = high - low
    fitting = [uniform]
    for size in np.unique(np.asarray(sizes, float)):
        reach = size * (1.0 - FIT_SPARE)
        whole = reach * np.arange(1, int(span // reach) + 1)
        fitting += [low + whole, high - whole]
        pieces = int(np.ceil(span / size - 1e-9))
        if pieces >= 2 and span > pieces * reach:
            side = 0.5 * (span - (pieces - 2) * size)   # window: [span − (pieces − 1) size, size]
            fitting.append(np.array([low + side, high - side]))
    offsets = np.sort(np.concatenate(fitting))
    offsets = offsets[(offsets > low) & (offsets < high)]
    if not len(offsets):
        return uniform
    distinct = np.r_[True, np.diff(offsets) > 1e-9 * max(high - low, 1.0)]
    return offsets[distinct]


def _crossings(lo, hi, offsets):
    """Pairs (element, offset index) with lo[element] < offsets[j] <= hi[element]; offsets
    sorted. A point exactly on a plane counts as above it, everywhere in this module, so a plane
    through a row of vertices still meets the triangles just below it. The number of pairs is the
    total size of the cross-sections, not elements × offsets."""
    first = np.searchsorted(offsets, lo, side="right")
    count = np.searchsorted(offsets, hi, side="right") - first
    element = np.flatnonzero(count > 0)        # most elements cross no plane at all
    count, first = count[element], first[element]
    if np.all(count == 1):
        return element, first
    # Pair p of element e's run is offset first_e + (p − run start_e).
    run_start = np.cumsum(count) - count
    return np.repeat(element, count), np.repeat(first - run_start, count) + \
        np.arange(int(count.sum()))


def _group_extrema(group, values, count):
    """Per-group minimum and maximum of values (k, ...) with group (k,) in [0, count): (count,
    ...) each, ±inf for empty groups. A stable sort of small integers is a radix sort, so this
    is linear, unlike ufunc.at."""
    shape = (count,) + values.shape[1:]
    low, high = np.full(shape, np.inf), np.full(shape, -np.inf)
    if not len(group):
        return low, high
    order = np.argsort(group.astype(np.int16 if count < 32768 else np.int64), kind="stable")
    group, values = group[order], values[order]
    starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
    low[group[starts]] = np.minimum.reduceat(values, starts, axis=0)
    high[group[starts]] = np.maximum.reduceat(values, starts, axis=0)
    return low, high


def _det(a, b, c):
    """det(a, b, c) = a · (b × c) of rows (k, 3), written out: three times np.cross + einsum."""
    a0, a1, a2, b0, b1, b2, c0, c1, c2 = a[:, 0], a[:, 1], a[:, 2], b[:, 0], b[:, 1], b[:, 2], \
        c[:, 0], c[:, 1], c[:, 2]
    return a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2) + a2 * (b0 * c1 - b1 * c0)


@dataclass
class Seams:
    """The segments where the planes meet the surface: one per straddling triangle and plane."""
    index: np.ndarray       # (k,) offset index
    start: np.ndarray       # (k, 3) mm; each segment runs counter-clockwise seen from +n
    end: np.ndarray         # (k, 3) mm   (the section's material on its left)
    start_edge: np.ndarray  # (k,) unique-edge index of the edge ``start`` lies on
    end_edge: np.ndarray    # (k,)


def _triangle_terms(part):
    """det(a, b, c) (F,) and (b − a) × (c − a) (F, 3) of every triangle of the part: the same
    for every normal, so computed once per part."""
    cached = getattr(part, "_triangle_terms", None)
    if cached is None:
        mesh = part.arrays()
        a, b, c = (mesh.vertices[mesh.faces[:, i]] for i in range(3))
        cached = part._triangle_terms = (_det(a, b, c), np.cross(b - a, c - a))
    return cached


def _volumes_and_seams(part, normal, heights, offsets, face_penalty):
    """Volume under each plane n·x = offsets[j], (m,), the penalty-weighted length of the
    plane's intersection with the surface, (m,), with face_penalty (F,) per face, and its
    segments (Seams)."""
    top, bottom = _face_extent(part, heights)
    # Whole triangles: det(a-o, b-o, c-o) = det(a, b, c) - o·((b-a)×(c-a)), o = d n.
    det0, area_normals = _triangle_terms(part)
    # A triangle whose top is below plane j counts whole for every plane from j on: binned by
    # the first such plane and summed up the bins (linear, where sorting the tops was not).
    first_above = np.searchsorted(offsets, top, side="right")
    m = len(offsets)
    cum_det = np.cumsum(np.bincount(first_above, det0, minlength=m + 1))[:m]
    cum_area = np.cumsum(np.bincount(first_above, area_normals @ normal, minlength=m + 1))[:m]
    six_volume = cum_det - offsets * cum_area
    seam = np.zeros(m)
    crossing = _straddling(part, normal, heights, offsets, top, bottom)
    if crossing is None:
        return six_volume / 6.0, seam, _seams_of(part, normal, None)
    face, j, lone_under, _, (A, B, C), p_ab, p_ac, _ = crossing
    clipped = np.where(lone_under, _det(A, p_ab, p_ac), _det(p_ab, B, C) + _det(p_ab, C, p_ac))
    six_volume += np.bincount(j, clipped, minlength=m)
    length = np.linalg.norm(p_ab - p_ac, axis=1)
    seam = np.bincount(j, length * face_penalty[face], minlength=m)
    return six_volume / 6.0, seam, _seams_of(part, normal, crossing)


def middle_seam(part, settings):
    """ε (eq. 7) of the planes through the middle of the part's box, across each of its axes,
    averaged: what a cut of the part is expected to cost before any was made (ε̂ of the
    input, objectives.seam_estimate)."""
    vertices = part.arrays().vertices
    costs = []
    for axis in part.frame:
        heights = vertices @ axis
        middle = np.array([0.5 * (heights.min() + heights.max())])
        costs.append(_volumes_and_seams(part, axis, heights, middle,
                                        part.seam_penalty(settings))[1][0])
    return float(np.mean(costs)) / settings.d0


def _seams(part, normal, heights, offsets):
    """The Seams of the planes n·x = offsets alone (no volumes: _volumes_and_seams)."""
    top, bottom = _face_extent(part, heights)
    return _seams_of(part, normal, _straddling(part, normal, heights, offsets, top, bottom))


def _face_extent(part, heights):
    """Each triangle's highest and lowest corner along the normal, (F,) each."""
    face_h = heights[part.arrays().faces]
    h0, h1, h2 = face_h[:, 0], face_h[:, 1], face_h[:, 2]     # (faster than max(axis=1))
    return np.maximum(np.maximum(h0, h1), h2), np.minimum(np.minimum(h0, h1), h2)


def _straddling(part, normal, heights, offsets, top, bottom):
    """The triangles the planes cross, with each one's corners rolled so that the corner alone on
    its side of the plane comes first (A): (face, plane index, whether A is the one under,
    which corner A is, (A, B, C) relative to the plane's point d n, the crossings on AB and AC,
    d n). None when no plane crosses the surface."""
    face, j = _crossings(bottom, top, offsets)
    if not len(face):
        return None
    mesh = part.arrays()
    d = offsets[j]
    s = heights[mesh.faces[face]] - d[:, None]                # signed heights of the 3 corners
    under = s < 0
    lone_under = under.sum(axis=1) == 1
    # The corner on its own side of the plane comes first; rolling keeps the orientation.
    odd = np.where(lone_under, np.argmax(under, axis=1), np.argmin(under, axis=1))
    idx = (odd[:, None] + np.arange(3)) % 3
    corners = mesh.vertices[np.take_along_axis(mesh.faces[face], idx, axis=1)]   # (k, 3, 3)
    sc = np.take_along_axis(s, idx, axis=1)
    o = d[:, None] * normal
    A, B, C = (corners[:, i] - o for i in range(3))
    p_ab = A + (sc[:, 0] / (sc[:, 0] - sc[:, 1]))[:, None] * (B - A)
    p_ac = A + (sc[:, 0] / (sc[:, 0] - sc[:, 2]))[:, None] * (C - A)
    return face, j, lone_under, odd, (A, B, C), p_ab, p_ac, o


def _seams_of(part, normal, crossing):
    """The Seams of the crossings _straddling found."""
    if crossing is None:
        return Seams(np.empty(0, int), np.empty((0, 3)), np.empty((0, 3)), np.empty(0, int),
                     np.empty(0, int))
    face, j, lone_under, odd, _, p_ab, p_ac, o = crossing
    edges = part.arrays().faces_unique_edges[face]   # edge i of a face joins corners i, i+1
    ab = np.take_along_axis(edges, odd[:, None], 1)[:, 0]
    ac = np.take_along_axis(edges, ((odd + 2) % 3)[:, None], 1)[:, 0]
    # Oriented counter-clockwise seen from +n (material on the left): from the crossing on
    # AB to the one on AC where the odd corner A lies above the plane, back where below.
    flip = lone_under[:, None]
    return Seams(j, np.where(flip, p_ac, p_ab) + o, np.where(flip, p_ab, p_ac) + o,
                 np.where(lone_under, ac, ab), np.where(lone_under, ab, ac))


def _half_extents(vertices, heights, offsets, frames, seams):
    """Extents (2, m, f, 3) of the below and above halves in each frame: the part's vertices on
    each side, and the cross-section, whose corners are the ends of the ``seams`` segments
    (every edge the plane crosses ends a segment)."""
    projected = np.einsum("vk,fak->vfa", vertices, frames)     # (V, f, 3)
    # Vertices binned between the planes: bin b lies below planes b, b+1, … (h <= d) and above
    # the others; each half's vertex extremes are running extremes over the bins. A half with
    # no vertex of its own starts empty (±inf): it still holds the cross-section.
    m = len(offsets)
    bin_lo, bin_hi = _group_extrema(np.searchsorted(offsets, heights, side="left"), projected,
                                    m + 1)
    below_lo = np.minimum.accumulate(bin_lo, axis=0)[:m]
    below_hi = np.maximum.accumulate(bin_hi, axis=0)[:m]
    above_lo = np.minimum.accumulate(bin_lo[::-1], axis=0)[::-1][1:]
    above_hi = np.maximum.accumulate(bin_hi[::-1], axis=0)[::-1][1:]

    if len(seams.index):
        corners = np.concatenate([seams.start, seams.end])
        section = np.einsum("kc,fac->kfa", corners, frames)           # (2k, f, 3)
        section_lo, section_hi = _group_extrema(np.concatenate([seams.index, seams.index]),
                                                section, len(offsets))
        below_lo, above_lo = np.minimum(below_lo, section_lo), np.minimum(above_lo, section_lo)
        below_hi, above_hi = np.maximum(below_hi, section_hi), np.maximum(above_hi, section_hi)
    extents = np.stack([below_hi - below_lo, above_hi - above_lo])
    return np.where(np.isfinite(extents), extents, 0.0)


def boundary_samples(seams, rows, count):
    """``count`` points evenly spaced by arc length along each listed plane's section boundary.
    Returns (points (k, 3), row (k,)), row = position in ``rows``; planes with no boundary give
    none."""
    lookup = np.full(int(max(seams.index.max(initial=-1), rows.max(initial=-1))) + 1, -1)
    lookup[rows] = np.arange(len(rows))
    row = lookup[seams.index] if len(seams.index) else np.empty(0, int)
    keep = np.nonzero(row >= 0)[0]
    if not len(keep):
        return np.empty((0, 3)), np.empty(0, int)
    keep = keep[np.argsort(row[keep], kind="stable")]
    row = row[keep]
    start, end = seams.start[keep], seams.end[keep]
    length = np.linalg.norm(end - start, axis=1)
    cumulative = np.cumsum(length)
    total = np.bincount(row, length, minlength=len(rows))
    before = np.concatenate([[0.0], np.cumsum(total)[:-1]])
    present = np.nonzero(total > 0)[0]
    # Target arc positions: (k + ½) / count of each plane's boundary length.
    target = before[present, None] + total[present, None] * (np.arange(count) + 0.5) / count
    which = np.minimum(np.searchsorted(cumulative, target.ravel()), len(keep) - 1)
    t = 1.0 - (cumulative[which] - target.ravel()) / np.maximum(length[which], 1e-12)
    t = np.clip(t, 0.0, 1.0)[:, None]
    points = start[which] + t * (end[which] - start[which])
    return points, np.repeat(present, count)


def plane_axes(normal):
    """Two unit vectors (2, 3) spanning the plane normal to ``normal`` (u × v = n)."""
    x, y, z = (float(c) for c in normal)
    ax, ay, az = abs(x), abs(y), abs(z)
    # u = n × e, e the axis n is least along; v = n × u (written out: np.cross is slow on 3-vectors)
    if ax <= ay and ax <= az:
        u = (0.0, z, -y)
    elif ay <= az:
        u = (-z, 0.0, x)
    else:
        u = (y, -x, 0.0)
    length = (u[0] ** 2 + u[1] ** 2 + u[2] ** 2) ** 0.5
    u = (u[0] / length, u[1] / length, u[2] / length)
    v = (y * u[2] - z * u[1], z * u[0] - x * u[2], x * u[1] - y * u[0])
    return np.array([u, v])


EMPTY = Polygon()      # shapely geometries are immutable: one empty region serves everywhere


def section_shape(seams, row, normal):
    """The exact cross-section of plane ``row`` of a batch as a shapely geometry in the plane's
    (u, v) = plane_axes(normal) coordinates (section_shapes, for one plane)."""
    return section_shapes(seams, [row], normal)[0]


def section_shapes(seams, rows, normal):
    """The exact cross-sections of the planes ``rows`` of a batch, as shapely geometries in the
    planes' (u, v) = plane_axes(normal) coordinates: the seam segments chained into rings (each
    crossed edge ends one segment and starts the next), counter-clockwise rings bounding
    material and clockwise ones holes. Rings are added and taken away from the largest down,
    so where a self-intersecting mesh gives overlapping rings the section is their union."""
    rows = np.asarray(rows, int)
    order = np.argsort(seams.index, kind="stable")
    bounds = np.searchsorted(seams.index[order], np.stack([rows, rows + 1]))
    keep = np.concatenate([order[a:b] for a, b in bounds.T] + [np.empty(0, int)])
    shapes = np.full(len(rows), EMPTY, dtype=object)
    if not len(keep):
        return list(shapes)
    # Each crossed edge is a key within its plane: the row's position, then the edge.
    row_of = np.repeat(np.arange(len(rows)), bounds[1] - bounds[0])
    edges = int(max(seams.start_edge.max(), seams.end_edge.max())) + 1
    ring, rank = _chain(row_of * edges + seams.start_edge[keep],
                        row_of * edges + seams.end_edge[keep])
    ring_size = np.bincount(ring)
    chained = np.lexsort((rank, ring))
    chained = chained[ring_size[ring[chained]] >= 3]
    if not len(chained):
        return list(shapes)
    flat = seams.start[keep[chained]] @ plane_axes(normal).T
    _, ring_index = np.unique(ring[chained], return_inverse=True)
    loops = shapely.linearrings(flat, indices=ring_index)
    loop_row = row_of[chained][np.r_[0, np.flatnonzero(np.diff(ring_index)) + 1]]
    material = shapely.is_ccw(loops)
    polygons = shapely.polygons(loops)
    for k in np.flatnonzero(~shapely.is_valid(polygons)):     # a ring touching itself
        polygons[k] = MultiPolygon(polygons_of(shapely.make_valid(polygons[k])))
    # Every plane's rings at once, the largest of each first, then the next largest, …
    order = np.lexsort((-shapely.area(polygons), loop_row))
    row_start = np.searchsorted(loop_row[order], loop_row[order], side="left")
    place = np.arange(len(order)) - row_start
    for k in range(int(place.max()) + 1):
        ring_k = order[place == k]
        into = loop_row[ring_k]
        add = material[ring_k]
        if k == 0:
            shapes[into] = np.where(add, polygons[ring_k], EMPTY)
            continue
        shapes[into[add]] = shapely.union(shapes[into[add]], polygons[ring_k[add]])
        shapes[into[~add]] = shapely.difference(shapes[into[~add]], polygons[ring_k[~add]])
    return list(shapes)


def _chain(start_key, end_key):
    """Rings of segments, each followed by the one starting where it ends: (ring (k,), the
    segment's place along its ring (k,)). A chain left open by a mesh defect is a ring from
    its head to where it cannot go on, or meets a segment already taken."""
    k = len(start_key)
    order = np.argsort(start_key, kind="stable")
    position = np.minimum(np.searchsorted(start_key[order], end_key), k - 1)
    following = order[position]
    following[start_key[following] != end_key] = -1
    if (following >= 0).all() and (np.bincount(following, minlength=k) == 1).all():
        # A permutation (a closed mesh): each cycle is labelled by its lowest segment and cut
        # open before it; the places along it come by pointer jumping (log of a ring's length).
        ring, step = np.arange(k), following
        while (ring[following] != ring).any():
            ring, step = np.minimum(ring, ring[step]), step[step]
        last = following == ring
        step = np.where(last, np.arange(k), following)
        to_end = (~last).astype(int)
        while (step[step] != step).any():
            to_end = to_end + to_end[step]
            step = step[step]
        return ring, -to_end
    # A defect: walked one by one, from the heads of the open chains first, so that each
    # is one ring (closed by its first and last points), then around what is left.
    led = np.zeros(k, bool)
    led[following[following >= 0]] = True
    following = following.tolist()
    ring, rank = np.full(k, -1), np.zeros(k, int)
    for first in np.concatenate([np.flatnonzero(~led), np.flatnonzero(led)]).tolist():
        j, place = first, 0
        while j >= 0 and ring[j] < 0:
            ring[j], rank[j], place = first, place, place + 1
            j = following[j]
    return ring, rank


class Surface:
    """A closed mesh's arrays as a search part has them, for sections of a mesh that is not
    one: the input's, when connectors are placed (section_region, on either, is one
    definition of a cross-section)."""

    def __init__(self, mesh):
        self._arrays = MeshArrays(np.asarray(mesh.vertices, float).copy(),
                                  np.asarray(mesh.faces).copy(),
                                  np.asarray(mesh.edges_unique).copy(),
                                  np.asarray(mesh.faces_unique_edges).copy(), None)

    def arrays(self):
        return self._arrays


# Sections are taken this far (× the part's diagonal) below and above a plane: far above
# rounding, far below any real feature.
SECTION_GAP = 1e-9


def section_region(part, normal, offset):
    """The cross-section of ``part`` by the plane n·x = offset, in plane_axes(normal)
    coordinates: where material lies on both sides of the plane. A face lying on the plane has
    material on one side only and joins nothing: the section is the common part of the
    sections just below and just above the plane."""
    mesh = part.arrays()
    normal = np.asarray(normal, float)
    gap = SECTION_GAP * max(float(np.linalg.norm(np.ptp(mesh.vertices, axis=0))), 1.0)
    seams = _seams(part, normal, mesh.vertices @ normal, np.array([offset - gap, offset + gap]))
    return section_shape(seams, 0, normal).intersection(section_shape(seams, 1, normal))


def narrower_than(polygons, width):
    """(k,) whether each polygon (mm) is narrower than ``width`` everywhere: no disc of that
    diameter fits in it."""
    return shapely.is_empty(shapely.buffer(polygons, -0.5 * width, quad_segs=4))


def polygons_of(region):
    """The polygons of a shapely geometry (a Polygon, a MultiPolygon or a collection)."""
    if region.is_empty:
        return []
    if region.geom_type == "Polygon":
        return [region]
    return [g for g in getattr(region, "geoms", []) if g.geom_type == "Polygon"]


def clip_region(region, steps, normal, offset, extent):
    """The region of plane (normal, offset), in its (u, v), on the kept side of each step
    (normal, offset, side) of another plane: side·(n·x − d) ≥ 0. ``extent`` (mm) bounds the
    region's distance from the plane's origin point."""
    axes = plane_axes(normal)
    origin = offset * np.asarray(normal, float)
    for n_s, d_s, side in steps:
        n_s = np.asarray(n_s, float)
        a, b = side * (n_s @ axes[0]), side * (n_s @ axes[1])
        c = side * (n_s @ origin - d_s)              # kept: a u + b v + c >= 0
        norm = math.hypot(a, b)
        if norm < 1e-9:                              # a parallel plane: all or nothing
            if c < 0:
                return EMPTY
            continue
        a, b, c = a / norm, b / norm, c / norm
        foot = np.array([-a * c, -b * c])            # the line's point nearest the origin
        along = np.array([-b, a])
        inward = np.array([a, b])
        corners = [foot - extent * along, foot + extent * along,
                   foot + extent * along + 2 * extent * inward,
                   foot - extent * along + 2 * extent * inward]
        region = region.intersection(Polygon(corners))
        if region.is_empty:
            return region
    return region


def part_depth(part, field, points):
    """Depth (n,) of points inside the part, mm: the input's distance field, limited by the
    part's cell planes (a point near a previous cut is near the part's boundary)."""
    depth = field.distance(points)
    for normal, offset, side in part.cell:
        depth = np.minimum(depth, side * (points @ np.asarray(normal) - offset))
    return depth


def _sections(part, normal, offsets, segments, settings, defer_walls=False):
    """Grid samples inside each cross-section, labelled by connected component, with the
    connector sites that fit: a sphere of the connector's radius (plus the minimum wall) must be
    inside the material on the plane and at the connector's half-length on either side.

    The grid is fine enough (spacing ≤ √2 × (radius + wall)) that every component able to hold a
    connector holds a sample; a part of the section that holds none is too thin for one, and
    marks its plane ``missed``. ``defer_walls``: the planes too thin for a peg are only
    marked ``deferred``, their walls not measured (CandidateBatch._measure_walls)."""
    field, radius, length = settings.field, settings.connector_radius, settings.connector_length
    needed = radius + settings.min_wall
    axes = plane_axes(normal)
    m = len(offsets)
    walls, narrow = _thin_planes(part, normal, offsets, segments, settings, needed,
                                 measure_walls=not defer_walls)
    deferred = None
    if defer_walls:
        deferred, narrow = narrow, np.zeros(m, int)
        for row in deferred:
            walls[row] = []
    # The grid samples the other planes only (on a shell, labelling a grid of every plane was
    # a fifth of the cost of measuring).
    rows = np.flatnonzero([w is None for w in walls])
    missed = np.zeros(m, int)
    walls = [w or [] for w in walls]
    flat = part.arrays().vertices @ axes.T
    low, high = flat.min(axis=0), flat.max(axis=0)
    width = float(np.max(high - low))
    # Connector sites need the fine grid; symmetry and structure only a sampling of the plane.
    spacing = (min(width / settings.grid_size, np.sqrt(2) * needed) if settings.needs_connector
               else width / (settings.grid_size / 2))
    spacing = max(spacing, 0.5 * field.pitch, 1e-3)
    if not len(rows):
        return Sections(np.empty((0, 3)), np.empty(0, int), np.empty(0, int),
                        np.empty(0, bool), spacing ** 2, narrow, walls, deferred)
    local = np.full(m, -1)
    local[rows] = np.arange(len(rows))
    sampled = local[segments.index] >= 0
    seams = Seams(local[segments.index[sampled]], segments.start[sampled],
                  segments.end[sampled], segments.start_edge[sampled], segments.end_edge[sampled])
    nu, nv = (np.floor((high - low) / spacing).astype(int) + 1)
    u = low[0] + spacing * (np.arange(nu) + 0.5 * ((high[0] - low[0]) / spacing - nu + 1))
    v = low[1] + spacing * (np.arange(nv) + 0.5 * ((high[1] - low[1]) / spacing - nv + 1))
    # Only grid points within each section's own box are looked up in the distance field.
    ends = np.vstack([seams.start, seams.end]) @ axes.T
    box_lo, box_hi = _group_extrema(np.concatenate([seams.index, seams.index]), ends, len(rows))
    in_u = (u[None, :] >= box_lo[:, :1]) & (u[None, :] <= box_hi[:, :1])      # (rows, nu)
    in_v = (v[None, :] >= box_lo[:, 1:]) & (v[None, :] <= box_hi[:, 1:])      # (rows, nv)
    candidate = in_u[:, :, None] & in_v[:, None, :]                           # (rows, nu, nv)
    j, iu, iv = np.nonzero(candidate)
    points = offsets[rows[j], None] * normal + u[iu, None] * axes[0] + v[iv, None] * axes[1]
    depth = part_depth(part, field, points)
    inside_grid = np.zeros(candidate.shape, bool)
    inside_grid[j, iu, iv] = depth > 0
    # Components within each plane only: no connectivity along the offset axis.
    structure = np.zeros((3, 3, 3), bool)
    structure[1] = ndimage.generate_binary_structure(2, 2)
    if settings.needs_connector:
        labels, missed[rows] = _components(seams, inside_grid, axes, u[0], v[0], spacing,
                                           structure)
    else:
        labels = ndimage.label(inside_grid, structure=structure)[0]
    inside = depth > 0
    j, iu, iv, points, depth = j[inside], iu[inside], iv[inside], points[inside], depth[inside]
    # One pitch of margin: the field may overstate depth by about that much, and the connector
    # placement, which these sites promise room to, keeps the same margin.
    fits = depth - field.pitch >= needed
    for t in (-0.5 * length, 0.5 * length):
        if fits.any():
            fits[fits] = part_depth(part, field, points[fits] + t * normal) - field.pitch >= needed
    return Sections(points, rows[j], labels[j, iu, iv], fits, spacing ** 2, missed + narrow,
                    walls, deferred)


def thin_shell(part, settings):
    """Whether the part is a shell too thin for pegs on average: its mean thickness (2 × volume
    / surface area) is under a peg's radius and wall. Only there are sections taken from the
    exact shape (_thin_planes): elsewhere few planes are thin everywhere, and their near-equal
    exact costs made the search measure 2.5× more candidates (corpus trimesh_base_interface,
    mean thickness 4.6 mm: 12,275 against 4,444 in three steps)."""
    surface = 0.5 * float(np.linalg.norm(_triangle_terms(part)[1], axis=1).sum())
    return 2 * part.volume < (settings.connector_radius + settings.min_wall) * surface


# Deferred planes whose walls are measured together (CandidateBatch._measure_walls): one at a
# time, the cost of each measurement (a crossing pass over the whole mesh) outweighed the
# planes it spared.
WALL_ROWS = 8


def _thin_planes(part, normal, offsets, segments, settings, needed, measure_walls=True):
    """The planes whose section is exactly known to hold no peg: every component's inscribed
    radius is under ``needed`` (a peg site needs that much material around it in the plane,
    and more in depth). For them the grid is not needed (on a thin shell it is most of the
    cost, and its samples miss the walls): their components are taken from the exact section,
    as walls for keys (_key_walls).
    Returns (walls (m,): per such plane its _key_walls list, else None; narrow (m,) counts); with
    ``measure_walls`` False, per such plane its components (polygons) in a dict, in place of
    the walls and counts.
    Planes through a vertex, where the seams may hold faces lying on the plane, and every
    plane when the structure term reads the samples, are left to the grid."""
    m = len(offsets)
    walls, narrow = [None] * m, (np.zeros(m, int) if measure_walls else {})
    if not settings.needs_connector or settings.stress is not None:
        return walls, narrow
    if not thin_shell(part, settings):
        return walls, narrow
    heights = part.arrays().vertices @ normal
    ordered = np.sort(heights)
    tolerance = SECTION_GAP * max(float(ordered[-1] - ordered[0]), 1.0)
    near = np.searchsorted(ordered, offsets - tolerance), np.searchsorted(ordered,
                                                                          offsets + tolerance)
    # A region whose every point lies within ρ of its boundary has area ≤ ρ × perimeter: a
    # plane whose section's area / perimeter reaches ``needed`` has room for a peg somewhere.
    start, end = segments.start @ plane_axes(normal).T, segments.end @ plane_axes(normal).T
    area = 0.5 * np.bincount(segments.index, start[:, 0] * end[:, 1] - start[:, 1] * end[:, 0],
                             minlength=m)
    perimeter = np.bincount(segments.index, np.linalg.norm(end - start, axis=1), minlength=m)
    rows = np.flatnonzero((near[1] == near[0]) & (area < needed * perimeter) & (perimeter > 0))
    polygons = [polygons_of(shape) for shape in section_shapes(segments, rows, normal)]
    sizes = [len(row) for row in polygons]
    every = [p for row in polygons for p in row]
    if not every:
        return walls, narrow
    peg_free = np.split(narrower_than(every, 2 * needed), np.cumsum(sizes)[:-1])
    free = [(int(rows[k]), row) for k, (row, fits_none) in enumerate(zip(polygons, peg_free))
            if row and fits_none.all()]
    if not measure_walls:
        return walls, dict(free)
    if free:
        found = _key_walls(part, normal, heights, offsets[[r for r, _ in free]],
                           [row for _, row in free], settings)
        for (row, _), wall, count in zip(free, *found):
            walls[row], narrow[row] = wall, count
    return walls, narrow


def _key_walls(part, normal, heights, offsets, polygons, settings):
    """Per plane n·x = offsets[k] whose every component (polygons[k]) is too thin for a peg:
    (walls: [(component, where in it the thinnest key can be centred: the part with room
    behind, eroded by half of Problem.sliver_width)] of the components a key fits, narrow: how
    many are too thin for any joint: narrower than Problem.sliver_width where the sections
    Problem.key_depth before and behind the plane overlap it)."""
    # A key needs the wall to run on behind the cut, as far as its groove reaches, on both
    # sides: a plane slanting across a thin wall meets a wider strip than the wall is thick.
    depths = np.concatenate([offsets - settings.key_depth, offsets + settings.key_depth])
    order = np.argsort(depths, kind="stable")       # one crossing pass for both sides, sorted
    both = np.empty(len(depths), dtype=object)
    both[order] = section_shapes(_seams(part, normal, heights, depths[order]),
                                 np.arange(len(depths)), normal)
    behind = both[:len(offsets)], both[len(offsets):]
    sizes = [len(row) for row in polygons]
    owner = np.repeat(np.arange(len(offsets)), sizes)
    mine = [p for row in polygons for p in row]
    keyable = shapely.intersection(shapely.intersection(mine, np.take(behind[0], owner)),
                                   np.take(behind[1], owner))
    # Where the thinnest joint can be centred: no disc of sliver_width fits elsewhere.
    half = 0.5 * settings.sliver_width
    core = shapely.buffer(keyable, -half, quad_segs=4)
    # A part of the wall a key cannot reach yet wide enough to stand alone (the strip a plane
    # slanting across a wall meets, beside the floor it crosses squarely) is glued once any
    # later cut parts it from the rest: count it glued now, as the search cannot see that.
    # (Only where a fair part of a disc of sliver_width is missing from the keyable part: on
    # a wall crossed squarely that is nowhere; and not where no key fits at all.)
    loose = np.zeros(len(mine), bool)
    doubt = np.flatnonzero((shapely.area(mine) - shapely.area(keyable) >= 0.5 * np.pi * half ** 2)
                           & ~shapely.is_empty(core))
    if len(doubt):
        opened = shapely.buffer(core[doubt], 1.01 * half, quad_segs=4)
        loose[doubt] = ~narrower_than(shapely.difference(np.take(mine, doubt), opened),
                                      settings.sliver_width)
    walls, narrow = [], []
    ends = np.cumsum(sizes)[:-1]
    for row, room, apart in zip(polygons, np.split(core, ends), np.split(loose, ends)):
        thin = shapely.is_empty(room)
        walls.append([(p, r) for p, r, s in zip(row, room, thin) if not s])
        narrow.append(int(thin.sum()) + int((apart & ~thin).sum()))
    return walls, narrow


def _components(segments, inside_grid, axes, u0, v0, spacing, structure):
    """The connected components of each plane's cross-section on the grid: (labels (m, nu, nv),
    missed (m,)). The section's boundary (the seam segments, drawn densely into the grid)
    joins the inside samples into regions, so samples linked by a neck thinner than the grid are
    one component, not several. A region touched by the boundary but holding no inside sample is
    a component too thin for any sample: ``missed`` marks its plane."""
    m, nu, nv = inside_grid.shape
    missed = np.zeros(m, bool)
    if not len(segments.index):
        return ndimage.label(inside_grid, structure=structure)[0], missed
    length = np.linalg.norm(segments.end - segments.start, axis=1)
    steps = np.ceil(length / (0.5 * spacing)).astype(int) + 1
    owner = np.repeat(np.arange(len(steps)), steps)
    t = (np.arange(steps.sum()) - np.repeat(np.cumsum(steps) - steps, steps)) \
        / np.repeat(np.maximum(steps - 1, 1), steps)
    points = segments.start[owner] + t[:, None] * (segments.end - segments.start)[owner]
    flat = points @ axes.T
    iu = np.clip(np.rint((flat[:, 0] - u0) / spacing).astype(int), 0, nu - 1)
    iv = np.clip(np.rint((flat[:, 1] - v0) / spacing).astype(int), 0, nv - 1)
    boundary = np.zeros(inside_grid.shape, bool)
    boundary[segments.index[owner], iu, iv] = True
    regions, count = ndimage.label(boundary | inside_grid, structure=structure)
    holds_sample = np.zeros(count + 1, bool)
    holds_sample[regions[inside_grid]] = True
    empty = ~holds_sample[regions] & boundary
    missed[np.nonzero(empty.any(axis=(1, 2)))[0]] = True
    return regions, missed


def _fragile(part, normal, offsets, settings):
    """(m,) True where the cut leaves a thin fin or bridge (paper eq. 6). For each surface point
    facing along ±n (|n_p·n| > T_n) and each vertex that is a local extreme along n, the
    material behind it reaches the plane within τ without meeting the surface again: the sliver
    between that surface and the plane is thinner than τ. Surface points are sampled densely,
    not only at vertices: a large flat face has few vertices but can be sliced anywhere."""
    mesh = part.mesh
    arrays = part.arrays()
    points, point_normals = part.surface_samples()
    along = point_normals @ normal
    vertex_h = arrays.vertices @ normal
    edges = arrays.edges_unique
    edge_h = vertex_h[edges]
    up, down = edge_h[:, 1] > edge_h[:, 0], edge_h[:, 1] < edge_h[:, 0]
    higher = np.zeros(len(vertex_h), bool)                          # has a higher neighbour
    lower = np.zeros(len(vertex_h), bool)
    higher[edges[up, 0]] = higher[edges[down, 1]] = True
    lower[edges[down, 0]] = lower[edges[up, 1]] = True
    fragile = np.zeros(len(offsets), bool)
    for sign, facing, extreme in ((1, along > settings.fragility_normal, ~higher),
                                  (-1, along < -settings.fragility_normal, ~lower)):
        # sign +1: the surface faces +n, the material (and the plane that thins it) lies below.
        origins = np.vstack([points[facing], arrays.vertices[extreme]])
        if not len(origins):
            continue
        if len(origins) > settings.fragility_rays:
            origins = origins[np.linspace(0, len(origins) - 1, settings.fragility_rays).astype(int)]
        reach = settings.ray_distance(mesh, origins, -sign * normal)
        depth = np.minimum(reach, settings.fragility_tau)
        h = origins @ normal
        # Fragile offsets: d in (h - depth, h) for sign +1, (h, h + depth) for sign -1.
        lo, hi = (h - depth, h) if sign > 0 else (h, h + depth)
        first = np.searchsorted(offsets, lo, side="right")
        last = np.searchsorted(offsets, hi, side="left")
        marks = (np.bincount(first, minlength=len(offsets) + 1)
                 - np.bincount(last, minlength=len(offsets) + 1))
        fragile |= np.cumsum(marks)[:-1] > 0
    return fragile


def evaluate_normal(part, normal, settings, sections=True):
    """Measure every cut of ``part`` along ``normal``. ``settings`` is the search's Problem
    (spacing, printer, and the fields the enabled objectives need). ``sections`` False skips the
    cross-section samples (the costly part: the objectives then give lower bounds). Returns a
    CandidateBatch, or None when no plane along this normal passes through the part."""
    mesh = part.arrays()
    vertices = mesh.vertices
    normal = np.asarray(normal, float)
    heights = vertices @ normal
    offsets = candidate_offsets(heights, settings.plane_spacing, settings.printer)
    if len(offsets) == 0:
        return None
    below, seam, segments = _volumes_and_seams(part, normal, heights, offsets,
                                                part.seam_penalty(settings))
    volume = np.stack([below, part.volume - below])
    # Two frames: the parent's box (a child often keeps it) and one aligned with the cut.
    frames = np.stack([part.frame, obb.frame_with_axis(normal, mesh.hull)])
    extents = _half_extents(vertices, heights, offsets, frames, segments)
    thetas, _ = obb.theta(extents, settings.printer)           # (2, m, f)
    best_frame = thetas.argmin(axis=-1)
    theta = np.take_along_axis(thetas, best_frame[..., None], -1)[..., 0]
    batch = CandidateBatch(normal, offsets, volume, theta, best_frame, frames, seam, segments)
    if sections and settings.needs_sections:
        batch.sections = _sections(part, normal, offsets, segments, settings)
    if settings.needs_fragility:
        batch.fragile = _fragile(part, normal, offsets, settings)
    return batch
