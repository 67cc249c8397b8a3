"""Print-ready output (cad.printing, core.printpose, core.plates, core.assembly_sheet): print poses
on the bed by a flat face and never on a peg, plates that load back with every piece on the bed
and apart, an assembly sheet that lists every cut."""

import json

import numpy as np
import pytest
import trimesh

from ChopperWorkbench.core import printpose
from ChopperWorkbench.core.connectors import ConnectorSettings

PRINTER = (200.0, 200.0, 200.0)


def test_a_box_cut_in_two_lies_on_its_cut_faces():
    """Halves of a 300 × 100 × 100 box: every face prints without support, and the cut face
    (smaller than the sides) is chosen."""
    for side, x0 in ((-1, 0.0), (1, 150.0)):
        half = trimesh.creation.box((150, 100, 100))
        half.apply_translation((x0 + 75, 50, 50))
        outward = np.array([1.0, 0, 0]) * -side          # the kept side's cut face looks away
        pose = printpose.best_pose(half.vertices, half.faces, PRINTER,
                                   cuts=[(outward, float(outward @ (150, 0, 0)))])
        assert pose.cut == 0 and pose.fits and pose.support_mm2 == 0
        assert np.allclose(pose.down, outward)
        assert pose.contact_mm2 == pytest.approx(100 * 100)


def arch(radius=60.0, thickness=20.0, depth=40.0):
    """A half ring standing on its two feet (z ≥ 0, the opening facing −z): under its arch every
    face hangs."""
    ring = trimesh.creation.annulus(r_min=radius, r_max=radius + thickness, height=depth,
                                    sections=96)
    half = trimesh.intersections.slice_mesh_plane(ring, (0, 1, 0), (0, 0, 0), cap=True)
    half.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    assert half.is_watertight and half.bounds[0][2] == pytest.approx(0, abs=1e-9)
    return half


def test_an_arch_gets_less_support_than_its_fitting_pose():
    piece = arch()
    tri = printpose.Triangles(piece.vertices, piece.faces)
    standing = printpose.evaluate(tri, np.eye(3))
    pose = printpose.best_pose(piece.vertices, piece.faces, PRINTER, rotations=[np.eye(3)],
                               cuts=[((0.0, 0.0, -1.0), 0.0)])
    # standing, the inside of the arch above 45° hangs: most of the half of its inner surface
    inner = np.pi * 60 * 40
    assert standing.support_mm2 > 0.4 * inner and standing.overhang_max_deg > 80
    assert pose.fits and pose.flat and pose.support_mm2 < 0.01 * standing.support_mm2
    assert pose.overhang_max_deg < 5        # on its flat side: walls and top only


def test_the_overhang_angle_decides_what_needs_support():
    """A prism whose underside leans 45° from vertical, standing on its edge line: past a 40°
    overhang angle (PrusaSlicer's stock) it needs support, the more the higher it is held; at
    50° it needs none."""
    prism = trimesh.creation.extrude_triangulation(
        np.array([[0.0, 0.0], [100.0, 100.0], [0.0, 100.0]]), np.array([[0, 1, 2]]), 50.0)
    prism.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    tri = printpose.Triangles(prism.vertices, prism.faces)
    up = np.eye(3)                              # as it stands: the 45° face looks down
    leaning = printpose.evaluate(tri, up, overhang_deg=40.0)
    assert leaning.support_mm2 == pytest.approx(100 * np.sqrt(2) * 50, rel=1e-6)
    # its centre is held 50 mm up over 100 × 50 mm seen from below
    assert leaning.support_mm3 == pytest.approx(50 * 100 * 50, rel=1e-6)
    steep = printpose.evaluate(tri, up, overhang_deg=50.0)
    assert steep.support_mm2 == 0 and steep.support_mm3 == 0


