"""Debossed piece labels (cad.labels) with the real FreeCAD and manifold3d: frames, cut-face
regions, glyph outlines, placement clear of connectors and edges, and the cut itself."""

import os

import numpy as np
import pytest
from shapely.geometry import Point, box

MIN_WALL = 1.2
X_FACE = ((1.0, 0.0, 0.0), 100.0)       # the face x = 100 of the 100 × 60 × 40 box, outward +x


@pytest.fixture
def labels(App):
    from ChopperWorkbench.cad import labels
    if labels.font_path() is None:
        pytest.skip("no DejaVu font on this machine")
    return labels


def block():
    import Part
    return Part.makeBox(100, 60, 40)


def block_mesh():
    import trimesh
    mesh = trimesh.creation.box(extents=(100, 60, 40))
    mesh.apply_translation((50, 30, 20))
    return mesh


def removed(before, after):
    return before.cut(after)


def test_plane_frame_is_right_handed_on_the_plane(labels):
    for normal in [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1),
                   (1, 1, 0), (1, 2, 3), (-0.3, 0.2, -0.9)]:
        origin, u, v, n = labels.plane_frame(normal, 7.5)
        assert np.allclose(n, np.asarray(normal) / np.linalg.norm(normal))
        assert np.allclose(np.cross(u, v), n)
        assert np.allclose([u @ u, v @ v, u @ n, v @ n, u @ v], [1, 1, 0, 0, 0])
        assert n @ origin == pytest.approx(7.5)
    _, u, v, _ = labels.plane_frame((1, 0, 0), 0)       # a side face: upright, +y to the right
    assert np.allclose(v, (0, 0, 1)) and np.allclose(u, (0, 1, 0))


def test_cut_face_region_of_a_box_face_with_and_without_a_hole(labels):
    import FreeCAD as App
    import Part
    region = labels.cut_face_region(block(), *X_FACE)
    assert region.area == pytest.approx(2400, abs=1e-6)
    assert region.equals(box(0, 0, 60, 40))             # (u, v) = (y, z) on this face
    assert labels.cut_face_region(block(), (-1, 0, 0), 0).area == pytest.approx(2400, abs=1e-6)
    assert labels.cut_face_region(block(), (1, 0, 0), 50).is_empty      # inside, on no face
    assert labels.cut_face_region(block(), (-1, 0, 0), -100).is_empty   # the face, but inward

    holed = block().cut(Part.makeCylinder(5, 100, App.Vector(0, 30, 20), App.Vector(1, 0, 0)))
    region = labels.cut_face_region(holed, *X_FACE)
    assert len(region.interiors) == 1
    assert not region.contains(Point(30, 20))
    assert region.area == pytest.approx(2400 - np.pi * 25, rel=1e-3)


def test_mesh_cut_face_region_agrees_with_the_brep_one(labels):
    brep = labels.cut_face_region(block(), *X_FACE)
    mesh = labels.mesh_cut_face_region(block_mesh(), *X_FACE)
    assert mesh.area == pytest.approx(2400, abs=1e-6)
    assert brep.symmetric_difference(mesh).area < 1e-6
    assert labels.mesh_cut_face_region(block_mesh(), (1, 0, 0), 50).is_empty


def test_text_outline_is_scaled_centred_and_keeps_the_holes(labels):
    outline = labels.text_outline("12", 8)
    x0, y0, x1, y1 = outline.bounds
    assert y1 - y0 == pytest.approx(8, abs=1e-9)
    assert (x0 + x1, y0 + y1) == pytest.approx((0, 0), abs=1e-9)
    assert outline.area > 0 and outline.is_valid
    eighty = labels.text_outline("80", 8)
    assert sum(len(p.interiors) for p in eighty.geoms) >= 3
    arrow = labels.text_outline("7→3", 8)            # DejaVu draws U+2192: three glyphs
    assert len(arrow.geoms) == 3
    assert arrow.bounds[2] - arrow.bounds[0] > labels.text_outline("73", 8).bounds[2] + 2


def test_place_keeps_min_wall_from_connectors_and_edges(labels):
    region, keepout = box(0, 0, 60, 40), Point(30, 20).buffer(8)
    outline, height = labels.place(region, [keepout], "7→3", MIN_WALL)
    assert labels.MIN_HEIGHT_MM <= height <= labels.MAX_HEIGHT_MM
    assert outline.buffer(MIN_WALL).within(region.difference(keepout))
    assert outline.distance(keepout) >= MIN_WALL - 1e-9
    assert outline.bounds[3] - outline.bounds[1] == pytest.approx(height) or \
        outline.bounds[2] - outline.bounds[0] == pytest.approx(height)      # 0° or 90°


def test_place_shrinks_and_turns_the_text_in_a_narrow_strip(labels):
    region = box(0, 0, 9, 40)
    outline, height = labels.place(region, [], "12", MIN_WALL)
    x0, y0, x1, y1 = outline.bounds
    assert 5 <= height < 9 - 2 * MIN_WALL + 1e-6
    assert y1 - y0 > x1 - x0                         # turned to run along the strip
    assert outline.buffer(MIN_WALL).within(region)


