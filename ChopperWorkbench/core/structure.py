"""Structural soundness under gravity (paper §3.2.3, eq. 5).

Used only when the user gives an upright direction. Once per model: voxelize it, split every
voxel into six tetrahedra, clamp the lowest 5 % of exterior vertices (at least 20), load by the
model's own weight and solve linear elasticity for the stress tensor σ. Per cut, cheaply: integrate
tension and shear on the cross-section,

    f_structure = Σ_C (1/A_C) ∫_C (α_t T_t + α_s T_s) dA,

with t = σ n the traction on the plane, T_t = max(n·t, 0) (compression ignored: printed plastics
resist it well) and T_s = |t − (n·t) n|.

Units throughout: mm, N, MPa (= N/mm²), tonnes (so density is tonne/mm³ and g = 9810 mm/s²).
"""

import time
from dataclasses import dataclass, field
from itertools import permutations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy import ndimage
from scipy.spatial import cKDTree

GRAVITY = 9810.0                 # mm/s²
PLA_DENSITY = 1.24e-9            # tonne/mm³ (1.24 g/cm³)
PLA_YOUNGS_MODULUS = 3500.0      # MPa
VOXELS_ALONG_LONGEST = 40
# Most voxels a default grid may have (~300k dofs): assembly plus the multigrid-CG solve then take
# ~4 s and ~750 MB on 2 cores (157k voxels: ~6 s, 1.1 GB). At 40 voxels along the longest side no
# model reaches it (a cube has 64k); it bounds the refinement of thin models (voxel_grid).
MAX_VOXELS = 100_000
# Fraction (and minimum number) of the exterior vertices clamped at the bottom (paper §3.2.3).
FIXED_FRACTION, FIXED_MINIMUM = 0.05, 20
# Cross-section tension counts fully, shear half: the printed connectors (prisms in slots) key the
# parts against sliding but only glue or friction hold them against being pulled apart.
ALPHA_TENSION, ALPHA_SHEAR = 1.0, 0.5

# Voxel corners are numbered by their bits, corner c = x + 2y + 4z, x, y, z in {0, 1}.
CORNERS = np.array([[c & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)])


def _kuhn_tetrahedra():
    """The six tetrahedra (6, 4) of corner indices that split a cube along its 0–7 diagonal: one
    per order of stepping along the axes (Kuhn's split). Every voxel is split the same way, so a
    face shared by two voxels is cut along the same diagonal on both sides: the mesh conforms."""
    tets = []
    for a, b, _ in permutations(range(3)):
        tet = [0, 1 << a, (1 << a) | (1 << b), 7]
        edges = CORNERS[tet[1:]] - CORNERS[tet[0]]
        if np.linalg.det(edges) < 0:      # positively oriented, so volumes come out positive
            tet[1], tet[2] = tet[2], tet[1]
        tets.append(tet)
    return np.array(tets)


KUHN = _kuhn_tetrahedra()


# ----------------------------------------------------------------------------------- voxelization

def default_pitch(mesh, voxels_along_longest=VOXELS_ALONG_LONGEST, max_voxels=MAX_VOXELS):
    """Voxel side (mm): the longest side of the bounding box over ``voxels_along_longest``, made
    coarser when the solid would need more than ``max_voxels`` voxels (volume / pitch³)."""
    pitch = float(np.max(mesh.extents)) / voxels_along_longest
    volume = abs(float(mesh.volume))
    if volume / pitch ** 3 > max_voxels:
        pitch = (volume / max_voxels) ** (1.0 / 3.0)
    return pitch


