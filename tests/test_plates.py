"""Packing printed pieces onto printer beds and writing the plates: no FreeCAD here."""

import itertools
import math
import os

import numpy as np
import pytest
import trimesh

from ChopperWorkbench.cad.writers import write_plates
from ChopperWorkbench.core import meshcut
from ChopperWorkbench.core.plates import PlateError, Spot, pack, transform

TOL = 1e-9


def rectangles(plate, footprints):
    """(x0, y0, x1, y1) of each Spot's footprint on the bed, with its turned sizes."""
    out = []
    for spot in plate:
        w, d = footprints[spot.index]
        if spot.turned:
            w, d = d, w
        out.append((spot.x, spot.y, spot.x + w, spot.y + d))
    return out


def gap(a, b):
    """Distance between two axis-aligned rectangles (0 when they touch or overlap)."""
    dx = max(a[0] - b[2], b[0] - a[2], 0.0)
    dy = max(a[1] - b[3], b[1] - a[3], 0.0)
    return math.hypot(dx, dy)


def overlap(a, b):
    return min(a[2], b[2]) - max(a[0], b[0]) > TOL and min(a[3], b[3]) - max(a[1], b[1]) > TOL


def check_plates(plates, footprints, bed, spacing, margin):
    """Every footprint once; on a shared plate pieces are `spacing` apart and `margin` inside
    the bed; a piece alone is inside the bed and centred when it does not fit the margins."""
    indices = sorted(s.index for plate in plates for s in plate)
    assert indices == list(range(len(footprints)))
    for plate in plates:
        assert plate, "an empty plate"
        rects = rectangles(plate, footprints)
        for a, b in itertools.combinations(rects, 2):
            assert not overlap(a, b)
            assert gap(a, b) >= spacing - TOL
        for r in rects:
            assert r[0] >= -TOL and r[1] >= -TOL and r[2] <= bed[0] + TOL and r[3] <= bed[1] + TOL
        inside = [r[0] >= margin - TOL and r[1] >= margin - TOL and r[2] <= bed[0] - margin + TOL
                  and r[3] <= bed[1] - margin + TOL for r in rects]
        if not all(inside):
            assert len(plate) == 1
            x0, y0, x1, y1 = rects[0]
            assert x0 == pytest.approx(bed[0] - x1) and y0 == pytest.approx(bed[1] - y1)


def box_at_origin(extents):
    box = trimesh.creation.box(extents)
    return box.apply_translation(-box.bounds[0])


# ---------------------------------------------------------------------------------------------
# pack

def test_equal_squares_go_four_to_a_plate():
    footprints = [(90.0, 90.0)] * 12
    plates = pack(footprints, (200, 200), spacing=5, margin=5)
    assert [len(p) for p in plates] == [4, 4, 4]
    check_plates(plates, footprints, (200, 200), 5, 5)


@pytest.mark.parametrize("seed", range(5))
def test_mixed_sizes_pack_densely(seed):
    rng = np.random.default_rng(seed)
    footprints = [tuple(v) for v in rng.uniform(15, 110, (30, 2)).round(1)]
    bed, spacing, margin = (220.0, 220.0), 5.0, 5.0
    plates = pack(footprints, bed, spacing, margin)
    check_plates(plates, footprints, bed, spacing, margin)
    total = sum(w * d for w, d in footprints)
    usable = (bed[0] - 2 * margin) * (bed[1] - 2 * margin)
    assert math.ceil(total / (bed[0] * bed[1])) <= len(plates) <= math.ceil(total / usable) + 1


def test_pack_is_deterministic():
    rng = np.random.default_rng(7)
    footprints = [tuple(v) for v in rng.uniform(10, 90, (25, 2))]
    assert pack(footprints, (180, 150)) == pack(list(footprints), (180, 150))


def test_spacing_zero_lets_pieces_touch():
    footprints = [(50.0, 100.0)] * 4
    plates = pack(footprints, (100, 200), spacing=0, margin=0)
    assert len(plates) == 1
    check_plates(plates, footprints, (100, 200), 0, 0)


def test_piece_that_fits_only_without_margin_goes_alone_and_centred():
    footprints = [(40.0, 40.0), (200.0, 120.0), (30.0, 60.0)]
    bed = (200.0, 200.0)
    plates = pack(footprints, bed, spacing=5, margin=5)
    check_plates(plates, footprints, bed, 5, 5)
    alone = next(p for p in plates if any(s.index == 1 for s in p))
    assert len(alone) == 1
    (x0, y0, x1, y1), = rectangles(alone, footprints)
    assert (x0, x1) == pytest.approx((0.0, 200.0))
    assert y0 == pytest.approx(40.0) and y1 == pytest.approx(160.0)
    # The small pieces share a plate rather than each taking one.
    assert len(plates) == 2


def test_footprint_larger_than_bed_both_ways_raises():
    with pytest.raises(PlateError, match=r"footprint 1 is 250 × 210 mm.*200 × 200"):
        pack([(10, 10), (250, 210)], (200, 200))
    with pytest.raises(PlateError, match="footprint 0"):
        pack([(300, 100)], (200, 250))     # turned it is 100 × 300: too deep
    with pytest.raises(PlateError, match="positive"):
        pack([(0, 10)], (200, 200))


