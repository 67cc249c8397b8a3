"""The CAD layer headless, on real OCC solids in real FreeCAD documents."""

import os
import sys

import numpy as np
import pytest

from ChopperWorkbench.core.plan import Cut, Plan
from ChopperWorkbench.core.search import SearchSettings

PRINTER = (200.0, 200.0, 200.0)


@pytest.fixture(scope="module")
def bracket(App):
    import sys
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "samples"))
    from make_sample import shelf_bracket
    return shelf_bracket()


@pytest.fixture
def chopped(doc, bracket):
    from ChopperWorkbench.cad import document
    source = doc.addObject("Part::Feature", "Bracket")
    source.Shape = bracket
    chop = document.chop_selected(doc, source, SearchSettings(printer=PRINTER, beam_width=2,
                                                              plane_spacing=10))
    return source, chop


def piece_summary(chop):
    from ChopperWorkbench.cad import document
    return [(p.Label, round(p.Shape.Volume, 3)) for p in document.pieces_of(chop)]


def independent_fit(piece, printer):
    """The piece's claimed PrintRotation checked another way: a proper rotation that, applied to
    a fine tessellation of the B-rep (not OCC's bounding box), gives extents within the printer."""
    from ChopperWorkbench.cad import features, shapes
    rotation = features.Piece.print_rotation(piece)
    assert np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    vertices, _ = shapes.tessellate(piece.Shape, 0.01)
    turned = vertices @ rotation.T
    extents = turned.max(axis=0) - turned.min(axis=0)
    return bool(np.all(extents <= np.array(printer) + 1e-6))


def test_pieces_are_valid_fitting_and_conserve_volume(chopped, bracket):
    from ChopperWorkbench.cad import document, export, shapes
    source, chop = chopped
    pieces = document.pieces_of(chop)
    assert len(pieces) >= 3                    # 500 x 120 x 420 mm cannot fit 200 mm in fewer
    for piece in pieces:
        assert piece.Shape.isValid() and piece.Shape.Solids
        assert all(s.isClosed() for s in piece.Shape.Solids)
        assert piece.FitsPrinter
        assert max(piece.PrintExtents) <= 200.0 + 1e-6
        assert independent_fit(piece, PRINTER), piece.Label
    total = sum(shapes.precise_volume(p.Shape) for p in pieces)
    connectors = document.connectors_of(chop)
    assert connectors       # the default is pentagonal pegs
    # each peg adds its volume, each socket (a clearance larger) takes a little more
    assert total < shapes.precise_volume(bracket)
    assert total == pytest.approx(export.expected_volume(chop), rel=1e-4)
    # the pieces do not overlap: pairwise common volume is nil
    for i, a in enumerate(pieces):
        for b in pieces[i + 1:]:
            assert a.Shape.common(b.Shape).Volume < 1e-6 * bracket.Volume


def test_source_is_not_modified(doc, bracket):
    from ChopperWorkbench.cad import document
    source = doc.addObject("Part::Feature", "Bracket")
    source.Shape = bracket
    doc.recompute()
    before = (source.Shape.exportBrepToString(), source.Placement.toMatrix(), source.Label)
    document.chop_selected(doc, source, SearchSettings(printer=PRINTER, beam_width=1,
                                                       plane_spacing=20))
    assert (source.Shape.exportBrepToString(), source.Placement.toMatrix(), source.Label) == before
    assert "Touched" not in source.State


def test_editing_a_plane_recuts_the_pieces_on_its_sides(chopped, App):
    from ChopperWorkbench.cad import document, export
    source, chop = chopped
    before = piece_summary(chop)
    plane = document.planes_of(chop)[0]
    placement = plane.Placement
    placement.Base = placement.Base + placement.Rotation.multVec(App.Vector(0, 0, 7.5))
    plane.Placement = placement
    source.Document.recompute()
    after = piece_summary(chop)
    assert after != before
    changed = [a for a, b in zip(after, before) if a != b]
    assert len(changed) >= 2
    # The plane's connectors moved with it: one the move took off its material says so on its
    # pieces (a key beside a thin wall's end, in FreeCAD 1.0's plan), and placing the
    # connectors again (the GUI's Place connectors) puts them on the new section.
    document.place_connectors(chop)
    source.Document.recompute()
    assert not [i for p in document.pieces_of(chop) for i in p.ConnectorIssues]
    assert export.volume_check(chop).ok


def test_document_saves_reopens_and_recomputes_to_the_same_pieces(chopped, tmp_path, App):
    from ChopperWorkbench.cad import document, features
    source, chop = chopped
    before = piece_summary(chop)
    path = str(tmp_path / "chopped.FCStd")
    chop_name = chop.Name
    source.Document.saveAs(path)
    App.closeDocument(source.Document.Name)
    reopened = App.openDocument(path)
    try:
        chop2 = reopened.getObject(chop_name)
        assert isinstance(chop2.Proxy, features.Chop)
        pieces = document.pieces_of(chop2)
        assert all(isinstance(p.Proxy, features.Piece) for p in pieces)
        for p in pieces:
            p.touch()
        reopened.recompute()
        assert piece_summary(chop2) == before
        assert features.plan_of(chop2).leaves
    finally:
        App.closeDocument(reopened.Name)