def voxelize(mesh, pitch):
    """Voxels whose centres lie inside the closed mesh.

    The grid is centred on the mesh's bounding box. Inside is decided by ray parity along z: every
    triangle toggles the voxels of each column whose centre lies above where the column's ray
    crosses it. Returns (origin (3,) mm, the grid's minimum corner; filled (nx, ny, nz) bool)."""
    vertices = np.asarray(mesh.vertices, float)
    faces = np.asarray(mesh.faces)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    shape = np.maximum(np.ceil((high - low) / pitch - 1e-9).astype(int), 1)
    origin = 0.5 * (low + high) - 0.5 * pitch * shape
    nx, ny, nz = shape
    # Rays a hair off the centres (irrational fractions of the pitch), so that they miss the
    # mesh's vertices and edges, which on CAD models often sit exactly above voxel centres.
    shift = pitch * 1e-7 * np.array([0.6180339887, 0.4142135624])
    toggles = np.zeros(nx * ny * (nz + 1), np.int64)
    for chunk in _face_chunks(vertices, faces, origin, pitch, shape, shift):
        column, z = _column_hits(vertices, faces[chunk], origin, pitch, shape, shift)
        # First voxel whose centre is above the hit: centre k = origin + (k + ½) pitch > z.
        k = np.clip(np.floor((z - origin[2]) / pitch - 0.5).astype(np.int64) + 1, 0, nz)
        toggles += np.bincount(column * (nz + 1) + k, minlength=len(toggles))
    toggles = toggles.reshape(nx, ny, nz + 1)
    filled = (np.cumsum(toggles, axis=2)[:, :, :nz] % 2).astype(bool)
    # A ray that crossed the surface an odd number of times grazed it (or the mesh is open):
    # decide those few columns voxel by voxel with trimesh's slower point test.
    odd = np.argwhere(toggles.sum(axis=2) % 2 == 1)
    if len(odd):
        i, j = np.repeat(odd, nz, axis=0).T
        k = np.tile(np.arange(nz), len(odd))
        centres = origin + pitch * (np.stack([i, j, k], axis=1) + 0.5)
        filled[i, j, k] = mesh.contains(centres)
    return origin, filled


def voxel_grid(mesh, pitch=None, refinements=2, factor=1.5, stray=0.05):
    """The pitch (mm) and voxelize's (origin, filled) for a solve.

    A given pitch is used as is. Otherwise default_pitch, refined by ``factor`` up to
    ``refinements`` times (staying under MAX_VOXELS) while more than ``stray`` of the voxels lie
    outside the largest face-connected pieces (one per body of the mesh): the model is thinner
    than the pitch somewhere, and its pieces would each carry their own weight."""
    refine = pitch is None
    pitch = default_pitch(mesh) if refine else float(pitch)
    origin, filled = voxelize(mesh, pitch)
    for _ in range(refinements if refine else 0):
        finer = pitch / factor
        if abs(float(mesh.volume)) / finer ** 3 > MAX_VOXELS \
                or _stray_fraction(filled, mesh) <= stray:
            break
        pitch = finer
        origin, filled = voxelize(mesh, pitch)
    if not filled.any():
        raise ValueError(f"no voxel of {pitch:.3g} mm lies inside the model: use a finer pitch")
    return pitch, origin, filled


def _stray_fraction(filled, mesh):
    """Fraction of the filled voxels outside the mesh.body_count largest face-connected pieces."""
    labels, count = ndimage.label(filled)
    if count == 0:
        return 1.0
    sizes = np.sort(np.bincount(labels.ravel())[1:])[::-1]
    return float(sizes[mesh.body_count:].sum()) / float(sizes.sum())


def _face_chunks(vertices, faces, origin, pitch, shape, shift, budget=4_000_000):
    """Slices of consecutive faces with about ``budget`` (triangle, column) candidate pairs each,
    bounding the memory of _column_hits on large meshes."""
    total = _column_ranges(vertices[faces], origin, pitch, shape, shift)[-1]
    group = (np.cumsum(total) - total) // budget               # chunk of each face
    cuts = np.flatnonzero(np.diff(group)) + 1
    edges = np.concatenate([[0], cuts, [len(faces)]])
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _column_ranges(triangles, origin, pitch, shape, shift):
    """Per triangle (F, 3, 3): first column indices (F, 2) and counts (F, 2) of the columns whose
    ray lies in its xy bounding box, and their total (F,)."""
    xy = triangles[:, :, :2] - origin[:2] - shift
    first = np.maximum(np.ceil(xy.min(axis=1) / pitch - 0.5).astype(np.int64), 0)
    last = np.minimum(np.floor(xy.max(axis=1) / pitch - 0.5).astype(np.int64), shape[:2] - 1)
    count = np.maximum(last - first + 1, 0)
    return first, count, count[:, 0] * count[:, 1]


