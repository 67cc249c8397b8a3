"""The model's dominant reflective symmetry and the symmetry objective (paper §3.2, eq. 9).

Detection follows the paper: planes through the centre of mass with 500 uniformly spread normals,
each scored by the Hausdorff distance between 10,000 uniform surface samples and their mirror
image; the best counts as the symmetry plane if that distance is under 0.1 × the bounding-box
diagonal. Because 500 normals lie ~6° apart, the best few are then refined locally, so that a
true mirror plane comes out exact up to the sampling noise rather than a grid step off."""

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial import cKDTree

from .normals import hemisphere_directions

# The first pass ranks all directions by a distance field of the samples on a grid of this many
# cells along the box's longest side (error under two cells, ~3% of the diagonal), looked up at
# the mirror images of this many of them: a prefix of the (random-order) samples is itself a
# uniform sample. Exact kd-tree queries of all samples for 500 planes took 6 s; this ~0.2 s.
_SCREEN_CELLS = 64
_SCREEN_SAMPLES = 2000

# Directions refined, and how far apart (degrees) they must be: near neighbours of one minimum
# would refine to the same plane.
_REFINE_SEEDS = 3
_SEED_SEPARATION = 15.0

# Refinement steps, the samples it pairs up, the share of pairs it trusts, and when it has
# converged.
_REFINE_ITERATIONS = 15
_REFINE_SAMPLES = 3000
_REFINE_KEEP = 0.9
_REFINE_TOLERANCE = 1e-7

# Pairwise old-vs-new distances are computed in chunks of at most this many entries.
_CHUNK = 2_000_000
# Where padding points sit (mm, about the samples' centre): squared, still a float32.
_FAR = 1e18


@dataclass
class SymmetryPlane:
    normal: np.ndarray      # (3,) unit
    offset: float           # mm: the plane is normal · x = offset
    distance: float         # mm: Hausdorff distance between the samples and their reflection

    def reflect(self, points):
        """Mirror images (n, 3) mm of points (n, 3) mm in the plane."""
        return _reflect(np.asarray(points, float), self.normal, self.offset)


def _reflect(points, normal, offset):
    return points - 2.0 * (points @ normal - offset)[:, None] * normal


def _hausdorff(tree, points, normal, offset):
    """Hausdorff distance (mm) between points (n, 3) and their reflection. Reflection R is an
    isometric involution, so max_p min_q |Rp − q| = max_p min_q |p − Rq| (apply R inside the norm
    and rename): the two directed distances are equal and one query against the tree of the
    points themselves gives both."""
    distance, _ = tree.query(_reflect(points, normal, offset), workers=-1)
    return float(distance.max())


def _distance_field(points, cells):
    """Distance (mm) from every cell centre of a grid over the points' box to the nearest cell
    holding a point. Returns (field (a, b, c), grid origin (3,) mm, cell size mm)."""
    low = points.min(axis=0)
    size = max(float(np.ptp(points, axis=0).max()), 1e-12) / cells
    shape = np.floor(np.ptp(points, axis=0) / size).astype(np.int64) + 1
    empty = np.ones(shape, bool)
    empty[tuple(np.minimum(((points - low) / size).astype(np.int64), shape - 1).T)] = False
    return ndimage.distance_transform_edt(empty, sampling=size), low, size


def _screen(points, centre, directions):
    """Approximate Hausdorff distances (d,) mm of the planes through centre with normals
    (d, 3): the distance field at the mirror images of a prefix of the samples, plus how far
    an image lies outside the field's grid (the samples all lie inside it)."""
    field, low, size = _distance_field(points, _SCREEN_CELLS)
    # Grid coordinates of image p − 2h n, axis by axis as (s, d) arrays; single precision is
    # ample at the field's resolution and halves the memory traffic.
    subset = points[:_SCREEN_SAMPLES]
    heights = (subset @ directions.T - directions @ centre).astype(np.float32)   # (s, d) mm
    twice_height = np.float32(2.0 / size) * heights                              # in cells
    start = ((subset - low) / size).astype(np.float32)
    flat = np.zeros(twice_height.shape, np.int64)
    outside = np.zeros(twice_height.shape, np.float32)
    for axis, extent in enumerate(field.shape):
        u = start[:, axis, None] - twice_height * directions[:, axis].astype(np.float32)
        clipped = np.clip(u, 0.0, extent - 1e-3)
        outside += (u - clipped) ** 2
        flat = flat * extent + clipped.astype(np.int64)
    distance = field.ravel()[flat] + size * np.sqrt(outside)
    return distance.max(axis=0)


def _seeds(directions, scores, count, separation_degrees):
    """Indices of up to ``count`` best-scoring directions no two within the separation angle
    (antipodes count as equal)."""
    limit = np.cos(np.radians(separation_degrees))
    chosen = []
    for index in np.argsort(scores, kind="stable"):
        if all(abs(directions[index] @ directions[c]) < limit for c in chosen):
            chosen.append(index)
            if len(chosen) == count:
                break
    return chosen