def test_a_failed_build_leaves_the_document_as_it_was(doc, bracket):
    from ChopperWorkbench.cad import document
    from ChopperWorkbench.core.plan import Cut, Plan
    source = doc.addObject("Part::Feature", "Bracket")
    source.Shape = bracket
    names = sorted(o.Name for o in doc.Objects)
    # a plan whose cut misses the solid leaves one side empty: the recompute must fail
    plan = Plan(cuts=[Cut(0, (1.0, 0.0, 0.0), 5000.0, 1, 2)], leaves=[1, 2])
    with pytest.raises(document.ChopError, match="recompute failed"):
        document.build(doc, source, plan, SearchSettings(printer=PRINTER))
    assert sorted(o.Name for o in doc.Objects) == names


def test_object_without_a_solid_is_refused(doc, App):
    import Part
    from ChopperWorkbench.cad import document, shapes
    face = doc.addObject("Part::Feature", "Sheet")
    face.Shape = Part.makePlane(10, 10)
    with pytest.raises(shapes.ShapeError, match="no solid"):
        document.chop_selected(doc, face)


def test_editing_the_source_and_recomputing_updates_the_pieces(doc):
    from ChopperWorkbench.cad import document, features
    box = doc.addObject("Part::Box", "Bar")
    box.Length, box.Width, box.Height = 450, 60, 60
    doc.recompute()
    chop = document.chop_selected(doc, box, SearchSettings(printer=PRINTER, beam_width=1,
                                                           plane_spacing=10))
    pieces = document.pieces_of(chop)
    with_connectors = sum(features.Connector.volume_change(c)
                          for c in document.connectors_of(chop))
    assert with_connectors < 0              # sockets a clearance larger than their pegs
    labels = sum(p.LabelVolume for p in pieces)
    assert labels > 0                       # every piece's number on its cut faces
    assert sum(p.Shape.Volume for p in pieces) == pytest.approx(
        450 * 60 * 60 + with_connectors - labels, rel=1e-9)
    box.Width = 80
    doc.recompute()
    labels = sum(p.LabelVolume for p in pieces)         # the wider face has room for more
    assert sum(p.Shape.Volume for p in pieces) == pytest.approx(
        450 * 80 * 60 + with_connectors - labels, rel=1e-9)
    assert all(p.FitsPrinter and not p.ConnectorIssues for p in pieces)


def test_mesh_with_an_inner_void_becomes_a_hollow_solid(App, tmp_path):
    """A closed mesh holding a second, inward-facing shell is one hollow body, not two solids."""
    import trimesh
    from ChopperWorkbench.cad import inputs
    outer = trimesh.creation.box((100, 100, 100))
    inner = trimesh.creation.box((50, 50, 50))
    inner.invert()
    path = str(tmp_path / "hollow.stl")
    trimesh.util.concatenate([outer, inner]).export(path)
    model = inputs.load(path)
    assert model.mesh.volume == pytest.approx(100 ** 3 - 50 ** 3, rel=1e-9)
    assert not model.warnings          # one body with a void, nothing repaired
    from ChopperWorkbench.cad import shapes
    solid = shapes.solid_from_mesh(model.mesh)     # the --step path for mesh pieces
    assert len(solid.Solids) == 1 and solid.isValid()
    assert solid.Volume == pytest.approx(100 ** 3 - 50 ** 3, rel=1e-9)


def test_flat_mesh_without_volume_is_refused(tmp_path, App):
    import trimesh
    from ChopperWorkbench.cad import inputs, shapes
    sheet = trimesh.creation.box((100, 100, 1e-9))
    path = str(tmp_path / "flat.stl")
    sheet.export(path)
    with pytest.raises(shapes.ShapeError, match="volume|not closed|flat"):
        inputs.load(path)