def _column_hits(vertices, faces, origin, pitch, shape, shift):
    """Where the z rays cross the triangles: column index (k,) = i ny + j and height z (k,) mm."""
    triangles = vertices[faces]
    first, count, total = _column_ranges(triangles, origin, pitch, shape, shift)
    face = np.repeat(np.arange(len(faces)), total)
    local = np.arange(total.sum()) - np.repeat(np.cumsum(total) - total, total)
    i = first[face, 0] + local % np.maximum(count[face, 0], 1)
    j = first[face, 1] + local // np.maximum(count[face, 0], 1)
    ray = origin[:2] + shift + pitch * (np.stack([i, j], axis=1) + 0.5)     # (k, 2)
    a, b, c = (triangles[face, corner] for corner in range(3))
    area = _cross2(b[:, :2] - a[:, :2], c[:, :2] - a[:, :2])
    with np.errstate(divide="ignore", invalid="ignore"):
        # Barycentric coordinates of the ray in the triangle's xy shadow; vertical triangles
        # (zero shadow) are never crossed.
        la = _cross2(b[:, :2] - ray, c[:, :2] - ray) / area
        lb = _cross2(c[:, :2] - ray, a[:, :2] - ray) / area
        lc = 1.0 - la - lb
        hit = (area != 0) & (la >= 0) & (lb >= 0) & (lc >= 0)
    z = la[hit] * a[hit, 2] + lb[hit] * b[hit, 2] + lc[hit] * c[hit, 2]
    return (i * shape[1] + j)[hit], z


def _cross2(u, v):
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


# -------------------------------------------------------------------------------------- tet mesh

def voxel_nodes(filled, origin, pitch):
    """The shared corners of the filled voxels. Returns (nodes (n, 3) mm; corners (v, 8) node index
    of each voxel's corner c, voxels in np.argwhere(filled) order)."""
    shape = np.array(filled.shape)
    cells = np.argwhere(filled)                                   # (v, 3)
    grid = cells[:, None, :] + CORNERS                            # (v, 8, 3) grid node coordinates
    stride = np.array([(shape[1] + 1) * (shape[2] + 1), shape[2] + 1, 1])
    ids, corners = np.unique(grid @ stride, return_inverse=True)
    node_grid = np.stack(np.unravel_index(ids, tuple(shape + 1)), axis=1)
    return origin + pitch * node_grid, corners.reshape(-1, 8)


def exterior_nodes(filled):
    """For each grid node (nx+1, ny+1, nz+1): is it a corner of both a filled and an empty voxel
    (or of a filled voxel on the grid's edge)?"""
    padded = np.pad(filled, 1)
    nx, ny, nz = filled.shape
    around = np.stack([padded[a:a + nx + 1, b:b + ny + 1, c:c + nz + 1] for a, b, c in CORNERS])
    return around.any(axis=0) & ~around.all(axis=0)


def clamp(filled, origin, pitch, nodes, corners, up, fraction=FIXED_FRACTION,
          minimum=FIXED_MINIMUM):
    """The clamped nodes (paper §3.2.3) and the voxels that can be solved.

    In each face-connected piece of voxels, the lowest ``fraction`` of its exterior nodes along
    ``up`` are clamped, at least ``minimum`` (or all it has); nodes level with the last one chosen
    too, so that a flat bottom is clamped whole rather than in an arbitrary part. A model in one
    piece gets exactly the paper's rule; more pieces arise where the model is thinner than the
    pitch (or it has several bodies), and each would otherwise float and make K singular.
    A piece held by fewer than three non-collinear clamped nodes (it could still turn) is dropped.
    origin (3,) mm and pitch as from voxelize; nodes (n, 3) mm and corners (v, 8) as from
    voxel_nodes. Returns (fixed (n,) bool, held (v,) bool)."""
    labels, count = ndimage.label(filled)                     # 6-connectivity: shared faces
    label = labels[filled] - 1                                # (v,), np.argwhere order
    n = len(nodes)
    pair = np.unique(np.repeat(label, 8) * n + corners.ravel())
    piece, node = pair // n, pair % n
    shape = np.array(filled.shape)
    stride = np.array([(shape[1] + 1) * (shape[2] + 1), shape[2] + 1, 1])
    outer = exterior_nodes(filled).ravel()[node_grid(nodes[node], origin, pitch) @ stride]
    piece, node = piece[outer], node[outer]
    height = nodes[node] @ up
    order = np.lexsort((height, piece))
    piece, node, height = piece[order], node[order], height[order]
    size = np.bincount(piece, minlength=count)
    first = np.cumsum(size) - size
    take = np.minimum(np.maximum(np.ceil(fraction * size).astype(np.int64), minimum), size)
    limit = height[np.maximum(first + take - 1, 0)] if len(height) else np.zeros(count)
    chosen = height <= limit[piece] + 1e-6 * pitch
    fixed = np.zeros(n, bool)
    fixed[node[chosen]] = True
    return fixed, _held(piece[chosen], nodes[node[chosen]] / pitch, count)[label]


