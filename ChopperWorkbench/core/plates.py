"""Printer beds ("plates") for the printed pieces: pack their footprints onto as few beds as
possible, each bed's pieces moved to their places (cad.writers writes a 3MF and an STL per bed).

Each piece comes in its print pose with its bounding box min corner at the origin, so its
footprint is [0, w] × [0, d]. The packing is MaxRects (best short side fit) with 90° turns about
z, largest area first, first fit across the open plates. No FreeCAD here, and no files: numpy."""

from dataclasses import dataclass

import numpy as np

# Round-off allowance (mm) when a rectangle is compared with a free space or the bed: a piece
# exactly as wide as the gap must still fit.
_EPS = 1e-9
# How far (mm) a mesh's box min corner may sit from the origin and still count as at it.
_ORIGIN_TOLERANCE = 1e-6


class PlateError(ValueError):
    """Pieces cannot be put on the bed as asked; the message says what is wrong and what to do."""


@dataclass(frozen=True)
class Spot:
    index: int          # index of the footprint in the input list
    x: float            # where the footprint's min corner goes on the bed (mm)
    y: float
    turned: bool        # True: turned 90° about z (footprint d × w) before placing


def _sizes(footprint, turned):
    w, d = footprint
    return (d, w) if turned else (w, d)


class _Bin:
    """One bed's free space as MaxRects keeps it: maximal free rectangles (x, y, w, h), which
    may overlap one another, so every gap a rectangle could use is one of them."""

    def __init__(self, width, height):
        self.free = [(0.0, 0.0, width, height)] if width > 0 and height > 0 else []

    def best(self, w, h):
        """(score, x, y, turned) of the best short side fit of a w × h rectangle, or None."""
        found = None
        for fx, fy, fw, fh in self.free:
            for turned, (rw, rh) in ((False, (w, h)), (True, (h, w))):
                if rw <= fw + _EPS and rh <= fh + _EPS:
                    left = (fw - rw, fh - rh)
                    score = (min(left), max(left))
                    if found is None or score < found[0]:
                        found = (score, fx, fy, turned)
        return found

    def place(self, x, y, w, h):
        pieces = []
        for fx, fy, fw, fh in self.free:
            if x >= fx + fw or x + w <= fx or y >= fy + fh or y + h <= fy:
                pieces.append((fx, fy, fw, fh))
                continue
            # The parts of the free rectangle beside each side of the placed one; they overlap
            # at the corners on purpose (that is what keeps every maximal gap).
            if x > fx:
                pieces.append((fx, fy, x - fx, fh))
            if x + w < fx + fw:
                pieces.append((x + w, fy, fx + fw - x - w, fh))
            if y > fy:
                pieces.append((fx, fy, fw, y - fy))
            if y + h < fy + fh:
                pieces.append((fx, y + h, fw, fy + fh - y - h))
        self.free = [r for i, r in enumerate(pieces)
                     if not any(_contains(o, r) and (not _contains(r, o) or j < i)
                                for j, o in enumerate(pieces) if j != i)]


def _contains(outer, inner):
    ox, oy, ow, oh = outer
    ix, iy, iw, ih = inner
    return ox <= ix and oy <= iy and ix + iw <= ox + ow and iy + ih <= oy + oh


def _check(footprints, bed, spacing, margin):
    bed = tuple(float(v) for v in bed)
    if len(bed) != 2 or not all(np.isfinite(v) and v > 0 for v in bed):
        raise PlateError(f"bed {bed} must be two positive sizes (X, Y) in mm")
    if not (np.isfinite(spacing) and spacing >= 0 and np.isfinite(margin) and margin >= 0):
        raise PlateError(f"spacing {spacing} and margin {margin} mm must be finite and >= 0")
    sizes = []
    for i, footprint in enumerate(footprints):
        w, d = (float(v) for v in footprint)
        if not (np.isfinite(w) and np.isfinite(d) and w > 0 and d > 0):
            raise PlateError(f"footprint {i} is {w} × {d} mm; give positive sizes (w, d) in mm")
        sizes.append((w, d))
    return sizes, bed