def test_a_cut_a_hair_off_parallel_to_a_cones_axis_is_made_parallel(doc, App):
    """Fuzz example 90: a frustum turned 50° (its Placement rounded through a quaternion in the
    document), a plan whose second cut is 1.3e-8 rad off parallel to the cone's axis (the
    search's normals come from the tessellation's boxes). OCC's plane/cone intersection missed
    the hyperbola and Piece 1 came out empty ("the cut planes leave nothing of this piece").
    The cut planes are made exactly parallel or perpendicular to face axes near them."""
    import Part
    from ChopperWorkbench.cad import document, export, features, shapes
    frustum = Part.makeCone(217.7, 174.2, 194.9)
    frustum.rotate(App.Vector(0, 0, 0), App.Vector(1, -1, -3), 50.0)
    source = doc.addObject("Part::Feature", "Frustum")
    source.Shape = frustum
    doc.recompute()
    cuts = [((0.8220338311259408, -0.1807218317868878, 0.54), 72.17266077794059, 0),
            ((0.10029293260992175, 0.9794271923316366, 0.17511054391403474),
             -71.12284102142405, 1)]
    plan = Plan(cuts=[Cut(part, n, d, 2 * k + 1, 2 * k + 2)
                      for k, (n, d, part) in enumerate(cuts)], leaves=[2, 3, 4])
    chop = document.build(doc, source, plan, SearchSettings(printer=(285.0, 272.0, 147.0)))
    pieces = document.pieces_of(chop)
    assert len(pieces) == 3 and all(p.Shape.Volume > 1e6 for p in pieces)
    assert sum(p.Shape.Volume for p in pieces) == pytest.approx(   # OCC integrates cones
        export.expected_volume(chop), rel=export.VOLUME_RTOL)           # to about 3e-5
    axis = frustum.Faces[0].Surface.Axis
    normal, _ = features.CutPlane.plane(document.planes_of(chop)[1])
    assert abs(np.dot(normal, (axis.x, axis.y, axis.z))) < 1e-12
    # the snap: exactly parallel, exactly perpendicular, or left alone; about the pivot
    axes, limit = np.eye(3), shapes.SNAP_RAD
    tilted = np.array([1.0, 3e-7, 0.0])
    n, d = shapes.snapped_plane(tilted, 50.0, axes, limit, (0, 0, 0))
    assert n.tolist() == [1.0, 0.0, 0.0] and d == pytest.approx(50.0, abs=1e-9)
    n, d = shapes.snapped_plane((0.6, 0.8, 2e-7), 10.0, axes, limit, (0, 0, 0))
    assert n[2] == 0.0 and np.linalg.norm(n) == pytest.approx(1.0, abs=1e-15)
    n, _ = shapes.snapped_plane((0.6, 0.8, 2e-5), 10.0, axes, limit, (0, 0, 0))
    assert n[2] > 1e-5
    n, _ = shapes.snapped_plane((0.6, 0.8, 2e-5), 10.0, axes, [limit, limit, 1e-4], (0, 0, 0))
    assert n[2] == 0.0                                           # each axis its own limit
    far = np.array([0.0, 0.0, 10_000_000.0])                     # 10 km up: turned about it
    n, d = shapes.snapped_plane((1.0, 3e-7, 0.0), 50.0, axes, limit, far)
    assert d == pytest.approx(50.0, abs=1e-6)


def test_a_cut_a_hair_off_parallel_to_a_cylinders_axis_is_made_parallel(doc, App):
    """Fuzz example 174: a spherical shell 1.3 mm thick with a hole along z (its cylindrical
    face a band 1.5 mm high, R 61.2), a plan whose third cut is 3.1e-5 rad off parallel to the
    hole's axis. OCC's plane/cylinder intersection, an ellipse of semi-major axis ~2e6 mm, lost
    the band's two lines: one side of the cut kept everything, the other nothing. The axes of
    curved faces snap within the search's chord error over the diagonal (here 2e-4 rad); the
    planar cuts 1.6e-3 rad off stay as they are."""
    import Part
    from ChopperWorkbench.cad import document, export, features, shapes
    shell = Part.makeSphere(122.5).cut(Part.makeSphere(121.2)).cut(Part.makeCylinder(61.2, 127.5))
    source = doc.addObject("Part::Feature", "Shell")
    source.Shape = shell
    doc.recompute()
    cuts = [((0.001304708380838129, -0.0009334372884378176, -0.9999987132146069),
             91.42117896736944, 0),
            ((0.8017179362029471, -0.5977004083918638, 0.0016039260228373937),
             -72.99546083133974, 1),
            ((-0.5977011364440757, -0.8017189972197344, -3.147131559598594e-05),
             10.258900418456477, 4)]
    plan = Plan(cuts=[Cut(part, n, d, 2 * k + 1, 2 * k + 2)
                      for k, (n, d, part) in enumerate(cuts)], leaves=[2, 3, 5, 6])
    chop = document.build(doc, source, plan, SearchSettings(printer=(198.0, 133.0, 98.0)))
    pieces = document.pieces_of(chop)
    assert len(pieces) == 4 and all(p.Shape.Volume > 1e4 for p in pieces)
    assert sum(p.Shape.Volume for p in pieces) == pytest.approx(
        export.expected_volume(chop), rel=export.VOLUME_RTOL)
    normals = [features.CutPlane.plane(p)[0] for p in document.planes_of(chop)]
    assert abs(normals[2][2]) < 1e-12                     # snapped (2e-16: the Placement)
    np.testing.assert_allclose(normals[:2], [c[0] for c in cuts[:2]], atol=1e-12)   # left alone
    axes, limits = shapes.snap_axes(shell)
    z = np.flatnonzero(np.abs(axes[:, 2]) > 1 - 1e-12)
    assert len(z) == 1 and limits[z[0]] == pytest.approx(
        shapes.search_deflection(shell) / shell.BoundBox.DiagonalLength)