def node_grid(points, origin, pitch):
    """Integer grid coordinates (n, 3) of grid nodes at points (n, 3) mm."""
    return np.rint((points - origin) / pitch).astype(np.int64)


def _held(piece, x, count):
    """Per piece (count,): are three of its clamped points x (k, 3), in pitches, non-collinear?"""
    n = np.bincount(piece, minlength=count)
    mean = np.stack([np.bincount(piece, x[:, a], count) for a in range(3)], axis=1) \
        / np.maximum(n, 1)[:, None]
    centred = x - mean[piece]
    outer = centred[:, :, None] * centred[:, None, :]
    scatter = np.stack([np.bincount(piece, outer[:, a, b], count)
                        for a in range(3) for b in range(3)], axis=1).reshape(count, 3, 3)
    return (n >= 3) & (np.linalg.eigvalsh(scatter)[:, 1] > 1e-6)   # 2nd eigenvalue 0 on a line


# ------------------------------------------------------------------------------------ elasticity

def elasticity_matrix(youngs_modulus, poisson):
    """Isotropic D (6, 6), MPa, Voigt order xx, yy, zz, yz, xz, xy with engineering shears."""
    lam = youngs_modulus * poisson / ((1 + poisson) * (1 - 2 * poisson))
    mu = youngs_modulus / (2 * (1 + poisson))
    d = np.zeros((6, 6))
    d[:3, :3] = lam
    d[np.arange(3), np.arange(3)] += 2 * mu
    d[np.arange(3, 6), np.arange(3, 6)] = mu
    return d


def _strain_matrices(tets_xyz):
    """B (t, 6, 12) of linear tetrahedra with corners (t, 4, 3), and their volumes (t,)."""
    edges = tets_xyz[:, 1:] - tets_xyz[:, :1]                      # (t, 3, 3) rows: edges from 0
    inverse = np.linalg.inv(edges)                                 # columns: gradients of N1..N3
    grad = np.concatenate([-inverse.sum(axis=2, keepdims=True), inverse], axis=2)   # (t, 3, 4)
    gx, gy, gz = grad[:, 0], grad[:, 1], grad[:, 2]                # (t, 4) each
    b = np.zeros((len(tets_xyz), 6, 4, 3))
    b[:, 0, :, 0] = gx
    b[:, 1, :, 1] = gy
    b[:, 2, :, 2] = gz
    b[:, 3, :, 1], b[:, 3, :, 2] = gz, gy
    b[:, 4, :, 0], b[:, 4, :, 2] = gz, gx
    b[:, 5, :, 0], b[:, 5, :, 1] = gy, gx
    return b.reshape(-1, 6, 12), np.abs(np.linalg.det(edges)) / 6.0


def voxel_operators(pitch, youngs_modulus, poisson):
    """What is the same for every voxel: its stiffness K (24, 24), N/mm, over dofs (corner, axis),
    summed over its six tetrahedra; and S (6, 6, 24), MPa/mm, with S[t] u the Voigt stress of
    tetrahedron t for the voxel's corner displacements u (24,)."""
    b, volume = _strain_matrices(pitch * CORNERS[KUHN].astype(float))
    d = elasticity_matrix(youngs_modulus, poisson)
    dofs = (3 * KUHN[:, :, None] + np.arange(3)).reshape(6, 12)   # tet dof -> voxel dof
    scatter = np.zeros((6, 12, 24))
    scatter[np.arange(6)[:, None], np.arange(12), dofs] = 1.0
    b_voxel = b @ scatter                                          # (6, 6, 24)
    stiffness = np.einsum("t,tji,jk,tkl->il", volume, b_voxel, d, b_voxel)
    return stiffness, d @ b_voxel


