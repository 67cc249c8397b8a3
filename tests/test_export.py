"""Exporting a chop (cad.export.export_chop, write_pieces' formats and poses) headless: files read
back and measured, the print pose on the printer's bed, all-or-nothing folders."""

import json
import os

import numpy as np
import pytest

from ChopperWorkbench.core.connectors import ConnectorSettings

PRINTER = (200.0, 200.0, 200.0)


def chop_bar(doc, joints=ConnectorSettings(), mesh=False):
    """A 450 × 100 × 60 bar cut at x = 150 and x = 300 with connectors, without the search."""
    from test_joints import chop_bar as bar_and_layout
    return bar_and_layout(doc, joints, mesh)[0]


def exported(chop):
    """[(object, its file stem)]: every piece, then every dowel pin."""
    from ChopperWorkbench.cad import document, export
    objs = document.pieces_of(chop) + [c for c in document.connectors_of(chop)
                                       if c.Type == "Dowel"]
    return [(o, export.file_stem(o.Label)) for o in objs]


def read_step(path):
    import Part
    shape = Part.Shape()
    shape.read(str(path))
    return shape


def assert_on_bed(low, high, printer):
    assert np.allclose(low, 0.0, atol=1e-6), low
    assert np.all(np.asarray(high) - low <= printer + 1e-6), (high, printer)


def test_print_pose_lays_every_piece_and_pin_on_the_printer(doc, tmp_path):
    from ChopperWorkbench.cad import export, features
    from ChopperWorkbench.core import meshcut
    chop = chop_bar(doc, ConnectorSettings(kind="dowel"))
    printer = features.Chop.printer(chop)
    folder = tmp_path / "print"
    paths = export.export_chop(chop, folder, formats=("step", "3mf"), pose="print")
    objs = exported(chop)
    assert any(isinstance(o.Proxy, features.Connector) for o, _ in objs)      # pins too
    assert sorted(os.path.basename(p) for p in paths) == sorted(
        [f"{stem}.{ext}" for _, stem in objs for ext in ("step", "3mf")]
        + ["report.json", "assembly.svg", "assembly.html", "plates", "print_list.csv"])
    assert sorted(os.listdir(folder)) == sorted(os.path.basename(p) for p in paths)
    report = json.loads((folder / "report.json").read_text())
    pose_of = {p["name"]: p["print_pose"] for p in report["pieces"]}
    for obj, stem in objs:
        shape = read_step(folder / f"{stem}.step")
        box = shape.optimalBoundingBox()
        assert_on_bed((box.XMin, box.YMin, box.ZMin), (box.XMax, box.YMax, box.ZMax), printer)
        assert shape.Volume == pytest.approx(obj.Shape.Volume, rel=1e-7)   # moved, not changed
        (mesh,) = meshcut.read_3mf(folder / f"{stem}.3mf").values()
        assert_on_bed(mesh.vertices.min(axis=0), mesh.vertices.max(axis=0), printer)
        if isinstance(obj.Proxy, features.Piece):     # laid as its print pose says
            assert np.allclose(mesh.extents, pose_of[obj.Label]["extents_mm"], atol=1e-3)
    assert report["pose"] == "print" and report["formats"] == ["step", "3mf"]
    assert [p["name"] for p in report["pieces"]] == [o.Label for o, _ in objs]
    assert all(np.shape(p["print_transform"]) == (4, 4) for p in report["pieces"])


def test_assembly_pose_step_is_the_piece_and_defaults_are_unchanged(doc, tmp_path):
    from ChopperWorkbench.cad import export
    chop = chop_bar(doc)
    folder = tmp_path / "assembly"
    export.export_chop(chop, folder)
    for obj, stem in exported(chop):
        shape = read_step(folder / f"{stem}.step")
        assert shape.Volume == pytest.approx(obj.Shape.Volume, rel=1e-9)
        a, b = shape.BoundBox, obj.Shape.BoundBox
        assert np.allclose([a.XMin, a.YMin, a.ZMin, a.XMax, a.YMax, a.ZMax],
                           [b.XMin, b.YMin, b.ZMin, b.XMax, b.YMax, b.ZMax], atol=1e-6)
        assert (folder / f"{stem}.stl").stat().st_size > 0
    assert json.loads((folder / "report.json").read_text())["pose"] == "assembly"
    # write_pieces without the new arguments writes what it always did.
    plain = tmp_path / "plain"
    plain.mkdir()
    files = export.write_pieces(chop, str(plain))
    assert files == [{"name": o.Label, "step": f"{s}.step", "stl": f"{s}.stl", "3mf": None}
                     for o, s in exported(chop)]
    with pytest.raises(ValueError):
        export.write_pieces(chop, str(plain), formats=("obj",))
    # the same size as FreeCAD's own STEP export of the same shape (a labelled piece's text is
    # most of its size: glyph outlines are B-splines)
    obj, stem = exported(chop)[0]
    own = tmp_path / "freecad.step"
    obj.Shape.exportStep(str(own))
    ours = (folder / f"{stem}.step").stat().st_size
    assert abs(ours - own.stat().st_size) < 0.02 * own.stat().st_size + 2000, (ours, own)