def test_a_solid_far_from_the_origin_is_cut_right(doc, App):
    """Regression: the half-spaces were seeded by a plane face centred at the origin, which did
    not cover a part lying a diagonal away (corpus fandisk.obj lost a piece)."""
    import Part
    from ChopperWorkbench.cad import document, export
    bar = doc.addObject("Part::Feature", "FarBar")
    bar.Shape = Part.makeBox(450, 60, 60, App.Vector(100, 3000, -2000))
    chop = document.chop_selected(doc, bar, SearchSettings(printer=PRINTER, beam_width=1,
                                                           plane_spacing=10))
    pieces = document.pieces_of(chop)
    assert len(pieces) == 3
    assert sum(p.Shape.Volume for p in pieces) == pytest.approx(export.expected_volume(chop),
                                                                rel=1e-6)
    assert len(document.connectors_of(chop)) >= 2
    assert all(p.FitsPrinter and p.Shape.isValid() for p in pieces)


def test_a_placed_source_that_fits_stays_where_it_is(doc, App):
    """Regression (found by the fuzz test): FreeCAD put the piece feature's own (identity)
    Placement on an uncut piece, moving it off a turned source."""
    import Part
    from ChopperWorkbench.cad import document
    from ChopperWorkbench.core.connectors import ConnectorSettings
    shape = Part.makeBox(50, 20, 10)
    shape.rotate(App.Vector(0, 0, 0), App.Vector(0, 1, 3), 83)
    source = doc.addObject("Part::Feature", "Turned")
    source.Shape = shape
    joints = ConnectorSettings(kind="none")
    chop = document.chop_selected(doc, source, document.default_settings(joints, PRINTER),
                                  joints=joints)
    (piece,) = document.pieces_of(chop)
    assert piece.Shape.common(source.Shape).Volume == pytest.approx(50 * 20 * 10, rel=1e-9)
    piece.touch()
    doc.recompute()
    assert piece.Shape.common(source.Shape).Volume == pytest.approx(50 * 20 * 10, rel=1e-9)


def test_a_document_object_of_several_solids_is_refused_not_merged(doc, App):
    """In the document a Chop has one source solid: a compound of two says how to split it."""
    import Part
    import trimesh
    from ChopperWorkbench.cad import document, meshes, shapes
    far = Part.makeBox(100, 40, 40)
    far.translate(App.Vector(0, 100, 0))
    compound = doc.addObject("Part::Feature", "Two")
    compound.Shape = Part.makeCompound([Part.makeBox(300, 40, 40), far])
    mesh = doc.addObject("Mesh::Feature", "TwoMeshes")
    mesh.Mesh = meshes.to_freecad(trimesh.util.concatenate(
        [trimesh.creation.box((300, 40, 40)),
         trimesh.creation.box((40, 40, 40)).apply_translation((0, 100, 0))]))
    for source, how in ((compound, "Explode compound"), (mesh, "Split by components")):
        with pytest.raises(shapes.ShapeError, match=f"holds 2 separate solids.*{how}"):
            document.ChopJob(source)
    # FreeCAD's Split by components shows a hollow body's void as a body of its own: say so
    hollow = doc.addObject("Mesh::Feature", "HollowAndBar")
    hollow.Mesh = meshes.to_freecad(trimesh.util.concatenate(
        [trimesh.creation.box((300, 40, 40)),
         trimesh.creation.box((100, 40, 40)).apply_translation((0, 100, 0)),
         trimesh.creation.box((50, 20, 20)).apply_translation((0, 100, 0)).invert()]))
    with pytest.raises(shapes.ShapeError, match="holds 2 separate solids "
                       r"\(3 connected surfaces.*1 of them enclose voids"):
        document.ChopJob(hollow)
    assert len(doc.Objects) == 3


def test_a_sphere_patch_cut_by_planes_is_measured_by_its_real_extent(App):
    """Regression (make fuzz): OCC's optimal box bounds a face by its trimmed parameter range, so
    this piece (a turned, pocketed ball cut by three planes) was bounded as 236 mm of sphere
    where it is 114 mm, and a piece that fits was called too big."""
    import sys
    sys.path.insert(0, os.path.dirname(__file__))
    from test_fuzz import build
    from ChopperWorkbench.cad import shapes
    ball = build("turn(minus(ball(171, (0, 0, 0)), cyl(62.1, 69.9, (-11.5, -63.2, -85.1), 'y')), "
                 "(-1, 1, 2), 19)")
    piece = shapes.cut_piece(ball, [
        ((0.3846504570437283, -0.8219756844919751, 0.42), 79.8, -1),
        ((0.2631807955209305, 0.5337605369883063, 0.803638947552273), -57.0, -1),
        ((0.8847510669966894, 0.19858408794752697, -0.42163954921504715), 11.391491470241132, -1)])
    rotation = np.array([[0.2631807955209305, 0.5337605369883063, 0.803638947552273],
                         [0.8847510669966894, 0.19858408794752697, -0.42163954921504715],
                         [0.3846504570437283, -0.8219756844919751, 0.42]])
    rotation /= np.linalg.norm(rotation, axis=1)[:, None]
    low, high = shapes.rotated_box(piece, rotation)
    vertices, _ = shapes.tessellate(piece, 0.01)
    true = np.ptp(vertices @ rotation.T, axis=0)
    assert np.all(high - low >= true - 1e-6)          # still a bound
    assert np.all(high - low <= true + 0.6)           # and a tight one (2 × 0.25 mm chord)