def _lumped_volume(corners, pitch):
    """Volume (n,) mm³ lumped to each node: a quarter of each tetrahedron's to each corner."""
    per_corner = np.bincount(KUHN.ravel(), minlength=8) * pitch ** 3 / 24.0   # (8,)
    return np.bincount(corners.ravel(), np.tile(per_corner, len(corners)))


def assemble(corners, n_nodes, voxel_stiffness, chunk=8192):
    """Global stiffness (3n, 3n) CSR from the voxel stiffness, the same for all, and the voxels'
    corners (v, 8).

    Only the voxel matrix's non-zero entries go in (the split couples 46 of the 64 corner pairs),
    and voxels are summed ``chunk`` at a time: one COO of every voxel's entries would need ~1 GB at
    64k voxels before its duplicates were summed."""
    r, c = np.nonzero(voxel_stiffness)
    values = voxel_stiffness[r, c]
    shape = (3 * n_nodes, 3 * n_nodes)
    total = sp.csr_matrix(shape)
    for start in range(0, len(corners), chunk):
        dofs = (3 * corners[start:start + chunk, :, None] + np.arange(3)).reshape(-1, 24)
        dofs = dofs.astype(np.int32)
        rows, cols = dofs[:, r].ravel(), dofs[:, c].ravel()
        total = total + sp.coo_matrix((np.tile(values, len(dofs)), (rows, cols)), shape).tocsr()
    return total