def test_mesh_pieces_in_print_pose(doc, tmp_path):
    from ChopperWorkbench.cad import export, features
    from ChopperWorkbench.core import meshcut
    chop = chop_bar(doc, mesh=True)
    folder = tmp_path / "mesh"
    export.export_chop(chop, folder, formats=("stl", "3mf"), pose="print")
    for obj, stem in exported(chop):
        (mesh,) = meshcut.read_3mf(folder / f"{stem}.3mf").values()
        assert_on_bed(mesh.vertices.min(axis=0), mesh.vertices.max(axis=0),
                      features.Chop.printer(chop))
        assert mesh.volume == pytest.approx(export.piece_volume(obj), rel=1e-9)
        assert (folder / f"{stem}.stl").stat().st_size > 0


def test_a_folder_holding_files_is_refused_without_overwrite(doc, tmp_path):
    from ChopperWorkbench.cad import export, shapes
    chop = chop_bar(doc)
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "keep.txt").write_text("mine")
    with pytest.raises(shapes.ShapeError, match="already holds files"):
        export.export_chop(chop, folder, pose="print")
    assert os.listdir(folder) == ["keep.txt"]
    assert sorted(os.listdir(tmp_path)) == ["out"]           # no staging folder left behind
    paths = export.export_chop(chop, folder, formats=("stl",), overwrite=True)
    assert sorted(os.listdir(folder)) == sorted(os.path.basename(p) for p in paths)
    assert "keep.txt" not in os.listdir(folder)              # the folder was replaced


def test_file_names_are_safe_and_unique_within_the_folder(App):
    from ChopperWorkbench.cad import export
    assert export.unique_stems(["A/B", "A_B", "a_b", "Piece 1", "Piece_1"]) == [
        "A_B", "A_B-2", "a_b-3", "Piece_1", "Piece_1-2"]
    assert export.file_stem("NUL") == "NUL_" and export.file_stem("com1.part") == "com1.part_"
    assert export.file_stem("con tact") == "con_tact"           # not reserved: a longer name
    long = export.unique_stems(["x" * 300, "x" * 300])
    assert [len(s) for s in long] == [export.MAX_STEM, export.MAX_STEM] and long[0] != long[1]
    assert export.file_stem("../../etc") == "etc" and export.file_stem("...") == "piece"


def test_pieces_whose_labels_collide_are_written_to_files_of_their_own(doc, tmp_path):
    """Labels that map to one file name ('A/B' and 'A_B'), one Windows reserves, and a dowel
    pin: every piece gets files of its own, and the report names each piece's."""
    from ChopperWorkbench.cad import document, export
    chop = chop_bar(doc, ConnectorSettings(kind="dowel"))
    pieces = document.pieces_of(chop)
    for piece, label in zip(pieces, ("A/B", "A_B", "AUX")):
        piece.Label = label
    doc.recompute()
    export.export_chop(chop, tmp_path / "out", formats=("step",))
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    files = [p["step"] for p in report["pieces"]]
    assert files[:3] == ["A_B.step", "A_B-2.step", "AUX_.step"]
    assert len({f.lower() for f in files}) == len(files) > len(pieces)      # the pins' too
    for piece, entry in zip(pieces, report["pieces"]):
        assert entry["name"] == piece.Label
        assert read_step(tmp_path / "out" / entry["step"]).Volume == pytest.approx(
            piece.Shape.Volume, rel=1e-7)