def test_a_sphere_patch_is_tessellated_within_its_chord_error(App):
    """Fuzz example 268: OCC's mesher made the sphere patch of a ball united with a cylinder in
    21 mm triangles up to 1.3 mm off the sphere, at the 0.135 mm asked and at 0.05 alike (it
    followed only its angular deflection); the search took its mesh as within 0.135 mm of the
    solid and a piece came out 0.13 mm over the printer. Tessellations are refined by angle
    until their analytic faces are within shapes.OVERSHOOT × the deflection, and say how far
    off they are (chord_error); the box of the turned solid (the pieces' fit) bounds it. Measured here apart from the product: the sphere's distance of the
    triangles' points, and the union's extents from its two convex bodies' support functions."""
    import FreeCAD
    import Part
    from ChopperWorkbench.cad import shapes
    centre, radius = np.array([-100.6, 137.1, 35.9]), 162.2
    cyl_radius, cyl_height = 154.3, 168.5                    # its base at the origin, along +y
    shape = Part.makeCylinder(cyl_radius, cyl_height, FreeCAD.Vector(), FreeCAD.Vector(0, 1, 0)) \
        .fuse(Part.makeSphere(radius, FreeCAD.Vector(*centre)))
    deflection = shapes.search_deflection(shape)
    vertices, faces, face_of = shapes.tessellate_faces(shape, deflection)
    sphere = [k for k, f in enumerate(shape.Faces) if type(f.Surface).__name__ == "Sphere"]
    corners = vertices[faces[np.isin(face_of, sphere)]]
    points = np.concatenate([corners.mean(axis=1), 0.5 * (corners + np.roll(corners, 1, 1))
                             .reshape(-1, 3)])
    off = np.abs(np.linalg.norm(points - centre, axis=1) - radius)
    error = shapes.chord_error(shape, deflection)
    assert off.max() <= error * (1 + 1e-6)                    # 1.40 mm, said 0.127 before
    assert deflection <= error <= shapes.OVERSHOOT * deflection

    def support(direction):                # the union's farthest reach along a unit direction
        along = direction[1]
        cylinder = max(0.0, cyl_height * along) + cyl_radius * np.sqrt(max(0.0, 1 - along ** 2))
        return max(cylinder, centre @ direction + radius)

    worst = np.array([151.0, 50.0, -28.0]) / np.linalg.norm([151.0, 50.0, -28.0])
    other = np.cross(worst, [0.0, 0.0, 1.0])
    other /= np.linalg.norm(other)
    rotation = np.array([worst, other, np.cross(worst, other)])
    low, high = shapes.rotated_box(shape, rotation)
    true = np.array([support(r) + support(-r) for r in rotation])
    assert np.all(high - low >= true - 1e-6)                  # a bound (0.27 mm short before)
    assert np.all(high - low <= true + 2 * error + 1e-6)


def test_a_solid_of_planes_and_lines_is_searched_without_a_chord_margin(App):
    """A tessellation of a solid with only planar faces and straight edges is the solid: the
    search's mesh then carries no chord error, and the printer and the joints keep all their
    room (a 1.7 mm wall lost 0.3 mm to that margin, and with it the keys it had room for).
    A hole makes the solid curved: the margin is the tessellation's deflection again."""
    import Part
    from ChopperWorkbench.cad import document, shapes
    V = App.Vector
    box = Part.makeBox(520, 410, 330).cut(Part.makeBox(516.6, 406.6, 330, V(1.7, 1.7, 1.7)))
    mesh, error, _, cracks = document.search_mesh(box)
    assert not shapes.has_curves(box) and error == 0.0 and cracks == ""
    assert np.ptp(mesh.vertices, axis=0) == pytest.approx((520, 410, 330), abs=1e-9)
    drilled = box.cut(Part.makeCylinder(5, 10, V(100, 100, -1)))
    assert shapes.has_curves(drilled)
    assert document.search_mesh(drilled)[1] == shapes.search_deflection(drilled) > 0