def solve_clamped(stiffness, load, fixed_dofs, grid, rtol=1e-9):
    """Displacements (3n,) with u = 0 on fixed_dofs (3n,) bool and K u = f on the others.

    Conjugate gradient preconditioned by a geometric multigrid V-cycle on the voxel grid (grid
    (n, 3) int: each node's grid coordinates): 15–60 iterations whatever the size. Measured at
    25k dofs (a 200×20×200 mm wall at 5 mm): Jacobi-CG 1441 iterations, 1.5 s; SuperLU 2.5–7 s;
    this 0.1 s. At 54k dofs SuperLU took 42 s (3D fill-in), this 0.4 s."""
    free = np.flatnonzero(~fixed_dofs)
    u = np.zeros(len(load))
    if len(free) == 0 or not np.any(load[free]):
        return u
    k = stiffness[free][:, free].tocsr()
    u[free] = _pcg(k, load[free], _Multigrid(k, grid[free // 3], free % 3), rtol)
    return u


def _dot(a, b):
    # einsum, not np.dot: BLAS dot products spawn threads that, on a busy 2-core machine, made each
    # CG iteration ~7 times slower than its sparse product.
    return np.einsum("i,i->", a, b)


def _pcg(a, b, preconditioner, rtol, maxiter=2000):
    """Preconditioned conjugate gradient for SPD a: x with |b − a x| <= rtol |b|."""
    x = np.zeros_like(b)
    r = b.copy()
    z = preconditioner(r)
    p = z.copy()
    rz = _dot(r, z)
    goal = rtol ** 2 * _dot(b, b)
    for _ in range(maxiter):
        q = a @ p
        step = rz / _dot(p, q)
        x += step * p
        r -= step * q
        if _dot(r, r) <= goal:
            return x
        z = preconditioner(r)
        rz, rz_old = _dot(r, z), rz
        p = z + (rz / rz_old) * p
    raise RuntimeError("the elasticity solve did not converge")


def _coarsening(grid, axis):
    """Trilinear prolongation P (d, dc) from the grid with twice the spacing. grid (d, 3) int: node
    coordinates of each dof, axis (d,) its component; every coarse dof some fine dof interpolates
    from is kept. Returns (P csr, coarse grid (dc, 3), coarse axis (dc,))."""
    odd = grid % 2
    # Per axis an even node sits on a coarse node (weight 1), an odd one halfway between two.
    parents = grid[:, None, :] // 2 + CORNERS * odd[:, None, :]            # (d, 8, 3)
    half = 0.5 * odd[:, None, :]
    weight = np.where(CORNERS == 1, half, 1 - half).prod(axis=2)           # (d, 8), 0: no parent
    dims = grid.max(axis=0) // 2 + 2
    key = np.ravel_multi_index(np.moveaxis(parents, 2, 0), dims) * 3 + axis[:, None]  # (d, 8)
    live = weight > 0
    keys, column = np.unique(key[live], return_inverse=True)
    rows = np.broadcast_to(np.arange(len(grid))[:, None], key.shape)[live]
    p = sp.csr_matrix((weight[live], (rows, column)), shape=(len(grid), len(keys)))
    coarse_grid = np.stack(np.unravel_index(keys // 3, dims), axis=1)
    return p, coarse_grid, keys % 3


class _Multigrid:
    """A symmetric V-cycle (damped Jacobi smoothing, Galerkin coarse operators, LU at the bottom),
    as a preconditioner for CG."""

    def __init__(self, a, grid, axis, coarsest=3000, omega=0.6, sweeps=2):
        self.levels, self.omega, self.sweeps = [], omega, sweeps
        while a.shape[0] > coarsest:
            p, grid, axis = _coarsening(grid, axis)
            if p.shape[1] > 0.7 * p.shape[0]:     # thin everywhere: coarsening no longer pays
                break
            self.levels.append((a, 1.0 / a.diagonal(), p))
            a = (p.T @ a @ p).tocsr()
        # Where the fine model is thinner than the coarse spacing, coarse basis functions can be
        # dependent (P v = 0): A_c is then singular along v, but P^T r has no part along v and P
        # drops whatever comes back, so a tiny shift of the diagonal suffices.
        shift = 1e-10 * a.diagonal().max()
        self.bottom = spla.splu((a + shift * sp.identity(a.shape[0])).tocsc())

    def __call__(self, b, level=0):
        if level == len(self.levels):
            return self.bottom.solve(b)
        a, inverse_diagonal, p = self.levels[level]
        x = self.omega * inverse_diagonal * b
        for _ in range(self.sweeps - 1):
            x += self.omega * inverse_diagonal * (b - a @ x)
        x += p @ self(p.T @ (b - a @ x), level + 1)
        for _ in range(self.sweeps):     # as many sweeps after as before: the cycle is symmetric
            x += self.omega * inverse_diagonal * (b - a @ x)
        return x


# --------------------------------------------------------------------------------- stress field

@dataclass
class StressField:
    """Stress under self-weight on a voxel grid (paper §3.2.3).

    The stress of a voxel is the mean of its six constant-stress tetrahedra (they have equal
    volumes): smoother than any one of them and the best constant estimate over the voxel."""
    origin: np.ndarray           # (3,) mm, minimum corner of the grid
    pitch: float                 # mm, voxel side
    voxel_index: np.ndarray      # (nx, ny, nz) int: row in voxel_stress, -1 for empty voxels
    voxel_stress: np.ndarray     # (v, 3, 3) MPa
    tet_stress: np.ndarray       # (v, 6, 3, 3) MPa, per tetrahedron (KUHN order) of each voxel
    nodes: np.ndarray            # (n, 3) mm
    displacement: np.ndarray     # (n, 3) mm
    fixed: np.ndarray            # (n,) bool, clamped nodes
    up: np.ndarray               # (3,) unit
    timings: dict = field(default_factory=dict)   # seconds: voxelize, assemble, solve, stress
    _tree: object = field(default=None, repr=False)

    @classmethod
    def from_mesh(cls, mesh, up, density=PLA_DENSITY, youngs_modulus=PLA_YOUNGS_MODULUS,
                  poisson=0.35, pitch=None):
        """Solve a closed mesh (mm) standing upright along ``up`` (3,) under its own weight.

        density: tonne/mm³; youngs_modulus: MPa; pitch: voxel side, mm (None: voxel_grid's choice).
        Raises ValueError when no voxel fits inside the model or no piece of it can be held."""
        up = np.asarray(up, float)
        up = up / np.linalg.norm(up)
        timings = {}

        start = time.perf_counter()
        pitch, origin, filled = voxel_grid(mesh, pitch)
        timings["voxelize"] = time.perf_counter() - start

        start = time.perf_counter()
        nodes, corners = voxel_nodes(filled, origin, pitch)
        fixed, held = clamp(filled, origin, pitch, nodes, corners, up)
        if not held.any():
            raise ValueError("no piece of the voxelized model rests on enough clamped vertices")
        if not held.all():                      # drop the pieces that would turn, renumber nodes
            filled = filled.copy()
            filled[tuple(np.argwhere(filled)[~held].T)] = False
            keep, corners = np.unique(corners[held], return_inverse=True)
            corners = corners.reshape(-1, 8)
            nodes, fixed = nodes[keep], fixed[keep]
        stiffness_voxel, stress_voxel = voxel_operators(pitch, youngs_modulus, poisson)
        stiffness = assemble(corners, len(nodes), stiffness_voxel)
        # Body force ρ g per unit volume, downwards (−up), lumped to the nodes.
        load = (-density * GRAVITY * _lumped_volume(corners, pitch)[:, None] * up).ravel()
        timings["assemble"] = time.perf_counter() - start

        start = time.perf_counter()
        u = solve_clamped(stiffness, load, np.repeat(fixed, 3), node_grid(nodes, origin, pitch))
        timings["solve"] = time.perf_counter() - start

        start = time.perf_counter()
        u_voxel = u.reshape(-1, 3)[corners].reshape(len(corners), 24)
        tet_stress = voigt_to_tensor(np.einsum("tsd,vd->vts", stress_voxel, u_voxel))
        index = np.full(filled.shape, -1, np.int64)
        index[filled] = np.arange(len(corners))
        timings["stress"] = time.perf_counter() - start
        return cls(origin, pitch, index, tet_stress.mean(axis=1), tet_stress, nodes,
                   u.reshape(-1, 3), fixed, up, timings)

    def stress_at(self, points):
        """σ (n, 3, 3), MPa, of the voxel holding each point (n, 3) mm. A point in an empty voxel or
        off the grid (cross-sections graze the surface, where the voxels only approximate it)
        gets the nearest filled voxel's σ, however far that is."""
        points = np.asarray(points, float).reshape(-1, 3)
        cell = np.floor((points - self.origin) / self.pitch).astype(np.int64)
        shape = np.array(self.voxel_index.shape)
        on_grid = np.all((cell >= 0) & (cell < shape), axis=1)
        row = np.full(len(points), -1, np.int64)
        row[on_grid] = self.voxel_index[tuple(cell[on_grid].T)]
        missing = row < 0
        if missing.any():
            row[missing] = self._nearest_voxels(points[missing])
        return self.voxel_stress[row]

    def _nearest_voxels(self, points):
        if self._tree is None:
            centres = self.origin + self.pitch * (np.argwhere(self.voxel_index >= 0) + 0.5)
            self._tree = cKDTree(centres)      # argwhere order is the row order of voxel_stress
        return self._tree.query(points)[1]


def voigt_to_tensor(voigt):
    """Symmetric tensors (..., 3, 3) from Voigt vectors (..., 6) ordered xx, yy, zz, yz, xz, xy."""
    i = np.array([[0, 5, 4], [5, 1, 3], [4, 3, 2]])
    return voigt[..., i]


# ---------------------------------------------------------------------------------- objective

def structure_objective(field, normal, points, weights, index, m,
                        alpha_t=ALPHA_TENSION, alpha_s=ALPHA_SHEAR):
    """Eq. 5 for m candidate cuts sharing the plane normal (3,): the area-weighted mean over each
    cut's cross-section of α_t T_t + α_s T_s, MPa (times the α's units).

    points (N, 3) mm sample the cross-sections; weights (N,) mm² the area each stands for;
    index (N,) int in [0, m) the cut each belongs to. Returns (m,); 0 for a cut with no samples.

    α_t = 1, α_s = 0.5 by default (ALPHA_TENSION, ALPHA_SHEAR): the value is then in MPa. The paper
    ties the α's to the material's tensile and shear strength; 1/strength each makes it unitless."""
    normal = np.asarray(normal, float)
    normal = normal / np.linalg.norm(normal)
    weights = np.asarray(weights, float)
    index = np.asarray(index, np.int64)
    traction = field.stress_at(points) @ normal                    # (N, 3), σ is symmetric
    normal_stress = traction @ normal
    tension = np.maximum(normal_stress, 0.0)                       # compression is harmless
    shear = np.linalg.norm(traction - normal_stress[:, None] * normal, axis=1)
    integral = np.bincount(index, weights * (alpha_t * tension + alpha_s * shear), minlength=m)
    area = np.bincount(index, weights, minlength=m)
    return np.divide(integral, area, out=np.zeros(m), where=area > 0)
