"""Fields over a model that the objectives sample (paper §3.2): which voxels lie inside it, how deep
a point lies in the material (connector feasibility: a connector fits where the depth exceeds its
radius), the first surface a ray meets (fragility: does a ray reach the cut plane unobstructed) and
ambient occlusion (seams: cheap to hide where little light reaches).

Rays are cast by Embree through ``mesh.ray`` when trimesh finds ``embreex``. Without it, trimesh's
own rtree caster manages only ~100 rays a second on a 50k-face mesh, so rays sharing a direction (a
fragility test's, ambient occlusion's) go through an exact vectorised caster here instead."""

import edt
import numpy as np
from scipy.spatial.transform import Rotation

# Voxels of padding around the mesh bounds: every grid face then lies outside the model, so the
# distance transform always has an outside voxel to measure to.
_PAD = 2

# Jitter of the sample points, in pitches: moves the parity rays off the grid lines on which the
# vertices of axis-aligned CAD models tend to sit, where a ray through a vertex or edge is
# ambiguous, and the centres off faces lying on grid planes, where round-off would decide their
# side voxel by voxel. Irrational ratios, so no simple lattice of vertices lines up with the
# jittered points.
_JITTER = 1e-6 * np.array([np.sqrt(2.0) - 1.0, np.sqrt(3.0) - 1.0, np.sqrt(5.0) - 2.0])

# (triangle, column) pairs tested at once in the parity fill: bounds memory at about 0.5 GB.
_PAIRS_PER_CHUNK = 4_000_000

# Rays start this far (times mesh.scale) along their direction, off the surface they leave.
_RAY_OFFSET = 1e-4

# Rays cast at once: bounds the memory of the rtree fallback, which expands rays into candidates.
_RAYS_PER_CHUNK = 200_000

# Without Embree, rays in at most this many distinct directions go through the vectorised
# parallel-ray caster, one pass per direction; more go through trimesh's (slow) rtree caster.
_MAX_PARALLEL_GROUPS = 64


def grid_for(bounds, pitch, pad=_PAD):
    """A regular grid of voxel centres covering ``bounds`` (2, 3) mm with at least ``pad`` voxels
    to spare on every side, centred on the bounds. Returns (origin (3,) mm: the centre of voxel
    (0, 0, 0), shape (3,) int)."""
    low, high = np.asarray(bounds, float)
    shape = np.ceil((high - low) / pitch - 1e-9).astype(np.int64) + 1 + 2 * pad
    origin = 0.5 * (low + high) - 0.5 * (shape - 1) * pitch
    return origin, shape


class _Projection:
    """A mesh's triangles projected along z onto the xy-plane, ready for point-in-triangle tests.

    Each edge's side test is evaluated with its endpoints in index order, so the two triangles
    sharing an edge compute the same number and a point near it lies in exactly one of them (or in
    both or neither at a silhouette fold, which keeps ray parity right): no ray slips through."""

    def __init__(self, vertices, faces):
        """vertices: (V, 3) mm, already turned so the rays run along +z; faces: (F, 3) int."""
        corner = np.asarray(faces)
        start = np.minimum(corner, np.roll(corner, -1, axis=1))   # edge k joins corners k, k+1
        end = np.maximum(corner, np.roll(corner, -1, axis=1))
        opposite = np.roll(corner, 1, axis=1)                      # the corner off edge k
        xy = vertices[:, :2]
        origin, edge = xy[start], xy[end] - xy[start]              # (F, 3, 2)
        inward = self._edge_functions(origin, edge, xy[opposite])  # (F, 3)
        # Zero: the triangle is seen edge-on, a segment no ray crosses in general position (its
        # neighbours carry the crossing).
        usable = np.all(inward != 0, axis=1)
        self.origin, self.edge, self.inward = origin[usable], edge[usable], inward[usable]
        self.positive = self.inward > 0
        self.opposite_z = vertices[opposite[usable], 2]            # (F', 3)
        triangle_xy = xy[corner[usable]]                           # (F', 3, 2)
        self.low, self.high = triangle_xy.min(axis=1), triangle_xy.max(axis=1)

    @staticmethod
    def _edge_functions(origin, edge, points):
        """Twice the signed area of (edge start, edge end, point): (k, 3) for origin, edge
        (k, 3, 2) and points (k, 3, 2) or (k, 1, 2)."""
        return edge[..., 0] * (points[..., 1] - origin[..., 1]) \
            - edge[..., 1] * (points[..., 0] - origin[..., 0])

    def __len__(self):
        return len(self.inward)

    def hits(self, tri, points):
        """For pairs (triangle index tri (k,), point (k, 2) mm): the pairs (m,) whose point lies in
        the triangle's projection, and the triangle's z there (m,) mm."""
        e = self._edge_functions(self.origin[tri], self.edge[tri], points[:, None, :])
        # On the triangle's side of every edge; a point exactly on an edge goes to its + side.
        which = np.flatnonzero(np.all((e >= 0) == self.positive[tri], axis=1))
        tri = tri[which]
        # Barycentric weight of a corner = edge function of the opposite edge / its value there.
        weight = e[which] / self.inward[tri]
        return which, np.einsum("tk,tk->t", weight, self.opposite_z[tri])