@pytest.mark.parametrize("gap, closed", [(1e-4, True), (3.0, False)])
def test_cracks_in_a_solids_tessellation_are_closed_and_holes_refused(App, gap, closed):
    """OCC's tessellation of a valid solid can leave a crack where two faces' meshes do not
    share their edge's points (NIST CTC-02: two slivers 1e-4 mm wide in 45,000 triangles): the
    search's mesh is closed there, the patch triangles on no B-rep face, with a note. A hole
    wider than the chord error is no such crack: refused."""
    import trimesh
    from ChopperWorkbench.cad import document, shapes
    box = trimesh.creation.box((40, 30, 20)).subdivide()
    faces = box.faces.copy()
    corner = 0                                   # the faces around it on one side get a copy
    around = np.flatnonzero((faces == corner).any(axis=1))
    moved = around[box.triangles_center[around][:, 0] < box.vertices[corner][0] + 1e-9]
    vertices = np.vstack([box.vertices, box.vertices[corner] + [gap, gap, 0]])
    faces[moved] = np.where(faces[moved] == corner, len(vertices) - 1, faces[moved])
    cracked = trimesh.Trimesh(vertices, faces, process=True, validate=False)
    assert not cracked.is_watertight
    face_of = np.arange(len(faces)) // 8
    if not closed:
        with pytest.raises(shapes.ShapeError, match="not a crack between faces"):
            document.close_cracks(cracked, face_of, allowed=0.25)
        return
    vertices, patched, note = document.close_cracks(cracked, face_of, allowed=0.25)
    assert patched[:len(faces)].tolist() == cracked.faces.tolist()    # kept, in order
    mesh = trimesh.Trimesh(vertices, patched, process=False)
    assert mesh.is_watertight and mesh.volume == pytest.approx(box.volume, rel=1e-4)
    assert "1 crack(s)" in note and "closed for the search" in note


def test_a_source_occs_check_flags_is_cut_with_fuzzy_booleans(doc, App):
    """OCC's argument check decides the booleans' mode: a clean box is cut exactly; a solid it
    flags (here a holed bar stretched by transformGeometry: B-spline faces whose edges' curves
    lie off them by more than their tolerance) with fuzzy booleans at twice its largest
    tolerance (on NIST CTC-02 the exact ones gave all of a part, none of it, or 43 % too
    much). Its pieces are valid and add up to it."""
    import Part
    from ChopperWorkbench.cad import document, export, shapes
    from test_joints import bar_plan
    assert shapes.boolean_fuzz(Part.makeBox(450, 100, 60)) == 0.0
    bar = Part.makeBox(450, 50, 60).cut(Part.makeCylinder(15, 80, App.Vector(225, 25, -10)))
    stretch = App.Matrix()
    stretch.scale(1.0, 2.0, 1.0)
    stretched = bar.transformGeometry(stretch)
    fuzz = shapes.boolean_fuzz(stretched)
    assert fuzz >= 1e-5
    source = doc.addObject("Part::Feature", "Stretched")
    source.Shape = stretched
    chop = document.build(doc, source, bar_plan(), SearchSettings(printer=PRINTER))
    assert chop.BooleanFuzz.Value == pytest.approx(fuzz)
    pieces = document.pieces_of(chop)
    assert len(pieces) == 3 and all(export.piece_valid(p) for p in pieces)
    assert export.volume_check(chop).ok
    # OCC's own volumes of B-spline pieces are off by 3e-4; integrated on a fine mesh they agree
    assert sum(shapes.precise_volume(p.Shape) + p.LabelVolume for p in pieces) == \
        pytest.approx(shapes.precise_volume(stretched), rel=1e-5)


def test_a_box_as_tall_as_the_printer_is_cut_only_where_it_must_be(doc, App):
    """People design parts to their bed: a box exactly 200 mm tall for a 200 mm printer needs
    no cut across its height (the search once shrank the printer by twice a chord error the
    planar faces do not have: a 500 × 300 × 200 box came out in 12 pieces, not 6)."""
    import Part
    from ChopperWorkbench.cad import document
    source = doc.addObject("Part::Feature", "Box")
    source.Shape = Part.makeBox(300, 150, 200)
    chop = document.chop_selected(doc, source, SearchSettings(printer=PRINTER, beam_width=2))
    pieces = document.pieces_of(chop)
    assert len(pieces) == 2 and all(p.FitsPrinter for p in pieces)


def test_precise_volume_of_a_perforated_plate_anywhere(App):
    """Planar faces are integrated exactly and only curved ones meshed (meshing a plate with
    990 holes whole took minutes and 6 GB), about the shape's centre: the same volume for the
    plate turned and moved a metre away."""
    import Part
    from ChopperWorkbench.cad import shapes
    holes = [Part.makeCylinder(2, 20, App.Vector(10 + 10 * i, 10 + 10 * j, -5))
             for i in range(8) for j in range(4)]
    plate = Part.makeBox(100, 50, 10).cut(Part.makeCompound(holes)).Solids[0]
    exact = 100 * 50 * 10 - 32 * np.pi * 4 * 10
    moved = plate.copy()
    moved.rotate(App.Vector(0, 0, 0), App.Vector(1, 2, 3), 37)
    moved.translate(App.Vector(800, -500, 1000))
    for shape in (plate, moved):
        assert shapes.precise_volume(shape) == pytest.approx(exact, rel=2e-5)