def _best_reflection(p, q):
    """The plane (normal (3,), offset mm) whose reflection takes points p (n, 3) closest to q
    (n, 3) in the least-squares sense. Writing R x = x − 2(n·x − d) n, the best d for a given n is
    n·(p̄ + q̄)/2; substituting it, mean |Rp − q|² = const + nᵀ(4 sym(mean q̃ p̃ᵀ) − ΔΔᵀ)n with
    centred p̃, q̃ and Δ = p̄ − q̄, so n is that matrix's eigenvector of least eigenvalue."""
    p_mean, q_mean = p.mean(axis=0), q.mean(axis=0)
    cross = (q - q_mean).T @ (p - p_mean) / len(p)
    delta = p_mean - q_mean
    matrix = 2.0 * (cross + cross.T) - np.outer(delta, delta)
    normal = np.linalg.eigh(matrix)[1][:, 0]
    return normal, float(normal @ (0.5 * (p_mean + q_mean)))


def _refine(tree, points, normal, offset, scale):
    """Iterative closest points for a mirror: pair samples (a prefix of points (n, 3) mm) with
    the sample (in tree) nearest their mirror image, move the plane to the best reflection of
    those pairs, repeat. Returns (normal (3,), offset mm)."""
    subset = points[:_REFINE_SAMPLES]
    for _ in range(_REFINE_ITERATIONS):
        distance, nearest = tree.query(_reflect(subset, normal, offset), workers=-1)
        # The worst pairs are samples whose mirror image has no counterpart (a plane still off,
        # or a model only partly symmetric): they would drag the plane, so they are left out.
        keep = distance <= np.quantile(distance, _REFINE_KEEP)
        new_normal, new_offset = _best_reflection(subset[keep], tree.data[nearest[keep]])
        if new_normal @ normal < 0:
            new_normal, new_offset = -new_normal, -new_offset
        step = np.linalg.norm(new_normal - normal) + abs(new_offset - offset) / scale
        normal, offset = new_normal, new_offset
        if step < _REFINE_TOLERANCE:
            break
    return normal, offset


def _canonical(normal, offset):
    """The same plane with the normal's largest component positive, so results are stable."""
    if normal[np.argmax(np.abs(normal))] < 0:
        return -normal, -offset
    return normal, offset


def detect_symmetry(mesh, samples=10000, directions=500, seed=0, threshold=0.1):
    """The dominant reflective symmetry of a (watertight) trimesh, or None when even the best
    plane's Hausdorff distance is not below threshold × the bounding-box diagonal.

    Candidate planes pass through mesh.center_mass with ``directions`` normals from
    ``hemisphere_directions``; each is scored (approximately, by a distance field), the best
    few well-separated ones are refined by mirror ICP (normal and offset), and the returned plane
    is the one, refined or not, of least exact Hausdorff distance over all ``samples`` samples.
    Measured with 10,000 samples and 500 directions on this 2-core machine while other jobs kept
    it busy (load ~4): 0.4–1.0 s wall, 0.3–0.6 s CPU."""
    points, _ = trimesh.sample.sample_surface(mesh, samples, seed=np.random.default_rng(seed))
    points = np.asarray(points, float)
    diagonal = float(np.linalg.norm(np.ptp(mesh.bounds, axis=0)))
    centre = np.asarray(mesh.center_mass, float)
    if not np.all(np.isfinite(centre)):   # no enclosed volume: fall back to the surface centroid
        centre = points.mean(axis=0)
    tree = cKDTree(points)
    normals = hemisphere_directions(directions)
    scores = _screen(points, centre, normals)

    best = None
    for index in _seeds(normals, scores, _REFINE_SEEDS, _SEED_SEPARATION):
        start = (normals[index], float(normals[index] @ centre))
        for normal, offset in (start, _refine(tree, points, *start, diagonal)):
            distance = _hausdorff(tree, points, normal, offset)
            if best is None or distance < best.distance:
                best = SymmetryPlane(*_canonical(normal, offset), distance)
    if best is None or best.distance >= threshold * diagonal:
        return None
    return best