def test_a_piece_never_lies_on_its_peg():
    """The cut face is the best face to lie on, until a peg stands on it: then another face."""
    half = trimesh.creation.box((150, 100, 100))
    half.apply_translation((75, 50, 50))
    cut = [((1.0, 0, 0), 150.0)]
    free = printpose.best_pose(half.vertices, half.faces, PRINTER, cuts=cut)
    pegged = printpose.best_pose(half.vertices, half.faces, PRINTER, pegs=[(1.0, 0, 0)], cuts=cut)
    assert free.cut == 0
    assert not pegged.on_peg and pegged.down @ (1.0, 0, 0) <= 0 and pegged.flat


def test_a_piece_with_no_flat_face_gets_the_least_support_and_says_so():
    ball = trimesh.creation.icosphere(subdivisions=4, radius=50)
    pose = printpose.best_pose(ball.vertices, ball.faces, PRINTER)
    assert pose.fits and not pose.flat


def chopped(doc, joints=ConnectorSettings(), mesh=False):
    from test_joints import chop_bar
    return chop_bar(doc, joints, mesh)[0]


@pytest.mark.parametrize("mesh", [False, True], ids=["solid", "mesh"])
def test_chopped_pieces_lie_flat_never_on_a_peg(doc, mesh):
    from ChopperWorkbench.cad import features, printing
    chop = chopped(doc, mesh=mesh)
    pieces = [p for p in printing.print_poses(chop) if isinstance(p.obj.Proxy, features.Piece)]
    assert len(pieces) == 3
    pegged = 0
    for p in pieces:
        pegs = printing.peg_directions(p.obj)
        pegged += len(pegs)
        # a socket's bottom hangs in any pose; no pose hangs less than the chosen one
        assert p.pose.fits and p.pose.flat and p.pose.support_mm2 <= p.plain.support_mm2 + 1e-6
        assert not (pegs @ p.pose.down > 0.1).any()
        if not mesh:
            assert p.bed_face.startswith("Face")
    assert pegged > 0


def test_export_writes_plates_and_an_assembly_sheet(doc, tmp_path):
    """Pieces and dowel pins on plates: each plate loads back, every object is inside the bed,
    above it, and clear of the others; the sheet lists every cut and numbers every piece."""
    from xml.etree import ElementTree
    from ChopperWorkbench.cad import document, export, features
    from ChopperWorkbench.core import meshcut
    chop = chopped(doc, ConnectorSettings(kind="dowel"))
    folder = tmp_path / "out"
    export.export_chop(chop, folder, formats=("stl",))
    report = json.loads((folder / "report.json").read_text())
    bed = features.Chop.printer(chop)[:2]
    placed = []
    for plate in report["plates"]["plates"]:
        objects = meshcut.read_3mf(folder / "plates" / plate["3mf"])
        assert sorted(objects) == sorted(plate["pieces"])
        boxes = [m.bounds for m in objects.values()]
        for low, high in boxes:
            assert np.all(low[:2] >= -1e-6) and np.all(high[:2] <= bed + 1e-6)
            assert low[2] == pytest.approx(0, abs=1e-6)
        for i in range(len(boxes)):
            for j in range(i):
                a, b = boxes[i], boxes[j]
                apart = (a[0][:2] >= b[1][:2] - 1e-6) | (b[0][:2] >= a[1][:2] - 1e-6)
                assert apart.any(), f"{plate['pieces'][i]} overlaps {plate['pieces'][j]}"
        stl = trimesh.load(folder / "plates" / plate["stl"])
        assert stl.volume == pytest.approx(sum(m.volume for m in objects.values()), rel=1e-9)
        placed += plate["pieces"]
    pins = [c.Label for c in document.connectors_of(chop) if c.Type == "Dowel"]
    assert pins and sorted(placed) == sorted([p.Label for p in document.pieces_of(chop)] + pins)
    # the print list: each object once, on its plate, as high as its pose, its volume
    import csv
    with open(folder / report["print_list"], newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["object"] for r in rows] == [n for p in report["plates"]["plates"]
                                           for n in p["pieces"]]
    entry = {p["name"]: p for p in report["pieces"]}
    plate_of = {n: p["plate"] for p in report["plates"]["plates"] for n in p["pieces"]}
    for row in rows:
        assert int(row["plate"]) == plate_of[row["object"]]
        pose = entry[row["object"]]["print_pose"]
        assert float(row["height_mm"]) == pytest.approx(pose["extents_mm"][2], abs=0.06)
        assert float(row["volume_cm3"]) == pytest.approx(
            entry[row["object"]]["volume_mm3"] / 1000, abs=0.006)
    # every piece has a print pose in the report, and the support of the plain pose beside it
    for piece in report["pieces"]:
        pose = piece["print_pose"]
        assert pose["fits"] and np.allclose(np.array(pose["rotation"]) @ np.array(
            pose["rotation"]).T, np.eye(3), atol=1e-9)
    assert report["print"]["support_area_mm2"] <= report["print"]["plain_pose_support_area_mm2"]
    svg = ElementTree.parse(folder / "assembly.svg").getroot()
    numbers = sorted(int(t.text) for t in svg.iter("{http://www.w3.org/2000/svg}text")
                     if (t.text or "").strip().isdigit())
    assert numbers == list(range(1, len(document.pieces_of(chop)) + 1))
    html = (folder / "assembly.html").read_text()
    steps = report["assembly"]["steps"]
    assert [s["cut"] for s in steps] == [p.Label for p in reversed(document.planes_of(chop))]
    assert [s["joins"] for s in steps] == [["2", "3"], ["1", "2"]]     # last cut first
    assert "<td>2 + 3</td>" in html and "<td>1 + 2</td>" in html
    for step in steps:
        assert step["cut"] in html and sum(step["connectors"].values()) > 0


