"""A part during the search: a closed, outward-oriented triangle mesh and what is known of its box."""

from dataclasses import dataclass

import numpy as np
import trimesh

from . import obb


@dataclass
class MeshArrays:
    vertices: np.ndarray            # (V, 3)
    faces: np.ndarray               # (F, 3)
    edges_unique: np.ndarray        # (E, 2)
    faces_unique_edges: np.ndarray  # (F, 3) edge i of a face joins its corners i and i+1
    hull: np.ndarray                # (H, 3) convex hull vertices


@dataclass
class Part:
    mesh: trimesh.Trimesh
    volume: float            # mm³
    theta: int               # Θ: printer volumes its best known box needs
    frame: np.ndarray        # (3, 3) rows: axes of that box
    permutation: int         # printer-axis assignment reaching theta (obb.AXIS_PERMUTATIONS)
    extents: np.ndarray      # (3,) the box's extents along frame, mm
    cell: tuple = ()         # ((normal, offset, side), ...) the BSP cell: side·(n·x − d) ≥ 0
    face_penalty: np.ndarray = None   # (F,) seam penalty of each face (see seam_penalty)
    seam_estimate: float = 0.0   # ε̂ of eq. 8: what each future cut of it is expected to cost
                                 # (objectives.seam_estimate)
    _obb_frame: np.ndarray = None

    @property
    def fits(self):
        return self.theta == 1

    # Parts cut in a search worker come back pickled: the mesh as its arrays, without the
    # caches (trimesh's and ours), which the next process to need them rebuilds.
    _CACHES = ("_arrays", "_samples", "_triangle_terms")

    def __getstate__(self):
        state = {k: v for k, v in self.__dict__.items() if k not in self._CACHES}
        state["mesh"] = (np.asarray(self.mesh.vertices), np.asarray(self.mesh.faces))
        return state

    def __setstate__(self, state):
        vertices, faces = state["mesh"]
        self.__dict__.update(state, mesh=trimesh.Trimesh(vertices, faces, process=False))

    def lumps(self):
        """How many separate bodies the part is (lump_count), made when first asked."""
        if getattr(self, "_lumps", None) is None:
            self._lumps = lump_count(self.mesh.vertices, self.mesh.faces)
        return self._lumps

    def support(self, problem):
        """mm³ of support the part needs printed on a face of its box or on one of its cut
        faces, whichever pose needs least (core.printpose.frame_support, cut_face_support):
        among the poses that fit the printer when the part fits it (inf when none does), else
        among them all (what its pieces will need, roughly: cutting it further is not free of
        support). Made when first asked. The cut faces count: a piece of a scan has no other
        flat face, and its box, tilted to fit, lays it on an edge."""
        if getattr(self, "_support", None) is None:
            from . import printpose
            tri = printpose.Triangles(self.mesh.vertices, self.mesh.faces)
            printer = problem.printer if self.fits else None
            self._support = min(
                printpose.frame_support(tri, self.frame, self.extents, printer,
                                        problem.overhang_deg),
                printpose.cut_face_support(tri, [-side * np.asarray(normal, float)
                                                 for normal, _, side in self.cell],
                                           printer, problem.overhang_deg))
        return self._support

    def seam_penalty(self, problem):
        """(F,) seam penalty of each face: made with the part when it does not fit (it will be
        cut), else when first asked (a fitting part is normally never cut)."""
        if self.face_penalty is None:
            self.face_penalty = problem.face_penalty(self.mesh, self.cell)
        return self.face_penalty

    @property
    def obb_frame(self):
        """(3, 3) rows: axes of the part's minimum OBB (candidate normals), made when first
        asked: a part that fits in a known frame is never cut, and its box is ~50 ms on a scan."""
        if self._obb_frame is None:
            self._obb_frame = obb.minimum_obb_frame(self.mesh.vertices)
        return self._obb_frame

    def arrays(self):
        """The mesh's arrays as plain numpy, made once: trimesh re-hashes its tracked arrays on
        every access to a cached property, which costs more than the search's own work on
        large meshes."""
        cached = getattr(self, "_arrays", None)
        if cached is None:
            mesh = self.mesh
            try:
                hull = np.asarray(mesh.convex_hull.vertices).copy()
            except Exception:
                hull = np.asarray(mesh.vertices).copy()
            cached = self._arrays = MeshArrays(
                np.asarray(mesh.vertices).copy(), np.asarray(mesh.faces).copy(),
                np.asarray(mesh.edges_unique).copy(), np.asarray(mesh.faces_unique_edges).copy(),
                hull)
        return cached

    def surface_samples(self, count=4000):
        """(points (n, 3), normals (n, 3)): a fixed, even-ish sampling of the surface, made once."""
        cached = getattr(self, "_samples", None)
        if cached is None:
            points, face = trimesh.sample.sample_surface(self.mesh, count,
                                                         seed=np.random.default_rng(0))
            cached = self._samples = (points, self.mesh.face_normals[face])
        return cached

    @classmethod
    def from_mesh(cls, mesh, problem, known_frames=(), cell=(), seam_estimate=0.0):
        """Measure a mesh: any frames already known to bound it well (the parent's box, the frame
        the search scored the cut with) and, unless one of them fits the printer (Θ = 1 is the
        least), its minimum OBB, keeping whichever gives the smallest Θ, ties broken by box
        volume (paper §3.2.1)."""
        points = mesh.vertices
        best = None

        def consider(frame):
            nonlocal best
            extents, _ = obb.extents_in_frame(points, frame)
            t, perm = obb.theta(extents, problem.printer)
            key = (int(t), float(np.prod(extents)))
            if best is None or key < best[0]:
                best = (key, np.asarray(frame, float), int(perm), extents)

        for frame in known_frames:
            consider(frame)
        obb_frame = None
        if best is None or best[0][0] > 1:
            obb_frame = obb.minimum_obb_frame(points)
            consider(obb_frame)
        (t, _), frame, perm, extents = best
        return cls(mesh, float(mesh.volume), t, frame, perm, extents, tuple(cell),
                   problem.face_penalty(mesh, cell) if t > 1 else None, seam_estimate, obb_frame)


