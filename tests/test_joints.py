"""Connectors in real documents: pegs, sockets, dowels as OCC B-rep (and manifold meshes),
measured on the shapes, edited through the feature tree, saved and reopened."""

import numpy as np
import pytest

from ChopperWorkbench.core.connectors import ConnectorSettings
from ChopperWorkbench.core.plan import Cut, Plan
from ChopperWorkbench.core.search import SearchSettings

PRINTER = (200.0, 200.0, 200.0)


def bar_plan():
    """A 450 × 100 × 60 bar cut at x = 150 and then at x = 300: three pieces, two cuts."""
    return Plan([Cut(0, (1.0, 0.0, 0.0), 150.0, 1, 2), Cut(2, (1.0, 0.0, 0.0), 300.0, 3, 4)],
                [1, 3, 4], print_frames={leaf: np.eye(3) for leaf in (1, 3, 4)})


def chop_bar(doc, joints=ConnectorSettings(), mesh=False, printer=PRINTER, adjust=None):
    """The bar chopped by bar_plan (a solid, or a mesh), its connectors placed; ``adjust``
    may change the Layout before the document is built."""
    import Part
    import trimesh
    from ChopperWorkbench.cad import document, meshes
    from ChopperWorkbench.core import connectors
    from ChopperWorkbench.core.part import prepare_mesh
    box = trimesh.creation.box((450, 100, 60))
    box.apply_translation((225, 50, 30))
    if mesh:
        source = doc.addObject("Mesh::Feature", "Bar")
        source.Mesh = meshes.to_freecad(box)
    else:
        source = doc.addObject("Part::Feature", "Bar")
        source.Shape = Part.makeBox(450, 100, 60)
    plan = bar_plan()
    layout = connectors.layout(prepare_mesh(box.vertices, box.faces), plan, joints,
                               printer=printer)
    if adjust:
        adjust(layout)
    return document.build(doc, source, plan, SearchSettings(printer=printer), layout=layout,
                          joints=joints), layout


def measured(connector):
    from ChopperWorkbench.cad import features, joints
    inner = connector.Shape if connector.Type == "Dowel" else connector.Male.Shape
    return joints.measure(inner, connector.Female.Shape, features.Connector.placement(connector),
                          features.Connector.size(connector))


def assert_gaps(connector, side, bottom, wall):
    gaps = measured(connector)
    assert len(gaps["side"]) == (5 if connector.Type == "Pentagon" else 1)
    assert gaps["side"] == pytest.approx([side] * len(gaps["side"]), abs=0.01)
    assert gaps["bottom"] == pytest.approx(bottom, abs=0.01)
    assert gaps["wall"] >= wall - 1e-6


def test_pegs_and_sockets_mate_at_the_set_clearance(doc):
    from ChopperWorkbench.cad import document, export
    chop, layout = chop_bar(doc)
    pieces, joined = document.pieces_of(chop), document.connectors_of(chop)
    assert len(pieces) == 3 and len(joined) >= 2
    assert {c.Cut.Name for c in joined} == {p.Name for p in document.planes_of(chop)}
    for connector in joined:
        assert connector.Type == "Pentagon"
        assert_gaps(connector, 0.2, 0.3, 1.2)
    for piece in pieces:
        assert piece.Shape.isValid() and len(piece.Shape.Solids) == 1 and not piece.ConnectorIssues
    for i, a in enumerate(pieces):                  # assembled, the pieces never overlap
        for b in pieces[i + 1:]:
            assert a.Shape.common(b.Shape).Volume < 1e-6
    total = sum(p.Shape.Volume for p in pieces)
    assert total == pytest.approx(export.expected_volume(chop), rel=1e-9)
    assert total < 450 * 100 * 60          # each socket is a clearance larger than its peg