def test_piece_that_fits_only_turned_is_turned_and_lands_on_the_bed():
    footprint, bed = (60.0, 250.0), (260.0, 150.0)
    # Turned, two fit side by side within the margins (60 + 5 + 60 <= 140): one shared plate.
    plates = pack([footprint, footprint], bed, spacing=5, margin=5)
    assert len(plates) == 1 and all(s.turned for s in plates[0])
    check_plates(plates, [footprint] * 2, bed, 5, 5)
    box = box_at_origin((*footprint, 30.0))
    for spot in plates[0]:
        placed = box.copy().apply_transform(transform(spot, footprint))
        low, high = placed.bounds
        assert np.all(low >= [5 - TOL, 5 - TOL, -TOL])
        assert high[0] <= bed[0] - 5 + TOL and high[1] <= bed[1] - 5 + TOL
        assert high - low == pytest.approx([250.0, 60.0, 30.0])
        assert (low[0], low[1]) == pytest.approx((spot.x, spot.y))


def test_transform_turns_then_moves():
    spot = Spot(0, 10.0, 20.0, True)
    matrix = transform(spot, (30.0, 40.0))
    corners = np.array([[0, 0, 0, 1], [30, 40, 5, 1]], float) @ matrix.T
    assert corners[:, :3].min(axis=0) == pytest.approx([10, 20, 0])
    assert corners[:, :3].max(axis=0) == pytest.approx([50, 50, 5])
    assert np.linalg.det(matrix[:3, :3]) == pytest.approx(1.0)    # a turn, not a mirror
    assert transform(Spot(0, 3.0, 4.0, False), (1, 1)) == pytest.approx(
        trimesh.transformations.translation_matrix((3, 4, 0)))


# ---------------------------------------------------------------------------------------------
# write_plates (cad.writers: core.plates.arrange's plates written)

def test_write_plates(tmp_path):
    extents = [(90, 90, 20), (90, 60, 35), (120, 40, 10), (50, 50, 50), (70, 30, 15),
               (95, 80, 5)]
    meshes = [box_at_origin(e) for e in extents]
    names = ["base", "lid", "arm", "cube", "clip", "tray"]
    bed = (200.0, 200.0)
    report = write_plates(tmp_path / "out", meshes, bed, names=names)
    assert [r["plate"] for r in report] == list(range(1, len(report) + 1))
    assert sorted(n for r in report for n in r["pieces"]) == sorted(names)
    for r in report:
        path3, pathstl = tmp_path / "out" / r["3mf"], tmp_path / "out" / r["stl"]
        assert r["3mf"] == f"plate_{r['plate']}.3mf" and r["stl"] == f"plate_{r['plate']}.stl"
        assert path3.is_file() and pathstl.is_file()
        objects = meshcut.read_3mf(str(path3))
        assert list(objects) == r["pieces"]
        boxes = []
        for name, matrix in zip(r["pieces"], r["transforms"]):
            mesh, source = objects[name], meshes[names.index(name)]
            low, high = mesh.bounds
            assert np.all(low >= [-TOL, -TOL, -TOL]) and np.all(high[:2] <= np.array(bed) + TOL)
            expected = trimesh.transform_points(source.vertices, np.array(matrix))
            np.testing.assert_allclose(mesh.vertices, expected, rtol=0, atol=1e-9)
            np.testing.assert_array_equal(mesh.faces, source.faces)
            boxes.append((low[0], low[1], high[0], high[1]))
        for a, b in itertools.combinations(boxes, 2):
            assert not overlap(a, b)
        stl = trimesh.load(str(pathstl), file_type="stl")
        volumes = sum(meshes[names.index(n)].volume for n in r["pieces"])
        assert stl.volume == pytest.approx(volumes, rel=1e-9)
        area = sum(e[0] * e[1] for n, e in zip(names, extents) if n in r["pieces"])
        assert r["bed_area_used_mm2"] == pytest.approx(area)
        assert r["bed_fraction"] == pytest.approx(area / (bed[0] * bed[1]))
    assert len(report) == len(pack([e[:2] for e in extents], bed))


def test_write_plates_default_and_repeated_names(tmp_path):
    meshes = [box_at_origin((20, 20, 20)) for _ in range(3)]
    report = write_plates(str(tmp_path), meshes, (100, 100))
    assert sorted(report[0]["pieces"]) == ["piece 1", "piece 2", "piece 3"]
    report = write_plates(str(tmp_path), meshes, (100, 100), names=["a", "a", "b"])
    pieces = [n for r in report for n in r["pieces"]]
    assert len(set(pieces)) == 3 and "a" in pieces and "b" in pieces
    assert set(meshcut.read_3mf(os.path.join(tmp_path, "plate_1.3mf"))) == set(report[0]["pieces"])


def test_write_plates_refuses_a_mesh_off_the_origin(tmp_path):
    mesh = trimesh.creation.box((10, 10, 10))          # centred on the origin
    with pytest.raises(PlateError, match="mesh 0 .*min corner"):
        write_plates(str(tmp_path), [mesh], (100, 100))


def test_trimesh_reads_the_plate_3mf(tmp_path):
    import lxml  # noqa: F401  (trimesh's 3MF reader needs it: a test dependency)
    meshes = [box_at_origin((30, 20, 10)), box_at_origin((25, 25, 25))]
    report = write_plates(str(tmp_path), meshes, (100, 100), names=["one", "two"])
    scene = trimesh.load(os.path.join(tmp_path, report[0]["3mf"]))
    assert len(scene.geometry) == 2
    assert np.all(scene.bounds[0] >= -TOL) and np.all(scene.bounds[1][:2] <= 100 + TOL)
