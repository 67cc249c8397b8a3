"""Candidate cut directions (paper §3.1): a subdivided octahedron, one of each antipodal pair."""

from functools import lru_cache

import numpy as np


def _canonical(direction):
    """Flip a unit vector so its first clearly non-zero coordinate is positive."""
    for c in direction:
        if abs(c) > 1e-9:
            return direction if c > 0 else -direction
    return direction


@lru_cache(maxsize=4)
def uniform_normals(subdivisions=3):
    """Vertices of a regular octahedron subdivided ``subdivisions`` times, projected onto the unit
    sphere, keeping one of each pair of opposite directions.

    Returns an (N, 3) float array; N = 2 * 4**subdivisions + 1 (129 for the paper's 3)."""
    vertices = [np.array(v, float) for v in
                ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))]
    faces = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
    for _ in range(subdivisions):
        midpoint_of = {}

        def midpoint(i, j):
            key = (min(i, j), max(i, j))
            if key not in midpoint_of:
                m = vertices[i] + vertices[j]
                vertices.append(m / np.linalg.norm(m))
                midpoint_of[key] = len(vertices) - 1
            return midpoint_of[key]

        refined = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            refined += [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]
        faces = refined
    unique = {}
    for v in vertices:
        c = _canonical(v)
        unique.setdefault(tuple(np.round(c, 9)), c)
    normals = np.array(list(unique.values()))
    normals.setflags(write=False)
    return normals


def hemisphere_directions(count):
    """``count`` unit normals (count, 3) spread evenly over the upper hemisphere (golden spiral):
    one per antipodal pair, since n and −n give the same plane. Deterministic."""
    i = np.arange(count)
    z = (i + 0.5) / count                       # uniform in z is uniform in area
    r = np.sqrt(1.0 - z * z)
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def candidate_normals(count=129):
    """The search's uniform directions: the paper's subdivided octahedron when ``count`` is one
    of its sizes (9, 33, 129, 513), else a golden spiral of that many."""
    for subdivisions in range(5):
        if count == 2 * 4 ** subdivisions + 1:
            return uniform_normals(subdivisions)
    return hemisphere_directions(count)