def test_editing_the_chops_clearance_updates_every_connector_and_survives_reopen(doc, App,
                                                                                 tmp_path):
    from ChopperWorkbench.cad import document
    chop, _ = chop_bar(doc)
    chop.Clearance, chop.DepthClearance = 0.35, 0.5
    doc.recompute()
    positions = []
    for connector in document.connectors_of(chop):
        assert connector.Clearance.Value == pytest.approx(0.35)
        assert_gaps(connector, 0.35, 0.5, 1.2)
        positions.append(tuple(connector.Placement.Base))
    path = str(tmp_path / "bar.FCStd")
    doc.saveAs(path)
    name = chop.Name
    App.closeDocument(doc.Name)
    reopened = App.openDocument(path)
    try:
        chop = reopened.getObject(name)
        for piece in document.pieces_of(chop):
            piece.touch()
        reopened.recompute()
        again = document.connectors_of(chop)
        assert [tuple(c.Placement.Base) for c in again] == positions
        for connector in again:
            assert_gaps(connector, 0.35, 0.5, 1.2)
        chop.Clearance = 0.25                       # the expressions survived the reopen
        reopened.recompute()
        assert_gaps(again[0], 0.25, 0.5, 1.2)
    finally:
        App.closeDocument(reopened.Name)


def test_an_override_on_one_connector_changes_only_it_and_its_pieces(doc):
    from ChopperWorkbench.cad import document
    chop, _ = chop_bar(doc)
    pieces, joined = document.pieces_of(chop), document.connectors_of(chop)
    before = {p.Name: p.Shape.exportBrepToString() for p in pieces}
    target = joined[0]
    target.setExpression("Clearance", None)
    target.Clearance = 0.5
    assert doc.recompute() == 3         # the connector and its two pieces, nothing else
    assert_gaps(target, 0.5, 0.3, 1.2)
    for other in joined[1:]:
        assert other.Clearance.Value == pytest.approx(0.2)
    for piece in pieces:                # a clearance shapes the socket only
        changed = piece.Shape.exportBrepToString() != before[piece.Name]
        assert changed == (piece == target.Female), piece.Label


def test_dowels_are_holes_in_both_pieces_and_a_pin_of_their_own(doc, tmp_path):
    from ChopperWorkbench.cad import document, export, features, joints
    chop, _ = chop_bar(doc, ConnectorSettings(kind="dowel"))
    pins = document.connectors_of(chop)
    assert pins and all(p.Type == "Dowel" for p in pins)
    for pin in pins:
        assert pin.Shape.isValid() and len(pin.Shape.Solids) == 1
        assert_gaps(pin, 0.2, 0.3, 1.2)                            # in the piece above
        below = joints.measure(pin.Shape, pin.Male.Shape, features.Connector.placement(pin)
                               .multiply(_flip()), features.Connector.size(pin))
        assert below["side"] == pytest.approx([0.2], abs=0.01)
        assert below["bottom"] == pytest.approx(0.3, abs=0.01)
        for piece in document.pieces_of(chop):
            assert pin.Shape.common(piece.Shape).Volume < 1e-6
    files = export.write_pieces(chop, str(tmp_path))
    assert {f["name"] for f in files} >= {p.Label for p in pins}
    assert all((tmp_path / f["step"]).is_file() for f in files)


def test_where_no_peg_leaves_its_piece_fitting_the_section_takes_dowels(doc):
    from ChopperWorkbench.cad import document
    # pieces of 150 × 100 × 60 in a 150.5 mm cube: no peg can stand on any cut face
    chop, layout = chop_bar(doc, printer=(150.5, 150.5, 150.5))
    joined = document.connectors_of(chop)
    assert joined and all(c.Type == "Dowel" for c in joined)
    assert chop.ConnectorType == "Auto"               # what the user chose stays recorded
    assert all(p.FitsPrinter for p in document.pieces_of(chop))
    for pin in joined:
        assert_gaps(pin, 0.2, 0.3, 1.2)


def _flip():
    import FreeCAD as App
    return App.Placement(App.Vector(), App.Rotation(App.Vector(1, 0, 0), 180))


def test_a_socket_moved_next_to_the_surface_is_caught_on_the_brep(doc, App):
    from ChopperWorkbench.cad import document
    chop, _ = chop_bar(doc)
    connector = document.connectors_of(chop)[0]
    plane = connector.Cut
    # put it 4 mm from the bar's side y = 0: the socket (apothem 4.25 mm) breaks through it
    edge_point = App.Vector(plane.Placement.Base.x, 4.0, 30.0)
    placement = connector.PlanePlacement
    local = plane.Placement.inverse().multVec(edge_point)
    placement.Base = App.Vector(local.x, local.y, 0)
    connector.PlanePlacement = placement
    doc.recompute()
    issues = connector.Female.ConnectorIssues
    assert issues and connector.Label in issues[0] and "1.2 mm" in issues[0]