def _box_pairs(i0, i1, j0, j1):
    """Every (item, i, j) with i0 <= i < i1 and j0 <= j < j1, for items (t,). Three (k,) arrays."""
    ni, nj = np.maximum(i1 - i0, 0), np.maximum(j1 - j0, 0)
    count = ni * nj
    item = np.repeat(np.arange(len(count)), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    return item, i0[item] + local // nj[item], j0[item] + local % nj[item]


def _chunks(counts, limit=_PAIRS_PER_CHUNK):
    """Consecutive index ranges (as arrays) over items with these pair counts, each holding about
    ``limit`` pairs at most (an item with more sits alone): bounds the memory of the expansion."""
    total = np.cumsum(counts)
    cuts = np.unique(np.searchsorted(total, np.arange(1, total[-1] // limit + 1) * limit)) \
        if len(total) and total[-1] > limit else []
    return [c for c in np.split(np.arange(len(counts)), cuts) if len(c)]


def _column_crossings(vertices, faces, columns_x, columns_y):
    """Where the z-parallel columns (columns_x (nx,) × columns_y (ny,), sorted, mm) cross the
    surface: (i, j, z) for every crossing, (k,) each."""
    proj = _Projection(vertices, faces)
    i0 = np.searchsorted(columns_x, proj.low[:, 0], side="left")
    i1 = np.searchsorted(columns_x, proj.high[:, 0], side="right")
    j0 = np.searchsorted(columns_y, proj.low[:, 1], side="left")
    j1 = np.searchsorted(columns_y, proj.high[:, 1], side="right")
    out_i, out_j, out_z = [np.empty(0, np.int64)], [np.empty(0, np.int64)], [np.empty(0)]
    for chunk in _chunks(np.maximum(i1 - i0, 0) * np.maximum(j1 - j0, 0)):
        tri, i, j = _box_pairs(i0[chunk], i1[chunk], j0[chunk], j1[chunk])
        tri = chunk[tri]
        which, z = proj.hits(tri, np.column_stack([columns_x[i], columns_y[j]]))
        out_i.append(i[which]), out_j.append(j[which]), out_z.append(z)
    return np.concatenate(out_i), np.concatenate(out_j), np.concatenate(out_z)


def inside_voxels(mesh, pitch):
    """Which voxel centres of a regular grid over ``mesh.bounds`` (padded by 2 voxels) lie inside
    the closed mesh, by ray parity along z: a centre is inside where an odd number of surface
    crossings lie below it on its column. Vectorised over triangles (~0.17 s for 70k triangles at
    200³); the centres are jittered by ~1e-6 pitch so that vertices and faces on grid lines and
    planes do not make the result depend on round-off. A mesh with holes gives streaks.

    mesh: trimesh.Trimesh, mm; pitch: mm. Returns (mask (nx, ny, nz) bool, origin (3,) mm — the
    centre of voxel (0, 0, 0) —, pitch mm); voxel (i, j, k) is centred at
    origin + pitch·(i, j, k)."""
    pitch = float(pitch)
    origin, shape = grid_for(mesh.bounds, pitch)
    nx, ny, nz = (int(n) for n in shape)
    columns_x = origin[0] + pitch * (np.arange(nx) + _JITTER[0])
    columns_y = origin[1] + pitch * (np.arange(ny) + _JITTER[1])
    vertices = np.asarray(mesh.vertices, float)
    i, j, z = _column_crossings(vertices, np.asarray(mesh.faces), columns_x, columns_y)
    # A crossing at height z flips the parity of every centre at or above it: mark the first such
    # centre, then a running sum up each column (mod 2; uint8 wraps mod 256, keeping parity).
    k = np.clip(np.ceil((z - origin[2]) / pitch - _JITTER[2]), 0, nz).astype(np.int64)
    flips = np.bincount((i * ny + j) * (nz + 1) + k, minlength=nx * ny * (nz + 1))
    flips = flips.astype(np.uint8).reshape(nx, ny, nz + 1)[:, :, :nz]
    mask = (np.cumsum(flips, axis=2, dtype=np.uint8) & 1).astype(bool)
    return mask, origin, pitch


def default_pitch(bounds, max_voxels=8_000_000):
    """The grid pitch (mm) for a distance field over ``bounds`` (2, 3) mm: the longest side / 160,
    coarsened until the padded grid holds at most ``max_voxels``."""
    extent = np.ptp(np.asarray(bounds, float), axis=0)
    return _cap_pitch(bounds, max(float(extent.max()) / 160.0, 1e-9), max_voxels)


def _cap_pitch(bounds, pitch, max_voxels):
    for _ in range(20):                # converges in one or two steps; padding makes it inexact
        voxels = float(np.prod(grid_for(bounds, pitch)[1]))
        if voxels <= max_voxels:
            break
        pitch *= 1.02 * (voxels / max_voxels) ** (1.0 / 3.0)
    return pitch


class DistanceField:
    """Approximate depth inside the material: at a point, the distance (mm) to the nearest surface,
    positive inside and negative outside, trilinearly interpolated from a voxel grid.

    At voxel centres the value is the Euclidean distance to the nearest centre on the other side
    (inside/outside) less half a pitch, as the surface lies between the two. Error: about one pitch
    (the voxel model of the surface is off by up to ~0.9 pitch, interpolation adds little); a wall
    thinner than a pitch may be missed and read as outside. Points off the grid read as outside.

    Attributes: values (nx, ny, nz) float32 mm; origin (3,) mm, the centre of voxel (0, 0, 0);
    pitch mm."""

    def __init__(self, values, origin, pitch):
        self.values = values
        self.origin = np.asarray(origin, float)
        self.pitch = float(pitch)

    @classmethod
    def from_mesh(cls, mesh, pitch=None, max_voxels=8_000_000):
        """The field of a closed mesh (mm). pitch: mm, default the longest side of the bounds / 160;
        either way coarsened if the grid would exceed ``max_voxels`` (memory: ~30 bytes a voxel)."""
        pitch = default_pitch(mesh.bounds, max_voxels) if pitch is None \
            else _cap_pitch(mesh.bounds, float(pitch), max_voxels)
        mask, origin, pitch = inside_voxels(mesh, pitch)
        half = 0.5 * pitch
        # Outside is a flat -pitch/2, not a distance: callers only ask how deep a point is in
        # the material, and skipping the second transform halves the time.
        values = np.full(mask.shape, -half, np.float32)
        if mask.any():                 # there is always outside: the grid is padded
            depth = edt.edt(mask, anisotropy=(pitch,) * 3, black_border=False, parallel=0)
            values[mask] = depth[mask] - half
        return cls(values, origin, pitch)

    def distance(self, points):
        """Depth (n,) mm of points (n, 3) mm inside the material; <= 0 outside. The value of
        the nearest voxel centre: as accurate as the field itself (about a pitch) and several
        times faster than interpolating, which matters because the search asks for millions."""
        points = np.asarray(points, float).reshape(-1, 3)
        index = np.rint((points - self.origin) / self.pitch).astype(np.int64)
        shape = np.array(self.values.shape)
        off_grid = np.any((index < 0) | (index >= shape), axis=1)
        np.clip(index, 0, shape - 1, out=index)
        depth = self.values[index[:, 0], index[:, 1], index[:, 2]].astype(float)
        return np.where(off_grid, np.minimum(depth, 0.0), depth)


_last_connector_field = None   # (key, field): the search and the connector placement share it


def connector_field(mesh, radius, min_wall):
    """The DistanceField in which connectors of circumradius ``radius`` (the smallest allowed)
    with ``min_wall`` mm around their sockets are sized: fine enough to tell a connector's depth
    in the thinnest wall, within a 6M-voxel budget. The last one is kept, keyed by the mesh's
    data, as the placement asks for the field the search used."""
    global _last_connector_field
    extent = np.ptp(mesh.bounds, axis=0)
    pitch = float(min(extent.max() / 160, extent.min() / 24, (radius + min_wall) / 3))
    key = (hash(mesh), pitch)
    if _last_connector_field is None or _last_connector_field[0] != key:
        _last_connector_field = key, DistanceField.from_mesh(mesh, pitch, max_voxels=6_000_000)
    return _last_connector_field[1]


def _ray_starts(mesh, origins, directions):
    """Unit directions ((n, 3) or (3,), as given), the start offset (mm), offset starts (n, 3)."""
    origins = np.asarray(origins, float).reshape(-1, 3)
    directions = np.asarray(directions, float)
    unit = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
    offset = _RAY_OFFSET * float(mesh.scale)
    return unit, offset, origins + offset * unit


def has_fast_rays(mesh):
    """True when ``mesh.ray`` is Embree (trimesh found embreex), not the slow rtree caster."""
    return type(mesh.ray).__module__.endswith("ray_pyembree")


def _frame_along(direction):
    """Rows (3, 3): two unit axes normal to the unit ``direction``, then the direction."""
    helper = np.eye(3)[np.argmin(np.abs(direction))]
    u = np.cross(direction, helper)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(direction, u), direction])


def _parallel_hits(mesh, starts, direction):
    """Distance (n,) mm from each start (n, 3) along the one unit ``direction`` (3,) to the nearest
    face ahead; inf if none. Exact and vectorised: in a frame where the rays run along z, the faces
    are binned on a coarse xy-grid (about one cell per face) and each start is tested against the
    faces of its cell only."""
    frame = _frame_along(direction)
    proj = _Projection(np.asarray(mesh.vertices, float) @ frame.T, mesh.faces)
    query = starts @ frame.T
    distance = np.full(len(query), np.inf)
    if len(proj) == 0 or len(query) == 0:
        return distance
    low = proj.low.min(axis=0)
    span = np.maximum(proj.high.max(axis=0) - low, 1e-12)
    cell = max(np.sqrt(span[0] * span[1] / len(proj)), span.max() / 4096)
    cells = np.floor(span / cell).astype(np.int64) + 1                 # (2,)
    c0 = np.floor((proj.low - low) / cell).astype(np.int64)
    c1 = np.floor((proj.high - low) / cell).astype(np.int64) + 1
    tri, i, j = _box_pairs(c0[:, 0], c1[:, 0], c0[:, 1], c1[:, 1])
    key = i * cells[1] + j
    order = np.argsort(key, kind="stable")
    tri_by_cell = tri[order]
    per_cell = np.bincount(key, minlength=cells[0] * cells[1])
    first = np.cumsum(per_cell) - per_cell
    qc = np.floor((query[:, :2] - low) / cell).astype(np.int64)
    on_grid = np.all((qc >= 0) & (qc < cells), axis=1)
    q = np.flatnonzero(on_grid)
    q_key = qc[q, 0] * cells[1] + qc[q, 1]
    count = per_cell[q_key]
    for chunk in _chunks(count):
        n = count[chunk]
        ray = np.repeat(chunk, n)
        local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        face = tri_by_cell[first[q_key[ray]] + local]
        point = query[q[ray]]
        # Most faces of a cell miss a given point's bounding-box test, which is far cheaper.
        near = np.flatnonzero(np.all((proj.low[face] <= point[:, :2])
                                     & (point[:, :2] <= proj.high[face]), axis=1))
        which, z = proj.hits(face[near], point[near, :2])
        ahead = z - point[near[which], 2]
        hit = ahead > 0
        np.minimum.at(distance, q[ray[near[which[hit]]]], ahead[hit])
    return distance


def _cast(mesh, starts, unit, offset):
    """Distance (n,) mm from each start (n, 3) along its unit direction (n, 3) to the first face
    ahead (inf if none), with ``mesh.ray``: Embree, or trimesh's rtree caster (slow: ~100 rays/s
    on a 50k-face mesh, as every ray is tested against all faces its bounding box overlaps)."""
    distance = np.full(len(starts), np.inf)
    for chunk in np.array_split(np.arange(len(starts)), max(1, -(-len(starts) // _RAYS_PER_CHUNK))):
        if len(chunk):
            distance[chunk] = _cast_once(mesh, starts[chunk], unit[chunk])
    # Embree traces in float32: a ray leaving a face at a grazing angle can still report that face
    # at the start. Such hits (closer than half the start offset) are cast again one offset on.
    again = np.flatnonzero(distance < 0.5 * offset)
    if len(again):
        further = starts[again] + offset * unit[again]
        distance[again] = offset + _cast_once(mesh, further, unit[again])
    return distance


def _cast_once(mesh, starts, unit):
    # intersects_first is Embree's native query (the closest hit); intersects_location would trace
    # on past it, and with the rtree caster costs the same.
    distance = np.full(len(starts), np.inf)
    face = mesh.ray.intersects_first(starts, unit)
    rays = np.flatnonzero(face >= 0)
    face = face[rays]
    # The hit point from the face's plane, in float64 (Embree reports faces, traced in float32).
    normal = mesh.face_normals[face]
    along = np.einsum("ij,ij->i", normal, unit[rays])
    to_plane = np.einsum("ij,ij->i", normal, mesh.triangles[face, 0] - starts[rays])
    grazing = np.abs(along) < 1e-12           # ray in the face's plane: use its centroid instead
    t = np.where(grazing,
                 np.einsum("ij,ij->i", mesh.triangles_center[face] - starts[rays], unit[rays]),
                 to_plane / np.where(grazing, 1.0, along))
    distance[rays] = np.maximum(t, 0.0)
    return distance


def first_hit_distance(mesh, origins, directions):
    """Distance (n,) mm along each ray to its first intersection with the mesh; inf where the ray
    escapes. Rays start 1e-4 × mesh.scale along their direction (the distance still counts from
    the origin) so that a ray leaving a surface point does not hit the faces it starts on.

    origins: (n, 3) mm; directions: (3,) shared, or (n, 3); any length. Cast with Embree when
    trimesh has it; otherwise rays sharing a direction go through an exact vectorised caster (one
    pass per distinct direction, ~0.1 s plus ~3 µs a ray on a 50k-face mesh), and only when there
    are more than 64 distinct directions through trimesh's rtree caster (~100 rays/s)."""
    unit, offset, start = _ray_starts(mesh, origins, directions)
    if has_fast_rays(mesh):
        return offset + _cast(mesh, start, np.broadcast_to(unit, start.shape), offset)
    if unit.ndim == 1:
        return offset + _parallel_hits(mesh, start, unit)
    groups, inverse = np.unique(unit, axis=0, return_inverse=True)
    if len(groups) > _MAX_PARALLEL_GROUPS:
        return offset + _cast(mesh, start, unit, offset)
    distance = np.empty(len(start))
    inverse = inverse.reshape(-1)
    for g, direction in enumerate(groups):
        rays = np.flatnonzero(inverse == g)
        distance[rays] = _parallel_hits(mesh, start[rays], direction)
    return offset + distance


def sphere_directions(count, seed=0):
    """``count`` unit directions (count, 3) spread evenly over the sphere (a Fibonacci spiral),
    turned by a random rotation drawn from ``seed``."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    spiral = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    # A normalised Gaussian quaternion is a uniformly random rotation.
    quaternion = np.random.default_rng(seed).standard_normal(4)
    return Rotation.from_quat(quaternion / np.linalg.norm(quaternion)).apply(spiral)


def ambient_occlusion(mesh, rays=32, seed=0):
    """Per vertex, the cosine-weighted fraction of hemisphere directions around its normal that
    escape the mesh: 1 fully open, 0 enclosed (a vertex with no normal counts as open). The paper's
    seam penalty is low where this is low.

    The directions are shared by all vertices: 2 × ``rays`` spread over the sphere and turned at
    random by ``seed`` (deterministic), of which each vertex uses the ~``rays`` in its hemisphere,
    each weighted by its cosine to the normal — an unbiased estimate of the cosine-weighted
    openness whose noise varies smoothly over the surface instead of from vertex to vertex. Sharing
    them is also what makes it practical without Embree: all rays of one direction are cast in one
    vectorised pass. 20k vertices (40k faces), 32 rays: ~1 s with Embree, ~8 s without.

    Returns (V,) float in [0, 1]."""
    vertices = np.asarray(mesh.vertices, float)
    directions = sphere_directions(2 * rays, seed)                     # (D, 3)
    normals = np.asarray(mesh.vertex_normals, float)
    cosine = normals @ directions.T                                    # (V, D)
    vertex, k = np.nonzero(cosine > 1e-9)
    if has_fast_rays(mesh):
        escaped = np.isinf(first_hit_distance(mesh, vertices[vertex], directions[k]))
    else:
        escaped = np.empty(len(vertex), bool)
        for d, direction in enumerate(directions):
            pairs = np.flatnonzero(k == d)
            escaped[pairs] = np.isinf(first_hit_distance(mesh, vertices[vertex[pairs]], direction))
    weight = cosine[vertex, k]
    total = np.bincount(vertex, weight, minlength=len(vertices))
    open_ = np.bincount(vertex, weight * escaped, minlength=len(vertices))
    return np.where(total > 0, open_ / np.where(total > 0, total, 1.0), 1.0).clip(0.0, 1.0)