def test_place_keeps_the_pose_found_where_centring_finds_none(labels):
    """Fuzz example 69 (a closed cylindrical shell, 4.9 mm walls): the room on the cut face is a
    thin ring beside connectors; a pose fitted, but the centring pass's finer grid of centres
    found none, and the chop failed with "'NoneType' object is not subscriptable"."""
    import json
    import shapely
    with open(os.path.join(os.path.dirname(__file__), "data", "label_narrow_cut_face.json")) as f:
        region, keepouts, text, wall, options = json.load(f)
    region, keepouts = shapely.from_wkt(region), [shapely.from_wkt(k) for k in keepouts]
    outline, height = labels.place(region, keepouts, text, wall, **options)
    assert labels.MIN_HEIGHT_MM <= height <= options["max_height"]
    assert outline.buffer(wall).within(region.difference(shapely.union_all(keepouts)))


def test_place_skips_a_face_too_narrow_for_5_mm(labels):
    with pytest.raises(labels.LabelSkipped, match="no room for a label of at least 5 mm"):
        labels.place(box(0, 0, 4, 40), [], "3", MIN_WALL)
    with pytest.raises(labels.LabelSkipped, match="no room"):
        labels.place(box(0, 0, 60, 40), [box(0, 0, 60, 40)], "3", MIN_WALL)


def test_deboss_solid_cuts_exactly_0_6_mm_clear_of_connector_and_edges(labels):
    before = block()
    region = labels.cut_face_region(before, *X_FACE)
    keepout = Point(30, 20).buffer(8)
    outline, _ = labels.place(region, [keepout], "7→3", MIN_WALL)
    after = labels.deboss_solid(before, *X_FACE, outline)
    assert after.isValid() and len(after.Solids) == 1
    assert before.Volume - after.Volume == pytest.approx(outline.area * 0.6, rel=1e-3)
    cut = removed(before, after)
    bounds = cut.BoundBox
    assert bounds.XMax == pytest.approx(100, abs=1e-7)
    assert bounds.XMax - bounds.XMin == pytest.approx(0.6, abs=1e-7)
    footprint = labels.cut_face_region(cut, *X_FACE)
    assert footprint.area == pytest.approx(outline.area, rel=1e-6)
    assert footprint.distance(keepout) >= MIN_WALL - 1e-6
    assert footprint.within(region) and footprint.distance(region.exterior) >= MIN_WALL - 1e-6


def test_the_label_reads_from_outside_the_piece(labels):
    """Looking at the face x = 100 from +x (z up), +y is to the right: "1" is left of "2",
    and the top bar of a "7" is up."""
    before = block()
    region = labels.cut_face_region(before, *X_FACE)
    outline, height = labels.place(region, [], "12", MIN_WALL)
    glyphs = sorted(removed(before, labels.deboss_solid(before, *X_FACE, outline)).Solids,
                    key=lambda s: s.Volume)     # "1" has less area than "2" in DejaVu Bold
    one, two = (g.CenterOfMass for g in glyphs)
    assert one.y < two.y - height / 4
    assert one.z == pytest.approx(two.z, abs=height / 4)

    outline, height = labels.place(region, [], "7", MIN_WALL)
    (seven,) = removed(before, labels.deboss_solid(before, *X_FACE, outline)).Solids
    assert seven.CenterOfMass.z > seven.BoundBox.Center.z + height / 20


def test_oblique_cut_face_gets_a_valid_label(labels):
    import FreeCAD as App
    import Part
    n = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    middle = np.array([50.0, 30.0, 20.0])
    # the half-space n·x <= n·middle, as a big box whose face x = 0 goes onto the plane
    half = Part.makeBox(400, 400, 400, App.Vector(-400, -200, -200))
    half.Placement = App.Placement(App.Vector(*middle), App.Rotation(App.Vector(0, 0, 1), 45))
    piece = block().common(half)
    piece = piece.Solids[0]
    offset = float(n @ middle)
    region = labels.cut_face_region(piece, n, offset)
    assert region.area == pytest.approx(60 * np.sqrt(2) * 40, rel=1e-9)
    outline, height = labels.place(region, [Point(region.centroid).buffer(6)], "12→13", MIN_WALL)
    after = labels.deboss_solid(piece, n, offset, outline)
    assert after.isValid()
    assert piece.Volume - after.Volume == pytest.approx(outline.area * 0.6, rel=1e-3)
    cut = removed(piece, after)
    depths = np.array([n @ np.array(tuple(p.Point)) for p in cut.Vertexes]) - offset
    assert depths.max() == pytest.approx(0, abs=1e-7)
    assert depths.min() == pytest.approx(-0.6, abs=1e-7)


def test_font_path_names_a_font_file(labels):
    assert os.path.isfile(labels.font_path())