def test_build_drops_a_connector_the_brep_check_refuses_and_says_why(doc):
    import Part
    from ChopperWorkbench.cad import document
    from ChopperWorkbench.core import connectors
    source = doc.addObject("Part::Feature", "Bar")
    source.Shape = Part.makeBox(450, 100, 60)
    plan = bar_plan()
    components = connectors.cross_sections(
        __import__("trimesh").creation.box((450, 100, 60)).apply_translation((225, 50, 30)), plan)
    first = next(k for k, c in enumerate(components) if c.cut == 0)
    components[first].scale = 1.0
    bad = connectors.Connector(0, first, np.array([150.0, 3.0, 30.0]), np.array([1.0, 0, 0]),
                               components[first].below, components[first].above, 1.0)
    layout = connectors.Layout(components, [bad], {"sites": 0.0, "anneal": 0.0})
    chop = document.build(doc, source, plan, SearchSettings(printer=PRINTER), layout=layout,
                          joints=ConnectorSettings())
    assert not document.connectors_of(chop)
    assert all(not p.ConnectorIssues for p in document.pieces_of(chop))
    reason = dict((id(c), r) for c, r in layout.missing())[id(components[first])]
    assert "B-rep check" in reason and "1.2 mm" in reason


@pytest.mark.parametrize("mesh", [False, True])
def test_a_connector_the_pieces_refuse_is_placed_again_a_rung_down(doc, mesh):
    """Where the real piece has less room around a socket than the placement's checks saw
    (corpus shoe_rack: 0.04 mm³ of an envelope outside, a section left glued), the component
    takes the next rung of its ladder at a site clear of the others, instead of glue."""
    from ChopperWorkbench.cad import document
    found = {}

    def break_one(layout):        # the component's only connector, its socket through the side
        moved = found["moved"] = layout.connectors[0]
        found["rung"] = layout.components[moved.component].scale
        layout.connectors = [j for j in layout.connectors
                             if j is moved or j.component != moved.component]
        moved.position = np.array([moved.position[0], 3.0, 30.0])

    chop, layout = chop_bar(doc, mesh=mesh, adjust=break_one)
    moved, rung = found["moved"], found["rung"]
    assert all(not p.ConnectorIssues for p in document.pieces_of(chop))
    again = [j for j in layout.connectors if j.component == moved.component]
    assert again and moved not in layout.connectors
    assert layout.components[moved.component].scale < rung
    assert not layout.missing()
    assert len(document.connectors_of(chop)) == len(layout.connectors)


def test_mesh_pieces_get_pegs_and_sockets_as_exact_mesh_booleans(doc):
    from ChopperWorkbench.cad import document, export, meshes
    from ChopperWorkbench.core import meshcut
    chop, _ = chop_bar(doc, mesh=True)
    pieces = document.pieces_of(chop)
    assert document.connectors_of(chop)
    solids = [meshes.to_trimesh(p.Mesh) for p in pieces]
    assert all(m.is_watertight for m in solids) and not any(p.ConnectorIssues for p in pieces)
    assert sum(m.volume for m in solids) == pytest.approx(export.expected_volume(chop), rel=1e-6)
    for i, a in enumerate(solids):
        for b in solids[i + 1:]:
            common = meshcut.to_manifold(a) ^ meshcut.to_manifold(b)
            assert common.volume() < 1e-6


def test_placing_again_after_moving_a_cut_puts_the_connectors_on_its_new_section(doc, App):
    from ChopperWorkbench.cad import document
    chop, _ = chop_bar(doc)
    plane = document.planes_of(chop)[1]
    placement = plane.Placement
    placement.Base = placement.Base + App.Vector(-20, 0, 0)        # x = 300 → 280
    plane.Placement = placement
    chop.Circumradius = 4.0
    doc.recompute()
    layout = document.place_connectors(chop)
    joined = document.connectors_of(chop)
    assert len(joined) == len(layout.connectors) >= 2
    on_moved = [c for c in joined if c.Cut == plane]
    assert on_moved and all(abs(c.Placement.Base.x - 280.0) < 1e-6 for c in on_moved)
    for connector in joined:
        assert connector.Circumradius.Value <= 4.0 + 1e-9
        assert_gaps(connector, 0.2, 0.3, 1.2)
    assert not any(p.ConnectorIssues for p in document.pieces_of(chop))
    assert not layout.missing()