def test_volumes_add_up_by_either_measurement_unless_material_is_lost(App):
    """Regressions (make fuzz): a fine tessellation of a cylindrical shell united with a ball is
    1.8e-4 short (OCC right, by the volume integrated by hand); on a ball with a cone and a
    pocket OCC's is 3.8e-4 off (the tessellation right). Cut in two, each still adds up by one
    of the two; a piece that really lost a slab does not add up by either."""
    import Part
    from scipy.integrate import quad
    from ChopperWorkbench.cad import shapes
    shell = Part.makeCylinder(236.2, 278.2).cut(
        Part.makeCylinder(234, 273.8, App.Vector(0, 0, 2.2)))
    centre, radius = App.Vector(24.6, 137.5, 226.1), 165.3
    shape = shell.fuse(Part.makeSphere(radius, centre))
    axis_distance = float(np.hypot(centre.x, centre.y))

    def lens(big, small, d):      # area of two overlapping discs' intersection
        if small <= 0 or d >= big + small:
            return 0.0
        if d <= abs(big - small):
            return np.pi * min(big, small) ** 2
        a = small ** 2 * np.arccos((d * d + small ** 2 - big ** 2) / (2 * d * small))
        b = big ** 2 * np.arccos((d * d + big ** 2 - small ** 2) / (2 * d * big))
        return a + b - 0.5 * np.sqrt((-d + small + big) * (d + small - big)
                                     * (d - small + big) * (d + small + big))

    def overlap(z):    # ball section ∩ shell section at height z
        r2 = radius ** 2 - (z - centre.z) ** 2
        r = np.sqrt(r2) if r2 > 0 else 0.0
        inner = lens(234.0, r, axis_distance) if 2.2 <= z <= 276.0 else 0.0
        return lens(236.2, r, axis_distance) - inner

    common = sum(quad(overlap, a, b, limit=500)[0] for a, b in ((0, 2.2), (2.2, 276), (276, 278.2)))
    exact = (np.pi * (236.2 ** 2 * 278.2 - 234 ** 2 * 273.8) + 4 / 3 * np.pi * radius ** 3
             - common)
    measured = shapes.volumes(shape)
    assert measured[0] == pytest.approx(exact, rel=1e-6)
    # The tessellated measure is off by more than the check's 1e-4 with OCC 7.6 (1.8e-4;
    # 7.0e-5 with OCC 7.8), but never by more than the bound of its chord error: each check
    # below must hold whichever measurement is off.
    assert abs(measured[1] - exact) <= shapes.precise_volume_error(shape)
    assert shapes.precise_volume_error(shape) < 1e-3 * exact
    sys.path.insert(0, os.path.dirname(__file__))
    from test_fuzz import build
    pocketed = build("minus(union(union(minus(ball(92.5, (0, 0, 0)), ball(89.1, (0, 0, 0)), "
                     "cyl(46.2, 97.5, (0, 0, 0), 'z')), cone(24.2, 12.1, 72.2, (-48.1, -29.2, "
                     "71.3), 'x')), box(125.8, 3.4, 178, (-22.3, 40.6, 0))), cyl(13.6, 75.4, "
                     "(22.5, 43.1, -44.9), 'z'))")
    for solid, normal, offset in ((shape, (0, 0, 1), 150.0),
                                  (pocketed, (0.08698749777331678, -0.991177670869929, 0.1),
                                   -9.002055925041759)):
        halves = [shapes.cut_piece(solid, [(normal, offset, side)]) for side in (-1, 1)]
        volumes, whole = [shapes.volumes(h) for h in halves], shapes.volumes(solid)
        ok, error = shapes.volumes_add_up(volumes, whole, 1e-4)
        assert ok, error
    lost = shapes.cut_piece(halves[1], [(normal, offset + 5.0, 1)])   # a 5 mm slab gone
    assert lost.Volume < halves[1].Volume - 1e-3 * solid.Volume
    assert not shapes.volumes_add_up([volumes[0], shapes.volumes(lost)], whole, 1e-4)[0]


