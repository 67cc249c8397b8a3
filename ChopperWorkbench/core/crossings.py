"""Where a closed mesh's surface passes through itself, and the surface of the solid it encloses.

A scan or a modelled mesh can be one closed, oriented surface that crosses itself (a leg pushed
into a body, a fold of a scan): its faces then bound no single region, and exact mesh booleans
(manifold3d) assume they do, so a piece cut from it or a socket checked against it comes out
wrong near the crossing. `outer_surface` splits the faces along the curves where they cross and
keeps those with nothing of the model in front of them: the boundary of everything the surface
encloses (winding number ≥ 1), the solid a slicer prints.

The crossing tests take exact signs (_side), and each edge-through-face test is made once and
shared by every face that uses the edge, so the split surface closes; what does not resolve
cleanly (faces that only touch, faces overlapping in one plane, three sheets meeting in one face)
is reported, saying where, never guessed. The crossing points themselves are rounded doubles."""

import numpy as np

from .surface import edge_uses, winding_number


def crossing_pairs(vertices, faces):
    """(k, 2) pairs of faces whose surfaces cross: an edge of one passes through the other.
    Faces sharing an edge only meet there and are not tested."""
    return _Crossings(np.asarray(vertices, float), np.asarray(faces, np.int64)).pairs


def outer_surface(vertices, faces):
    """(vertices, faces, crossing pairs (k, 2)) of the closed, outward, consistently wound mesh
    with its self-crossings resolved: faces split along the crossing curves, and only those kept
    that bound the region the surface encloses. The mesh comes back as it was when nothing
    crosses. Raises ValueError, a clause saying what and where, when the crossing cannot be
    resolved (for "the surface passes through itself and …")."""
    vertices, faces = np.asarray(vertices, float), np.asarray(faces, np.int64)
    found = _Crossings(vertices, faces)
    if not len(found.pairs):
        return vertices, faces, found.pairs
    if found.degenerate is not None:
        raise ValueError(f"two of its faces touch without crossing cleanly (they meet at a "
                         f"corner or lie in one plane), near {_where(found.degenerate)}")
    points, split = found.split()
    keep = _bounding_patches(points, split)
    if not keep.any():
        raise ValueError(f"none of it bounds a solid once split, near {_where(found.centre())}")
    points, split = _compact(points, split[keep])
    if not _closed(split):
        raise ValueError(f"it does not close again once split there, near "
                         f"{_where(found.centre())}")
    left = _Crossings(points, split).pairs
    if len(left):
        raise ValueError(f"it still crosses itself once split, near "
                         f"{_where(points[split[left[0, 0]]].mean(axis=0))}")
    return points, split, found.pairs


def _where(point):
    return "(" + ", ".join(f"{x:.1f}" for x in point) + ") mm"


def _orient(a, b, c, d):
    """(b − a) × (c − a) · (d − a), row-wise: > 0 when d is on the side the normal of abc
    points to (floating point)."""
    return np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a)


def _side(a, b, c, d):
    """(n,) the exact sign (−1, 0, 1) of _orient: in double precision where its error bound
    settles it, then in extended precision (np.longdouble, where the platform has it), then
    exactly (integers: _exact_orient). Nearly coplanar faces, which a mesh has many of, are where
    the double-precision sign is noise: two neighbours on a flat region would seem to cross."""
    sign = np.zeros(len(a), np.int8)
    rows = np.arange(len(a))
    for kind in (np.float64, np.longdouble):
        if len(rows) == 0 or (kind is np.longdouble and np.finfo(kind).eps >= 2.0 ** -52):
            break
        det, permanent = _orient_bounded(*(x[rows].astype(kind) for x in (a, b, c, d)))
        sure = np.abs(det) >= 8 * np.finfo(kind).epsneg * permanent
        sign[rows[sure]] = np.sign(det[sure])
        rows = rows[~sure]
    if len(rows):
        sign[rows] = _exact_orient(a[rows], b[rows], c[rows], d[rows])
    return sign


