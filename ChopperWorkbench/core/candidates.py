"""All cuts of one part along one normal, measured together (paper §3.1: objectives are evaluated
for every offset of a normal at once).

For each offset d the part splits into ``below`` (n·x <= d) and ``above``. Without building the
halves we get, exactly:
- their volumes, by the divergence theorem about a point on the plane, where the cap contributes
  nothing: whole triangles through prefix sums, straddling ones clipped;
- their extents in a few frames, from prefix extrema of the vertices sorted along n plus the points
  where edges cross the plane (together they are exactly the halves' vertices)."""

from dataclasses import dataclass

import numpy as np

from . import obb


@dataclass
class CandidateBatch:
    normal: np.ndarray          # (3,)
    offsets: np.ndarray         # (m,) mm
    volume: np.ndarray          # (2, m) below, above, mm³
    theta: np.ndarray           # (2, m) Θ of below, above
    frame: np.ndarray           # (2, m) index into frames of the box reaching theta
    frames: np.ndarray          # (f, 3, 3) frames the halves were measured in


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


def _crossings(lo, hi, offsets):
    """Pairs (element, offset index) with lo[element] < offsets[j] < hi[element]; offsets sorted."""
    first = np.searchsorted(offsets, lo, side="right")
    last = np.searchsorted(offsets, hi, side="left")
    count = np.maximum(last - first, 0)
    element = np.repeat(np.arange(len(lo)), count)
    # offset index = first[element] + position within that element's run
    run_start = np.repeat(np.cumsum(count) - count, count)
    j = np.repeat(first, count) + (np.arange(count.sum()) - run_start)
    return element, j


def _det(a, b, c):
    return np.einsum("ij,ij->i", a, np.cross(b, c))


def _below_volumes(vertices, faces, normal, heights, offsets):
    """Volume (m,) of the part under each plane n·x = offsets[j]."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    face_h = heights[faces]                                    # (F, 3)
    top, bottom = face_h.max(axis=1), face_h.min(axis=1)
    # Whole triangles: det(a-o, b-o, c-o) = det(a, b, c) - o·((b-a)×(c-a)), o = d n.
    det0 = _det(a, b, c)
    n_dot_area = np.cross(b - a, c - a) @ normal
    order = np.argsort(top)
    cum_det = np.concatenate([[0.0], np.cumsum(det0[order])])
    cum_area = np.concatenate([[0.0], np.cumsum(n_dot_area[order])])
    whole = np.searchsorted(top[order], offsets, side="right")   # triangles with top <= d
    six_volume = cum_det[whole] - offsets * cum_area[whole]

    face, j = _crossings(bottom, top, offsets)
    if len(face):
        d = offsets[j]
        s = face_h[face] - d[:, None]                          # signed heights of the 3 corners
        under = s < 0
        lone_under = under.sum(axis=1) == 1
        # The corner on its own side of the plane comes first; rolling keeps the orientation.
        odd = np.where(lone_under, np.argmax(under, axis=1), np.argmin(under, axis=1))
        idx = (odd[:, None] + np.arange(3)) % 3
        corners = vertices[np.take_along_axis(faces[face], idx, axis=1)]   # (k, 3, 3)
        sc = np.take_along_axis(s, idx, axis=1)
        o = d[:, None] * normal
        A, B, C = (corners[:, i] - o for i in range(3))
        p_ab = A + (sc[:, 0] / (sc[:, 0] - sc[:, 1]))[:, None] * (B - A)
        p_ac = A + (sc[:, 0] / (sc[:, 0] - sc[:, 2]))[:, None] * (C - A)
        clipped = np.where(lone_under, _det(A, p_ab, p_ac),
                           _det(p_ab, B, C) + _det(p_ab, C, p_ac))
        six_volume += np.bincount(j, clipped, minlength=len(offsets))
    return six_volume / 6.0


def _half_extents(vertices, edges, heights, offsets, frames):
    """Extents (2, m, f, 3) of the below and above halves in each frame."""
    projected = np.einsum("vk,fak->vfa", vertices, frames)     # (V, f, 3)
    order = np.argsort(heights, kind="stable")
    sorted_h, sorted_p = heights[order], projected[order]
    lo_run = np.minimum.accumulate(sorted_p, axis=0)
    hi_run = np.maximum.accumulate(sorted_p, axis=0)
    lo_tail = np.minimum.accumulate(sorted_p[::-1], axis=0)[::-1]
    hi_tail = np.maximum.accumulate(sorted_p[::-1], axis=0)[::-1]
    k = np.searchsorted(sorted_h, offsets, side="right")      # vertices with h <= d
    below_lo, below_hi = lo_run[np.maximum(k - 1, 0)], hi_run[np.maximum(k - 1, 0)]
    n_vertices = len(sorted_h)
    above_lo = lo_tail[np.minimum(k, n_vertices - 1)]
    above_hi = hi_tail[np.minimum(k, n_vertices - 1)]
    # A half with no vertex of its own still holds the cross-section: start it empty.
    below_lo[k == 0], below_hi[k == 0] = np.inf, -np.inf
    above_lo[k == n_vertices], above_hi[k == n_vertices] = np.inf, -np.inf

    ha, hb = heights[edges[:, 0]], heights[edges[:, 1]]
    edge, j = _crossings(np.minimum(ha, hb), np.maximum(ha, hb), offsets)
    if len(edge):
        e0, e1 = edges[edge, 0], edges[edge, 1]
        t = (offsets[j] - heights[e0]) / (heights[e1] - heights[e0])
        section = projected[e0] + t[:, None, None] * (projected[e1] - projected[e0])
        section_lo = np.full(below_lo.shape, np.inf)
        section_hi = np.full(below_hi.shape, -np.inf)
        np.minimum.at(section_lo, j, section)
        np.maximum.at(section_hi, j, section)
        below_lo, above_lo = np.minimum(below_lo, section_lo), np.minimum(above_lo, section_lo)
        below_hi, above_hi = np.maximum(below_hi, section_hi), np.maximum(above_hi, section_hi)
    extents = np.stack([below_hi - below_lo, above_hi - above_lo])
    return np.where(np.isfinite(extents), extents, 0.0)


def evaluate_normal(part, normal, spacing, printer):
    """Measure every cut of ``part`` along ``normal`` at ``spacing``. Returns a CandidateBatch, or
    None when no plane along this normal passes through the part."""
    mesh = part.mesh
    vertices, faces = mesh.vertices, mesh.faces
    normal = np.asarray(normal, float)
    heights = vertices @ normal
    offsets = offsets_along(heights, spacing)
    if len(offsets) == 0:
        return None
    below = _below_volumes(vertices, faces, normal, heights, offsets)
    volume = np.stack([below, part.volume - below])
    # Two frames: the parent's box (a child often keeps it) and one aligned with the cut.
    frames = np.stack([part.frame, obb.frame_with_axis(normal, _hull_points(mesh))])
    extents = _half_extents(vertices, mesh.edges_unique, heights, offsets, frames)
    thetas, _ = obb.theta(extents, printer)                    # (2, m, f)
    best_frame = thetas.argmin(axis=-1)
    theta = np.take_along_axis(thetas, best_frame[..., None], -1)[..., 0]
    return CandidateBatch(normal, offsets, volume, theta, best_frame, frames)


def _hull_points(mesh):
    try:
        return mesh.convex_hull.vertices
    except Exception:
        return mesh.vertices
