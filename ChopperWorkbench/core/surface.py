"""Two primitives of a triangle surface that the mesh cutter (core.meshcut) and the resolver of
self-crossing surfaces (core.crossings) share: its edge table and winding numbers."""

import numpy as np


def edge_uses(faces):
    """(unique sorted edges (e, 2), faces using each (e,)) and each face edge's row (3F,)."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    span = np.int64(edges.max()) + 1
    # one integer per edge: a 1-D unique is much faster than one over rows
    key, inverse, counts = np.unique(edges[:, 0] * span + edges[:, 1], return_inverse=True,
                                     return_counts=True)
    return np.column_stack([key // span, key % span]), counts, inverse.ravel()


def winding_number(points, triangles):
    """(n,) generalized winding numbers of ``points`` (n, 3) w.r.t. closed ``triangles``
    (F, 3, 3): 1 inside an outward surface, 0 outside (van Oosterom & Strackee solid angles)."""
    result = np.empty(len(points))
    for i, p in enumerate(points):
        a, b, c = (triangles[:, k] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        div = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc
               + np.einsum("ij,ij->i", b, c) * la + np.einsum("ij,ij->i", c, a) * lb)
        result[i] = np.arctan2(det, div).sum() / (2 * np.pi)
    return result