def test_the_plates_slice_in_prusaslicer_with_and_without_supports(doc, tmp_path):
    """The judge a person at a printer uses (bench/slicer.py: PrusaSlicer's CLI with its stock
    PLA profile): every plate slices; it slices without supports too (each piece sits on the
    bed by a face), and with supports on, the slicer adds next to none (pegs and sockets lie
    where a slicer needs no support for them); the filament covers the pieces' walls."""
    from bench import slicer
    from ChopperWorkbench.cad import document, export, features
    reason = slicer.available()
    if reason:
        pytest.skip(reason)
    chop = chopped(doc)
    folder = tmp_path / "out"
    export.export_chop(chop, folder, formats=("stl",))
    report = json.loads((folder / "report.json").read_text())
    printer = features.Chop.printer(chop)
    filament_mm3, support_m, total_m = 0.0, 0.0, 0.0
    for plate in report["plates"]["plates"]:
        path = str(folder / "plates" / plate["3mf"])
        sliced = slicer.slice_plate(path, printer)
        slicer.slice_plate(path, printer, supports=False)       # raises if a piece hangs
        support_m += sliced["support_m"]
        total_m += sliced["filament_m"]
        filament_mm3 += sliced["filament_m"] * 1000 * np.pi * 1.75 ** 2 / 4
    volume = sum(p.Shape.Volume for p in document.pieces_of(chop))
    assert 0.15 * volume < filament_mm3 < 1.2 * volume
    assert support_m / total_m < 0.02, f"{100 * support_m / total_m:.1f} % support"


def test_every_piece_is_labelled_on_its_cut_faces_clear_of_its_connectors(doc):
    """The bar's pieces carry "1→2", "2→1" and "2→3", "3→2": each label is the volume it says
    it takes out of its piece, 0.6 mm deep, MinWall clear of every connector; switching Labels
    off gives the unlabelled pieces back."""
    from ChopperWorkbench.cad import document
    chop = chopped(doc)
    pieces = document.pieces_of(chop)
    notes = [[n.split(": ", 1)[1].split("'")[1] for n in p.LabelNotes] for p in pieces]
    assert notes == [["1→2"], ["2→1", "2→3"], ["3→2"]]
    assert not any("skipped" in n for p in pieces for n in p.LabelNotes)
    labelled = {p.Name: (p.Shape.copy(), p.LabelVolume) for p in pieces}
    chop.Labels = False
    doc.recompute()
    wall = chop.MinWall.Value
    for p in pieces:
        shape, volume = labelled[p.Name]
        assert p.LabelVolume == 0 and volume > 5 * 5 * 0.6 * len(p.Cuts) * 0.3
        removed = p.Shape.cut(shape)
        assert removed.Volume == pytest.approx(volume, rel=1e-6)
        assert p.Shape.Volume - shape.Volume == pytest.approx(volume, rel=1e-6)
        # the cuts are x = 150, 300: every glyph is 0.6 mm deep along x, on a cut face
        assert all(g.BoundBox.XLength == pytest.approx(0.6, abs=1e-6) for g in removed.Solids)
        assert {round(g.BoundBox.XMin, 6) for g in removed.Solids} <= {149.4, 150, 299.4, 300}
        for c in p.Connectors:
            assert removed.distToShape(c.Shape)[0] >= wall - 1e-6, c.Label
    chop.Labels = True
    doc.recompute()
    assert [p.LabelVolume for p in pieces] == pytest.approx(
        [labelled[p.Name][1] for p in pieces], rel=1e-9)