# A body whose surface is less than this fraction of the part's is round-off, not a lump to print.
LUMP_MIN_AREA_FRACTION = 1e-6


def lump_count(vertices, faces):
    """How many separate bodies a closed mesh is: groups of triangles joined through shared
    corners, each with more than LUMP_MIN_AREA_FRACTION of the surface. A cut through a chair's
    legs leaves the part below it four lumps: four objects to print, not one."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    if not len(faces):
        return 0
    n = len(vertices)
    graph = coo_matrix((np.ones(2 * len(faces)), (np.repeat(faces[:, 0], 2),
                                                  faces[:, 1:].ravel())), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    corners = np.asarray(vertices, float)[faces]
    areas = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                    corners[:, 2] - corners[:, 0]), axis=1)
    per_body = np.bincount(label[faces[:, 0]], weights=areas)
    return int(np.count_nonzero(per_body > LUMP_MIN_AREA_FRACTION * areas.sum()))


def prepare_mesh(vertices, faces):
    """A trimesh for the search from raw arrays: merged, outward-oriented, closed.

    Raises ValueError with a user-facing reason when the mesh cannot bound a volume."""
    vertices = np.asarray(vertices, float)
    if vertices.size == 0 or len(faces) == 0:
        raise ValueError("the model has no triangles")
    if not np.isfinite(vertices).all():
        raise ValueError("the model has NaN or infinite coordinates")
    # Merge vertices but keep degenerate (zero-area) triangles: dropping one opens the mesh.
    mesh = trimesh.Trimesh(vertices, faces, process=True, validate=False)
    if not mesh.is_watertight:
        raise ValueError("the mesh is not closed (it has holes or non-manifold edges); repair it "
                         "first, e.g. in FreeCAD's Mesh workbench (Analyze and repair)")
    if mesh.volume < 0:
        mesh.invert()
    if mesh.volume <= 0:
        raise ValueError("the model encloses no volume")
    return mesh


def cut_mesh(mesh, normal, offset):
    """Split a closed mesh by the plane n·x = offset into its closed (capped) below and above
    halves; either may be None when the plane misses the material."""
    normal = np.asarray(normal, float)
    origin = normal * offset
    halves = []
    for direction in (-normal, normal):
        half = mesh.slice_plane(origin, direction, cap=True)
        halves.append(half if half is not None and len(half.faces) else None)
    return halves
