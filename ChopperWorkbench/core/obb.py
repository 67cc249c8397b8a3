"""Oriented bounding boxes and Θ, the paper's upper bound on how many printer volumes a part needs."""

from itertools import permutations

import numpy as np
import trimesh

# The six ways to assign the printer's axes to a box's axes: a part may be turned any way on the bed.
AXIS_PERMUTATIONS = np.array(list(permutations(range(3))))

# A box this much (relative) over a printer side still counts as fitting: it absorbs round-off only.
_FIT_TOLERANCE = 1e-9


def theta(extents, printer):
    """Θ for boxes of the given extents: the fewest printer volumes (over the six axis assignments)
    that tile the box in a regular grid.

    extents: (..., 3) mm; printer: (3,) mm. Returns (theta (...) int, permutation index (...) int),
    where AXIS_PERMUTATIONS[index][i] is the printer axis laid along box axis i."""
    extents = np.asarray(extents, float)
    printer = np.asarray(printer, float)
    sides = printer[AXIS_PERMUTATIONS]                       # (6, 3)
    ratio = extents[..., None, :] / sides                    # (..., 6, 3)
    tiles = np.maximum(np.ceil(ratio - _FIT_TOLERANCE), 1.0).prod(axis=-1)
    best = tiles.argmin(axis=-1)
    return np.take_along_axis(tiles, best[..., None], -1)[..., 0].astype(np.int64), best


def extents_in_frame(points, frame):
    """Extents (3,) and minimum corner (3,) of points (n, 3) in the frame whose rows are its axes."""
    projected = np.asarray(points, float) @ np.asarray(frame, float).T
    low = projected.min(axis=0)
    return projected.max(axis=0) - low, low


def minimum_obb_frame(points):
    """Axes (3, 3), rows, of an approximately minimum-volume box around the points (trimesh's
    hull-face search); the extents along them are given by ``extents_in_frame``."""
    points = np.asarray(points, float)
    try:
        hull = trimesh.convex.convex_hull(points)
        transform, _ = trimesh.bounds.oriented_bounds(hull)
    except Exception:  # degenerate (flat or tiny) point sets: fall back to the world axes
        return np.eye(3)
    return np.asarray(transform[:3, :3], float)


def frame_with_axis(normal, points):
    """A frame whose first axis is ``normal`` and whose other two bound the points' projection onto
    the plane normal to it by a minimum-area rectangle."""
    n = np.asarray(normal, float)
    helper = np.eye(3)[np.argmin(np.abs(n))]
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    flat = np.asarray(points, float) @ np.stack([u, v]).T
    try:
        transform, _ = trimesh.bounds.oriented_bounds_2D(flat)
        c, s = transform[0, 0], transform[0, 1]
    except Exception:
        c, s = 1.0, 0.0
    a = c * u + s * v
    b = np.cross(n, a)
    return np.stack([n, a, b])


def print_rotation(frame, permutation_index):
    """The proper rotation (3, 3) taking world coordinates to print coordinates, where the box of
    ``frame`` lies along the printer's axes as chosen by the permutation."""
    rotation = np.zeros((3, 3))
    for box_axis, printer_axis in enumerate(AXIS_PERMUTATIONS[permutation_index]):
        rotation[printer_axis] = frame[box_axis]
    if np.linalg.det(rotation) < 0:  # keep it a rotation, not a mirror: flipping one axis is free
        rotation[2] = -rotation[2]
    return rotation


def print_pose(vertices, printer, known_frames=(), measure=None):
    """How a piece goes on the printer's bed: tries the known frames (the search's), then the
    minimum box of the vertices (n, 3); ``measure(rotation)`` gives the real object's extents
    there (default: the vertices' own). Returns (rotation (3, 3), extents (3,), fits) for the
    first frame that fits, else for the one needing the fewest printer volumes."""
    printer = np.asarray(printer, float)
    vertices = np.asarray(vertices, float)
    best = None
    for frame in (*known_frames, minimum_obb_frame(vertices)):
        frame = np.asarray(frame, float)
        extents, _ = extents_in_frame(vertices, frame)
        _, permutation = theta(extents, printer)
        rotation = print_rotation(frame, int(permutation))
        if measure is None:
            turned = vertices @ rotation.T
            real = turned.max(axis=0) - turned.min(axis=0)
        else:
            real = np.asarray(measure(rotation), float)
        fits = bool(np.all(real <= printer + 1e-6))
        key = (not fits, float(np.prod(np.maximum(real / printer, 1.0))))
        if best is None or key < best[0]:
            best = (key, rotation, real, fits)
        if fits:
            break
    return best[1], best[2], best[3]