def test_a_face_without_room_gets_no_label_and_says_why(doc):
    """A 12 mm-square rod cut in two: no 5 mm label fits beside its peg with MinWall: the
    pieces are whole, the notes say why, the chop goes on."""
    import Part
    import trimesh
    from ChopperWorkbench.cad import document
    from ChopperWorkbench.core import connectors
    from ChopperWorkbench.core.part import prepare_mesh
    from ChopperWorkbench.core.plan import Plan
    from ChopperWorkbench.core.search import SearchSettings
    from test_joints import bar_plan
    rod = doc.addObject("Part::Feature", "Rod")
    rod.Shape = Part.makeBox(450, 12, 12)
    mesh = trimesh.creation.box((450, 12, 12))
    mesh.apply_translation((225, 6, 6))
    plan = bar_plan()
    joints = ConnectorSettings(kind="dowel")
    layout = connectors.layout(prepare_mesh(mesh.vertices, mesh.faces), plan, joints,
                               printer=PRINTER)
    chop = document.build(doc, rod, plan, SearchSettings(printer=PRINTER), layout=layout,
                          joints=joints)
    pieces = document.pieces_of(chop)
    assert isinstance(plan, Plan) and len(pieces) == 3
    assert all("skipped: no room" in n for p in pieces for n in p.LabelNotes)
    assert all(p.LabelVolume == 0 for p in pieces)


def test_mesh_pieces_are_labelled_too(doc):
    from ChopperWorkbench.cad import document, export
    chop = chopped(doc, mesh=True)
    pieces = document.pieces_of(chop)
    labelled = [export.piece_volume(p) for p in pieces]
    taken = [p.LabelVolume for p in pieces]
    notes = [[n.split(": ", 1)[1].split("'")[1] for n in p.LabelNotes] for p in pieces]
    assert notes == [["1→2"], ["2→1", "2→3"], ["3→2"]] and all(v > 0 for v in taken)
    assert export.volume_check(chop).ok
    chop.Labels = False
    doc.recompute()
    # two runs of manifold3d's booleans on a 900 cm³ piece agree to ~1e-9 of it
    assert [export.piece_volume(p) - v for p, v in zip(pieces, labelled)] == pytest.approx(
        taken, abs=1e-8 * max(labelled))


def test_a_label_needs_min_wall_of_material_behind_it(App):
    """A box whose cut face (x = 100) has a hollow 1 mm behind it: a label 0.6 mm deep there would
    leave 0.4 mm; solid_behind says no, and yes on the same box without the hollow."""
    import Part
    from ChopperWorkbench.cad import labels
    block = Part.makeBox(100, 60, 40)
    hollow = block.cut(Part.makeBox(1.0, 56, 36, App.Vector(98.0, 2, 2)))
    region = labels.cut_face_region(block, (1, 0, 0), 100.0)
    outline, _ = labels.place(region, [], "12", 1.2)
    assert labels.solid_behind(block, (1, 0, 0), 100.0, outline, 0.6, 1.2)
    assert not labels.solid_behind(hollow, (1, 0, 0), 100.0, outline, 0.6, 1.2)
    assert labels.solid_behind(hollow, (1, 0, 0), 100.0, outline, 0.6, 0.3)   # 0.4 mm is left