def chop_tube(doc, wall=4.0, mesh=False, joints=ConnectorSettings()):
    """A round tube 120 mm across, 300 mm tall, ``wall`` thick, cut at half height: a wall too
    thin for the smallest peg (6.9 mm at the defaults), which takes keys."""
    import Part
    import trimesh
    from ChopperWorkbench.cad import document, meshes, shapes
    from ChopperWorkbench.core import connectors
    from ChopperWorkbench.core.part import prepare_mesh
    solid = Part.makeCylinder(60, 300).cut(Part.makeCylinder(60 - wall, 300))
    if mesh:
        outer = trimesh.creation.cylinder(60, 300, sections=96)
        inner = trimesh.creation.cylinder(60 - wall, 302, sections=96)
        tube = trimesh.boolean.difference([outer, inner], engine="manifold")
        tube.apply_translation((0, 0, 150))
        source = doc.addObject("Mesh::Feature", "Tube")
        source.Mesh = meshes.to_freecad(tube)
        margin = 0.0
    else:
        source = doc.addObject("Part::Feature", "Tube")
        source.Shape = solid
        vertices, faces = shapes.tessellate(solid, 0.01)
        tube = trimesh.Trimesh(vertices, faces)
        margin = 0.01
    plan = Plan([Cut(0, (0.0, 0.0, 1.0), 150.0, 1, 2)], [1, 2],
                print_frames={1: np.eye(3), 2: np.eye(3)})
    layout = connectors.layout(prepare_mesh(tube.vertices, tube.faces), plan, joints,
                               printer=PRINTER, margin=margin)
    return document.build(doc, source, plan, SearchSettings(printer=PRINTER), layout=layout,
                          joints=joints), layout


def assert_key_gaps(connector, side, bottom, wider=0.0):
    """Gaps as set; the groove's walls as placed, less ``wider`` (a clearance raised since)."""
    from ChopperWorkbench.core import joints
    gaps = measured(connector)
    assert len(gaps["side"]) == 4
    assert gaps["side"] == pytest.approx([side] * 4, abs=0.01)
    assert gaps["bottom"] == pytest.approx(bottom, abs=0.01)
    assert gaps["wall"] >= joints.key_wall(connector.Circumradius.Value,
                                           connector.MinWall.Value) - wider - 0.01


def test_keys_join_a_thin_wall_at_the_set_clearance_and_print_on_their_cut_faces(doc):
    from ChopperWorkbench.cad import document, export, features
    chop, layout = chop_tube(doc)
    pieces, joined = document.pieces_of(chop), document.connectors_of(chop)
    assert not layout.missing() and len(joined) >= 3
    directions = []
    for connector in joined:
        assert connector.Type == "Key"
        assert_key_gaps(connector, 0.2, 0.3)
        placement = features.Connector.placement(connector)
        axis = placement.Rotation.multVec(features.Z)
        along = placement.Rotation.multVec(features.App.Vector(1, 0, 0))
        radial = features.App.Vector(placement.Base.x, placement.Base.y, 0).normalize()
        assert abs(along.dot(radial)) < 0.05                     # along the wall
        directions.append(np.array(along))
        # Printed with the cut face up, the tongue has no face looking down (but its foot), and
        # the groove's roof, printed on the cut face, is a bridge a key's width + clearances.
        for face in connector.Shape.Faces:
            normal = face.normalAt(*face.Surface.parameter(face.CenterOfMass))
            foot = abs((face.CenterOfMass - placement.Base).dot(axis)) < 1e-6
            assert foot or normal.dot(axis) > -1e-9
        assert 0.5 * connector.Circumradius.Value + 2 * connector.Clearance.Value <= 3.0
    # Keys in different directions: together they stop any sliding or turning in the plane.
    assert max(abs(a @ b) for a in directions for b in directions) == pytest.approx(1.0)
    assert min(abs(a @ b) for a in directions for b in directions) < 0.5
    for piece in pieces:
        assert piece.Shape.isValid() and len(piece.Shape.Solids) == 1 and not piece.ConnectorIssues
    assert pieces[0].Shape.common(pieces[1].Shape).Volume < 1e-6
    total = sum(p.Shape.Volume for p in pieces)          # OCC's, exact on these surfaces
    change = sum(features.Connector.volume_change(c) for c in joined)
    assert change < 0                                   # each groove is larger than its key
    assert total == pytest.approx(chop.Source.Shape.Volume + change, rel=1e-9)
    assert export.volume_check(chop, 1e-6).ok