def _orient_bounded(a, b, c, d):
    """(_orient, the permanent bounding its rounding error)."""
    u, v, w = b - a, c - a, d - a
    det = (w[:, 0] * (u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1])
           + w[:, 1] * (u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2])
           + w[:, 2] * (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]))
    u, v, w = np.abs(u), np.abs(v), np.abs(w)
    permanent = (w[:, 0] * (u[:, 1] * v[:, 2] + u[:, 2] * v[:, 1])
                 + w[:, 1] * (u[:, 2] * v[:, 0] + u[:, 0] * v[:, 2])
                 + w[:, 2] * (u[:, 0] * v[:, 1] + u[:, 1] * v[:, 0]))
    # exactly 0 with a zero permanent: a corner repeated, the sign is 0 and sure
    return det, np.where(permanent == 0, -1.0, permanent)


def _exact_orient(a, b, c, d):
    """(n,) the sign of _orient in integer arithmetic: every double is an integer times a power
    of two, so all of them are integers on the finest scale among them (Python integers, in
    object arrays: no overflow)."""
    mantissa, exponent = np.frexp(np.stack([a, b, c, d], axis=1))
    mantissa = (mantissa * 2.0 ** 53).astype(np.int64)      # exact: 53 bits
    exponent = exponent - 53
    finest = exponent[mantissa != 0].min() if mantissa.any() else 0
    shift = np.where(mantissa != 0, exponent - finest, 0)      # a zero has any exponent
    whole = mantissa.astype(object) << shift.astype(object)
    u, v, w = (whole[:, k] - whole[:, 0] for k in (1, 2, 3))
    det = (w[:, 0] * (u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1])
           + w[:, 1] * (u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2])
           + w[:, 2] * (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]))
    return (det > 0).astype(np.int8) - (det < 0).astype(np.int8)


def _box_pairs(low, high):
    """(k, 2) the pairs i < j of boxes (low, high: (n, 3)) that overlap or touch: one bulk query
    of an R-tree. (A hierarchical grid was faster on a 278,656-triangle scan but held every box
    pair of a cell at once: on CAD STLs, whose long slivers share cells with hundreds of small
    faces, 260 MB for 4,602 triangles.)"""
    from rtree import index
    properties = index.Property()
    properties.dimension = 3
    tree = index.Index(((k, (*low[k], *high[k]), None) for k in range(len(low))),
                       properties=properties)
    ids, counts = tree.intersection_v(low, high)
    ids, counts = ids.astype(np.int64), counts.astype(np.int64)
    query = np.repeat(np.arange(len(low)), counts)
    keep = query < ids
    return np.column_stack([query[keep], ids[keep]])