def symmetry_objective(plane, d0, old_points, new_points, new_index, m):
    """Paper eq. 9 for m candidate trees at once: (m,) values, 0 when plane is None.

    Candidate j samples P_j = old_points (k, 3) mm, shared by all (k may be 0), together with
    new_points[new_index == j] (new_points (N, 3) mm, new_index (N,) in [0, m)). Its value is
    (1/d0) · RMS over p ∈ P_j of min over q ∈ P_j of |p − reflect(q)|, d0 in mm; a candidate
    without points scores 0.

    Every term is a dense distance matrix, not a kd-tree: the point sets are small (k is
    a few hundred, each candidate's new points a few dozen, N a few thousand), where building
    and querying trees per batch cost ~10x the arithmetic (9 of the bracket's 79 s search)."""
    if plane is None:
        return np.zeros(m)
    old = np.asarray(old_points, float).reshape(-1, 3)
    new = np.asarray(new_points, float).reshape(-1, 3)
    group = np.asarray(new_index, np.int64).reshape(-1)
    counts = np.bincount(group, minlength=m)
    order = np.argsort(group, kind="stable")
    new, group = new[order], group[order]
    mirrored = plane.reflect(new)
    # single precision about a common centre: ~1e-7 relative to the model's size, far below
    # what eq. 9 resolves, and half the memory traffic
    everything = np.concatenate([old, new])
    centre = everything.mean(axis=0) if len(everything) else np.zeros(3)
    old32 = np.asarray(old - centre, np.float32)
    new32, mirrored32 = (np.asarray(a - centre, np.float32) for a in (new, mirrored))

    sums = np.zeros(m)
    new_best = _within_groups(new32, mirrored32, counts)     # (N,) squared
    if len(old):
        old_best = _squared(old32, np.asarray(plane.reflect(old) - centre, np.float32)).min(1)
        occupied = np.flatnonzero(counts)
        old_sums = np.full(m, old_best.sum())
        if len(new):
            from_old, old_sums[occupied] = _old_against_new(old32, mirrored32, counts, occupied,
                                                            old_best)
            new_best = np.minimum(new_best, from_old)
        sums += old_sums
    sums += np.bincount(group, new_best, minlength=m)
    total = len(old) + counts
    values = np.sqrt(sums / np.maximum(total, 1)) / d0
    return np.where(total > 0, values, 0.0)


def _squared(a, b):
    """(len(a), len(b)) squared distances between points a (n, 3) and b (k, 3), built axis by
    axis from differences (no |a|² + |b|² − 2a·b cancellation, and no BLAS call, whose threads
    stall on a busy machine)."""
    squared = np.subtract.outer(a[:, 0], b[:, 0])
    squared *= squared
    for axis in (1, 2):
        term = np.subtract.outer(a[:, axis], b[:, axis])
        term *= term
        squared += term
    return squared


def _within_groups(new, mirrored, counts):
    """Squared distance (N,) from each new point (sorted by candidate, ``counts`` (m,) per
    candidate) to the nearest mirrored new point of its own candidate: one padded
    (candidates, most, most) block, the padding far away (its rows are dropped, and every
    candidate has a real image nearer than any padding)."""
    if not len(new):
        return np.zeros(0)
    occupied = np.flatnonzero(counts)
    sizes = counts[occupied]
    most = int(sizes.max())
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    slot = np.arange(len(new)) - np.repeat(starts, sizes)            # place within its group
    row = np.repeat(np.arange(len(occupied)), sizes)
    padded = np.full((3, len(occupied), most), _FAR, np.float32)    # axis by axis: contiguous
    images = np.full((3, len(occupied), most), _FAR, np.float32)
    padded[:, row, slot], images[:, row, slot] = new.T, mirrored.T
    squared = np.zeros((len(occupied), most, most), np.float32)
    for axis in range(3):
        term = padded[axis, :, :, None] - images[axis, :, None, :]
        term *= term
        squared += term
    return squared.min(axis=2)[row, slot].astype(float)


def _old_against_new(old, mirrored, counts, occupied, old_best):
    """The old points against the candidates' mirrored new points ``mirrored`` (N, 3), sorted
    by candidate (``counts`` (m,)): returns (squared distance (N,) from each new point to the
    nearest mirrored old point, and for each occupied candidate Σ over old points of the squared
    distance to the nearest mirrored point among the old ones (old_best (k,)) and that
    candidate's new ones).

    |p − Rq| for old p and new q fills a (k, N) matrix, in chunks of rows. Its column minima are
    the first result, as |q − Rp| = |Rq − p| (R is an isometry); with columns sorted by
    candidate, a minimum.reduceat per run of columns gives each old point's best within each
    candidate."""
    starts = np.concatenate([[0], np.cumsum(counts)])[occupied]
    sums = np.zeros(len(occupied))
    from_old = np.full(len(mirrored), np.inf, np.float32)
    rows = max(1, _CHUNK // len(mirrored))
    for first in range(0, len(old), rows):
        chunk = slice(first, first + rows)
        squared = _squared(old[chunk], mirrored)
        np.minimum(from_old, squared.min(axis=0), out=from_old)
        best = np.minimum.reduceat(squared, starts, axis=1)          # (rows, occupied)
        sums += np.minimum(best, old_best[chunk, None]).sum(axis=0)
    return from_old.astype(float), sums


def symmetry_of_points(plane, d0, points):
    """Paper eq. 9 for one tree whose cut planes were sampled at points (n, 3) mm: a float."""
    points = np.asarray(points, float).reshape(-1, 3)
    return float(symmetry_objective(plane, d0, points, np.empty((0, 3)),
                                    np.empty(0, np.int64), 1)[0])