def test_a_clearance_edit_moves_every_key(doc):
    from ChopperWorkbench.cad import document
    from ChopperWorkbench.core import joints
    chop, layout = chop_tube(doc)
    chop.Clearance, chop.DepthClearance, chop.ConnectorLength = 0.3, 0.45, 12.0
    doc.recompute()
    for connector, joint in zip(document.connectors_of(chop), layout.connectors):
        assert connector.Length.Value == pytest.approx(12.0 * joint.scale * joints.KEY_REACH)
        assert_key_gaps(connector, 0.3, 0.45, wider=0.1)
    assert all(p.Shape.isValid() for p in document.pieces_of(chop))


def test_mesh_pieces_get_keys_as_exact_mesh_booleans(doc):
    from ChopperWorkbench.cad import document, export, meshes
    from ChopperWorkbench.core import meshcut
    chop, layout = chop_tube(doc, mesh=True)
    pieces = document.pieces_of(chop)
    assert not layout.missing()
    assert {c.Type for c in document.connectors_of(chop)} == {"Key"}
    solids = [meshes.to_trimesh(p.Mesh) for p in pieces]
    assert all(m.is_watertight for m in solids) and not any(p.ConnectorIssues for p in pieces)
    assert sum(m.volume for m in solids) == pytest.approx(export.expected_volume(chop), rel=1e-6)
    assert (meshcut.to_manifold(solids[0]) ^ meshcut.to_manifold(solids[1])).volume() < 1e-6


def test_a_joint_is_measured_on_its_own_faces_beside_another_socket_and_a_notch(App):
    """joints.measure tells a socket's faces by the socket's own surface: another socket a wall
    away and a small notch of the piece beside it are the walls round it, not its sides. (Told
    by where they lie, the notch was taken for the socket's and the wall read 1.5 mm where the
    notch leaves 1.01; the corpus's chair read 13.7 mm side gaps and 0.00 mm walls.)"""
    import Part
    from ChopperWorkbench.cad import joints
    from ChopperWorkbench.core import joints as core_joints
    V = App.Vector
    size = core_joints.Size("pentagon", 5.0, 10.0, 0.2, 0.3, 0.4, 1.2)
    [peg], _, _, _ = core_joints.tools(size, "male")
    _, [socket], _, _ = core_joints.tools(size, "female")
    hole = joints.solid(socket)
    # the next socket's corner 1.5 mm from this one's flat side (a pentagon's corner is on +x)
    other = hole.copy()
    other.translate(V(-(1.5 + socket.radius + socket.apothem), 0, 0))
    notch = Part.makeBox(4, 2, 2, V(-2, 6, 0))      # 1 mm beyond the socket's corners in y
    outer = Part.makeBox(60, 60, 40, V(-30, -30, 0)).cut(hole).cut(other).cut(notch)
    inner = Part.makeBox(60, 60, 40, V(-30, -30, -40)).fuse(joints.solid(peg)).removeSplitter()
    gaps = joints.measure(inner, outer, App.Placement(), size)
    assert gaps["side"] == pytest.approx([0.2] * 5, abs=1e-6)
    assert gaps["bottom"] == pytest.approx(0.3, abs=1e-6)
    expected = min(hole.distToShape(other)[0], hole.distToShape(notch)[0])
    assert expected < 1.5 and gaps["wall"] == pytest.approx(expected, abs=1e-6)