class _Crossings:
    """The crossing pairs of a mesh, the points where an edge passes through a face, and the
    split of the faces those points and crossings touch."""

    def __init__(self, vertices, faces):
        self.vertices, self.faces = vertices, faces
        self.degenerate = None
        edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        self.edges, inverse = np.unique(edges, axis=0, return_inverse=True)
        self.face_edges = inverse.reshape(-1, 3)      # edge k of a face runs corner k → k + 1
        pairs = self._candidates()
        self.pairs, self.segments = self._cross(pairs)

    def _candidates(self):
        """Face pairs whose boxes overlap and which share at most one corner."""
        corners = self.vertices[self.faces]
        pairs = _box_pairs(corners.min(axis=1), corners.max(axis=1))
        shared = (self.faces[pairs[:, 0], :, None] == self.faces[pairs[:, 1], None, :])
        pairs = pairs[shared.sum(axis=(1, 2)) <= 1]
        # faces cross only if each has corners on both sides of the other's plane (a shared
        # corner is on it)
        for one, other in ((0, 1), (1, 0)):
            plane, tested = self.faces[pairs[:, one]], self.faces[pairs[:, other]]
            a, b, c = (self.vertices[plane[:, k]] for k in range(3))
            side = np.zeros(tested.shape, np.int8)
            for k in range(3):
                rows = np.flatnonzero((plane != tested[:, k:k + 1]).all(axis=1))
                side[rows, k] = _side(a[rows], b[rows], c[rows],
                                      self.vertices[tested[rows, k]])
            pairs = pairs[(side > 0).any(axis=1) & (side < 0).any(axis=1)]
        return pairs

    def _cross(self, pairs):
        """(crossing pairs, their segments (k, 2) as point ids). Point ids below len(vertices)
        are vertices (a shared corner); the others index self.points, the edge-through-face
        points, made once per (edge, face)."""
        a_faces, b_faces = self.faces[pairs[:, 0]], self.faces[pairs[:, 1]]
        shared = a_faces[:, :, None] == b_faces[:, None, :]
        # tests: each edge of one face against the other face, unless the edge has the shared
        # corner (it meets the other face there, at that corner)
        tests, owner = [], []
        for one, other, corners, axis in ((0, 1, a_faces, 2), (1, 0, b_faces, 1)):
            on_shared = shared.any(axis=axis)             # (k, 3): corner k of this face
            for k in range(3):
                usable = ~(on_shared[:, k] | on_shared[:, (k + 1) % 3])
                rows = np.flatnonzero(usable)
                tests.append(np.column_stack([self.face_edges[pairs[rows, one], k],
                                              pairs[rows, other]]))
                owner.append(rows)
        tests, owner = np.vstack(tests), np.concatenate(owner)
        key, which = np.unique(tests[:, 0] * len(self.faces) + tests[:, 1], return_inverse=True)
        unique = np.column_stack([key // len(self.faces), key % len(self.faces)])
        hit, where = self._pierce(unique[:, 0], unique[:, 1])
        hits = hit[which.ravel()]
        count = np.bincount(owner[hits], minlength=len(pairs))
        corner = shared.any(axis=2).any(axis=1)
        crossing = np.where(corner, count == 1, count == 2)
        odd = np.where(corner, count > 1, (count == 1) | (count > 2))
        if odd.any():
            k = np.flatnonzero(odd)[0]
            self.degenerate = self.vertices[self.faces[pairs[k]]].reshape(-1, 3).mean(axis=0)
        # the pierced tests become points, numbered after the vertices
        point_of = np.full(len(unique), -1)
        point_of[hit] = len(self.vertices) + np.arange(hit.sum())
        self.points = where[hit]
        self.pierced = unique[hit]                        # (edge, face) of each point
        ends = np.full((len(pairs), 2), -1)
        filled = np.zeros(len(pairs), int)
        for test in np.flatnonzero(hits):
            k = owner[test]
            if crossing[k]:
                ends[k, filled[k]] = point_of[which.ravel()[test]]
                filled[k] += 1
        for k in np.flatnonzero(crossing & corner):       # the segment starts at the corner
            ends[k, 1] = a_faces[k][shared[k].any(axis=1)][0]
        return pairs[crossing], ends[crossing]

    def _pierce(self, edges, faces):
        """(hit (n,), point (n, 3)): whether edge ``edges[i]`` passes through the inside of face
        ``faces[i]``, and where. Each side of the face is tested with its corners in index order,
        so that the two faces sharing that side answer alike: an edge through the side between
        them passes through exactly one."""
        p, q = (self.vertices[self.edges[edges, k]] for k in range(2))
        corners = self.faces[faces]
        a, b, c = (self.vertices[corners[:, k]] for k in range(3))
        hit = _side(a, b, c, p) * _side(a, b, c, q) < 0
        sides = []
        for k in range(3):
            u, v = corners[:, k], corners[:, (k + 1) % 3]
            low, high = np.minimum(u, v), np.maximum(u, v)
            side = _side(p, q, self.vertices[low], self.vertices[high])
            sides.append(np.where(u < v, side, -side))
        sides = np.column_stack(sides)
        hit &= (sides > 0).all(axis=1) | (sides < 0).all(axis=1)
        above_p, above_q = _orient(a, b, c, p), _orient(a, b, c, q)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(above_p / (above_p - above_q), 0.0, 1.0)
        return hit, p + t[:, None] * (q - p)

    def centre(self):
        return self.vertices[self.faces[self.pairs.ravel()]].reshape(-1, 3).mean(axis=0)

    def split(self):
        """(points, faces): the vertices with the crossing points appended, and every face that
        a crossing passes through or a point lies on the edge of split into triangles along them
        (the others as they were)."""
        points = np.vstack([self.vertices, self.points])
        on_edge = {}
        for (edge, _), pid in zip(self.pierced, range(len(self.vertices), len(points))):
            on_edge.setdefault(int(edge), []).append(pid)
        segments = {}
        for (f, g), ends in zip(self.pairs, self.segments):
            for face in (f, g):
                segments.setdefault(int(face), []).append(tuple(ends))
        edge_faces = {}
        for face, row in enumerate(self.face_edges):
            for edge in row:
                if int(edge) in on_edge:
                    edge_faces.setdefault(int(edge), []).append(face)
        touched = set(segments) | {f for fs in edge_faces.values() for f in fs}
        pieces = [self._split_face(points, face, on_edge, segments.get(face, ()))
                  for face in sorted(touched)]
        kept = np.setdiff1d(np.arange(len(self.faces)), sorted(touched))
        return points, np.vstack([self.faces[kept]] + pieces)

    def _split_face(self, points, face, on_edge, segments):
        """(n, 3) triangles covering ``face``, with the points on its sides and its crossing
        segments as edges, wound like the face."""
        import shapely
        corners = self.faces[face]
        ring = []
        for k in range(3):
            u, v = int(corners[k]), int(corners[(k + 1) % 3])
            ring.append(u)
            along = on_edge.get(int(self.face_edges[face, k]), [])
            if along:
                d = points[v] - points[u]
                ring += sorted(along, key=lambda pid: float(np.dot(points[pid] - points[u], d)))
        normal = np.cross(points[corners[1]] - points[corners[0]],
                          points[corners[2]] - points[corners[0]])
        axes = [i for i in range(3) if i != int(np.argmax(np.abs(normal)))]
        own = sorted(set(ring) | {pid for segment in segments for pid in segment})
        flat = dict(zip(own, map(tuple, points[np.ix_(own, axes)])))   # in the face's plane
        ids = {xy: pid for pid, xy in flat.items()}
        lines = [shapely.LineString([flat[pid] for pid in ring + ring[:1]])]
        lines += [shapely.LineString([flat[pid] for pid in segment]) for segment in segments]
        regions = shapely.polygonize(shapely.get_parts(shapely.node(shapely.union_all(lines))))
        triangles = []
        for region in shapely.get_parts(regions):
            for triangle in shapely.get_parts(shapely.constrained_delaunay_triangles(region)):
                try:
                    triangles.append([ids[tuple(xy)] for xy in
                                      shapely.get_coordinates(triangle)[:3]])
                except KeyError:     # a point no edge or segment has: two crossings cross here
                    raise ValueError("its faces overlap in one plane or three sheets of it "
                                     f"meet in one face, near "
                                     f"{_where(points[corners].mean(axis=0))}") from None
        triangles = np.array(triangles, np.int64).reshape(-1, 3)
        t = points[triangles]
        turn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) @ normal
        triangles[turn < 0] = triangles[turn < 0][:, ::-1]
        area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
        if abs(area.sum() - 0.5 * np.linalg.norm(normal)) > 1e-6 * np.linalg.norm(normal):
            raise ValueError("a face does not split cleanly along the crossing, near "
                             f"{_where(points[corners].mean(axis=0))}")
        return triangles


def _bounding_patches(points, faces):
    """(F,) which faces bound the enclosed region: the surface is cut into patches along its
    crossing curves (edges four faces use), and a patch is kept when the winding number just in
    front of it is 0 (nothing of the model there) — one sample per patch, its largest face."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    _, counts, row = edge_uses(faces)
    if not np.isin(counts, (2, 4)).all():
        raise ValueError("its faces do not meet in pairs once split along the crossing")
    face = np.repeat(np.arange(len(faces)), 3)
    joined = counts[row] == 2
    size = len(faces) + len(counts)
    graph = coo_matrix((np.ones(joined.sum()), (face[joined], len(faces) + row[joined])),
                       shape=(size, size))
    _, labels = connected_components(graph, directed=False)
    labels = labels[:len(faces)]
    t = points[faces]
    area = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    keep = np.zeros(len(faces), bool)
    for patch in np.unique(labels):
        members = np.flatnonzero(labels == patch)
        sample = members[np.argmax(area[members])]
        others = np.delete(t, sample, axis=0)
        # on the face itself: the others' winding number is halfway between its two sides
        front = winding_number(t[sample].mean(axis=0)[None], others)[0] - 0.5
        if abs(front - round(front)) > 0.1:
            raise ValueError("its orientation is not consistent there, near "
                             f"{_where(t[sample].mean(axis=0))}")
        keep[members] = round(front) == 0
    return keep


def _compact(points, faces):
    used, inverse = np.unique(faces, return_inverse=True)
    return points[used], inverse.reshape(-1, 3)


def _closed(faces):
    """Every edge used by two faces, once in each direction."""
    _, counts, _ = edge_uses(faces)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    return bool((counts == 2).all()) and len(np.unique(directed, axis=0)) == len(directed)