def pack(footprints, bed, spacing=5.0, margin=5.0):
    """Plates for the footprints: a list, per plate, of Spot, every footprint exactly once.

    footprints: sequence of (w, d) mm; bed: (X, Y) mm. Pieces keep `spacing` mm between each
    other and `margin` mm from the bed's edge; a piece that fits the bed but not the bed minus
    the margins goes alone on a plate, centred. A footprint larger than the bed both ways raises
    PlateError. Deterministic: ties go to the lower index, the unturned pose, the first plate."""
    sizes, (bx, by) = _check(footprints, bed, spacing, margin)
    # Inflating every piece by the spacing, in a bin grown by one spacing, keeps neighbours
    # exactly `spacing` apart and the outer edges exactly `margin` from the bed's edge.
    width, height = bx - 2 * margin + spacing, by - 2 * margin + spacing
    order = sorted(range(len(sizes)),
                   key=lambda i: (-sizes[i][0] * sizes[i][1], -max(sizes[i]), i))
    plates = []                       # [(bin, [Spot])]; bin is None for a piece alone
    for i in order:
        w, d = sizes[i]
        inflated = (w + spacing, d + spacing)
        candidates = [p for p in plates if p[0] is not None] + [(_Bin(width, height), [])]
        for packer, spots in candidates:
            found = packer.best(*inflated)
            if found:
                break
        if found:
            if not spots:
                plates.append((packer, spots))
            _, x, y, turned = found
            rw, rh = _sizes((w, d), turned)
            packer.place(x, y, rw + spacing, rh + spacing)
            spots.append(Spot(i, margin + x, margin + y, turned))
            continue
        # Too big for the bed minus margins: alone, in the pose that leaves the widest margin.
        poses = [t for t in (False, True)
                 if _sizes((w, d), t)[0] <= bx + _EPS and _sizes((w, d), t)[1] <= by + _EPS]
        if not poses:
            raise PlateError(f"footprint {i} is {w:g} × {d:g} mm, larger than the bed "
                             f"{bx:g} × {by:g} mm both ways; cut the piece to fit the printer")
        turned = max(poses, key=lambda t: (min(bx - _sizes((w, d), t)[0],
                                               by - _sizes((w, d), t)[1]), not t))
        rw, rh = _sizes((w, d), turned)
        plates.append((None, [Spot(i, max(bx - rw, 0.0) / 2, max(by - rh, 0.0) / 2, turned)]))
    return [spots for _, spots in plates]


def transform(spot, footprint):
    """(4, 4) matrix from the piece's print pose (min corner at the origin) to its place on the
    bed: turned 90° about z when spot.turned (min corner kept at the origin), then moved to
    (spot.x, spot.y, 0)."""
    matrix = np.eye(4)
    if spot.turned:
        # (x, y) -> (-y, x) puts the footprint on [-d, 0] × [0, w]; +d brings it back to 0.
        matrix[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]
        matrix[0, 3] = float(footprint[1])
    matrix[0, 3] += spot.x
    matrix[1, 3] += spot.y
    return matrix


def _unique(names):
    seen, out = set(), []
    for name in names:
        candidate, n = name, 2
        while candidate in seen:
            candidate, n = f"{name} ({n})", n + 1
        seen.add(candidate)
        out.append(candidate)
    return out


def arrange(meshes, bed, spacing=5.0, margin=5.0, names=None):
    """Pack the meshes (each in its print pose, box min corner at the origin) onto plates.

    Returns, per plate N from 1, (its entry {"plate", "3mf", "stl" (the file names
    plate_N.3mf and plate_N.stl), "pieces" (names), "transforms" (4 × 4 lists, print pose to
    bed), "bed_area_used_mm2" (sum of footprint areas), "bed_fraction"}, {name: the piece's
    mesh moved to its place on the bed})."""
    if names is None:
        names = [f"piece {i + 1}" for i in range(len(meshes))]
    if len(names) != len(meshes):
        raise PlateError(f"{len(names)} names for {len(meshes)} meshes; give one name per mesh")
    names = _unique([str(n) for n in names])
    footprints = []
    for i, mesh in enumerate(meshes):
        low, high = np.asarray(mesh.bounds, float)
        if np.abs(low).max() > _ORIGIN_TOLERANCE:
            raise PlateError(f"mesh {i} ({names[i]}) has its box min corner at {low.tolist()}, "
                             "not the origin; move it there first (apply_translation(-bounds[0]))")
        footprints.append((high[0], high[1]))
    plates = pack(footprints, bed, spacing, margin)
    arranged = []
    for number, spots in enumerate(plates, start=1):
        placed, matrices = {}, []
        for spot in spots:
            matrix = transform(spot, footprints[spot.index])
            placed[names[spot.index]] = meshes[spot.index].copy().apply_transform(matrix)
            matrices.append(matrix.tolist())
        area = float(sum(footprints[s.index][0] * footprints[s.index][1] for s in spots))
        entry = {"plate": number, "3mf": f"plate_{number}.3mf", "stl": f"plate_{number}.stl",
                 "pieces": list(placed), "transforms": matrices, "bed_area_used_mm2": area,
                 "bed_fraction": area / (float(bed[0]) * float(bed[1]))}
        arranged.append((entry, placed))
    return arranged