def revolved_shell(App, radii, heights, wall):
    """A shell of revolved B-spline walls, ``wall`` mm thick, open at the top: the outer wall
    through (radius, height) points, mm, the inner one ``wall`` inside and above it (the kind of
    thin curved shell whose tessellated volume is least exact)."""
    import Part
    V = App.Vector

    def solid(radii, lift):
        curve = Part.BSplineCurve()
        curve.interpolate([V(float(a), 0, float(b) + lift) for a, b in zip(radii, heights)])
        edge = curve.toShape()
        p0, p1 = edge.Vertexes[0].Point, edge.Vertexes[-1].Point
        edges = [Part.makeLine(V(0, 0, p0.z), p0), edge, Part.makeLine(p1, V(0, 0, p1.z)),
                 Part.makeLine(V(0, 0, p1.z), V(0, 0, p0.z))]
        return Part.Face(Part.Wire(Part.__sortEdges__(edges))).revolve(V(), V(0, 0, 1), 360)

    return solid(np.asarray(radii), 0.0).cut(solid(np.asarray(radii) - wall, wall))


def test_a_thin_curved_shell_is_measured_within_its_own_error(App):
    """On a thin curved shell the tessellated volume's bound of its own error is far larger
    than the 1e-4 the check allows (and OCC's volumes of pieces and whole can disagree by more:
    3e-4 on a 3 mm-walled vase with OCC 7.6): the check goes by each measurement within its own
    error, and still refuses a piece that lost a band."""
    from ChopperWorkbench.cad import shapes
    heights = np.linspace(0, 24, 7)
    bowl = revolved_shell(App, 30 + 12 * np.sin(heights / 24 * 2.2), heights, wall=1.0)
    assert bowl.isValid() and len(bowl.Solids) == 1
    whole = shapes.volumes(bowl)
    assert whole[2] > 1e-3 * whole[1]       # the bound is far wider than the check's tolerance
    assert abs(whole[1] - whole[0]) <= whole[2]
    normal, offset = (0.3, 0.1, 0.95), 10.0
    halves = [shapes.cut_piece(bowl, [(normal, offset, side)]) for side in (-1, 1)]
    assert shapes.volumes_add_up([shapes.volumes(h) for h in halves], whole, 1e-4)[0]
    assert shapes.shapes_add_up(halves, bowl, 1e-4).ok
    lost = shapes.cut_piece(halves[1], [(normal, offset + 3.0, 1)])   # a 3 mm band gone
    assert lost.Volume < halves[1].Volume - 2 * whole[2]
    assert not shapes.volumes_add_up([shapes.volumes(halves[0]), shapes.volumes(lost)],
                                     whole, 1e-4)[0]
    balance = shapes.shapes_add_up([halves[0], lost], bowl, 1e-4)
    assert not balance.ok
    # OCC's volumes did not add up, so the tessellated ones were measured, with their bound
    assert balance.method == "tessellated" and balance.whole_error == pytest.approx(whole[2])
    assert sum(balance.parts) < balance.whole - 2 * whole[2]


@pytest.mark.parametrize("normal, offset", [((0, 0, 1), 430.0), ((1, 0, 0), -180.0),
                                            ((0, 0, 1), 300.0)])
def test_reported_sections_are_where_the_real_pieces_meet(doc, App, normal, offset):
    """The sections a chop reports (and places connectors on) are the faces its two pieces
    share, as OCC finds them on the pieces cut from the solid: on a cut on the seat's underside, the
    four 35 × 35 mm leg ends, not the whole seat; on the legs' outer faces, the seat alone."""
    import json
    import Part
    from ChopperWorkbench.cad import document
    from ChopperWorkbench.core.connectors import ConnectorSettings
    seat = Part.makeBox(400, 400, 30, App.Vector(-200, -200, 430))
    legs = [Part.makeBox(35, 35, 430, App.Vector(x, y, 0))
            for x in (-180, 145) for y in (-180, 145)]
    source = doc.addObject("Part::Feature", "Chair")
    source.Shape = seat.fuse(legs).removeSplitter()
    plan = Plan([Cut(0, tuple(float(v) for v in normal), offset, 1, 2)], [1, 2],
                print_frames={1: np.eye(3), 2: np.eye(3)})
    joints = ConnectorSettings()
    layout = document.connector_layout(document.search_mesh(source.Shape)[0], plan,
                                       (1000, 1000, 1000), joints)
    chop = document.build(doc, source, plan, SearchSettings(printer=(1000, 1000, 1000)),
                          layout=layout, joints=joints)
    from ChopperWorkbench.cad import shapes          # the pieces before pegs and sockets
    low, high = (shapes.cut_piece(source.Shape, [(normal, offset, side)]) for side in (-1, 1))
    n = App.Vector(*normal)

    def on_plane(shape):
        return [f for f in shape.Faces if isinstance(f.Surface, Part.Plane)
                and abs(abs(f.normalAt(0, 0).dot(n)) - 1) < 1e-9
                and abs(f.Vertexes[0].Point.dot(n) - offset) < 1e-6]

    overlaps = sorted(a.common(b).Area for a in on_plane(low) for b in on_plane(high)
                    if a.common(b).Area > 1e-6)
    reported = sorted(s["area_mm2"] for s in json.loads(chop.Sections))
    assert reported == pytest.approx(overlaps, rel=1e-6)
    assert len(reported) == (4 if offset in (430.0, 300.0) else 1)
