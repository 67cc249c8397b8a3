"""OpenSCAD in and out: .scad models chopped through the real `openscad` binary and FreeCAD's own
CSG importer, and chop.scad rendered back by OpenSCAD, its pieces measured against ours. `make
setup` installs OpenSCAD (apt), so these run in CI on both FreeCAD lanes."""

import json
import math
import os
import shutil
import subprocess

import numpy as np
import pytest

from conftest import ROOT
from test_cli import chopper, read_back

pytestmark = pytest.mark.skipif(
    shutil.which("openscad") is None,
    reason="OpenSCAD is not installed: make setup installs it where apt has it, elsewhere see "
           "https://openscad.org/downloads.html")

ENCLOSURE = os.path.join(ROOT, "samples", "enclosure.scad")
PRINTER = "200x200x200"


def render(scad, out, *defines):
    """OpenSCAD's mesh of ``scad`` (with -D ``defines``) as a trimesh."""
    import trimesh
    command = ["openscad", "-o", str(out)]
    for define in defines:
        command += ["-D", define]
    subprocess.run(command + [str(scad)], check=True, capture_output=True, timeout=600)
    return trimesh.load(str(out), force="mesh")


def rounded_box_volume(length, width, height, radius):
    return (length * width - (4 - math.pi) * radius ** 2) * height


@pytest.fixture(scope="module")
def enclosure(tmp_path_factory):
    """samples/enclosure.scad chopped at the defaults: (folder, report, stderr)."""
    out = tmp_path_factory.mktemp("scad") / "enclosure"
    code, _, stderr = chopper(ENCLOSURE, "--printer", PRINTER, "--out", out)
    assert code == 0, stderr
    with open(out / "report.json") as f:
        return out, json.load(f), stderr


def test_a_scad_of_primitives_is_chopped_as_an_exact_solid(enclosure, App):
    out, report, stderr = enclosure
    (line,) = stderr.strip().splitlines()
    assert "read as an exact solid" in line
    assert report["input"]["kind"] == "scad-csg"
    assert report["input"]["scad"]["file"] == ENCLOSURE
    # The sample's volume with true circles: OpenSCAD's own mesh (64-gons) is 1e-4 off it.
    wall, port, hole = 3, 8, 4
    exact = (rounded_box_volume(300, 120, 60, 10) - rounded_box_volume(294, 114, 57, 7)
             - 2 * math.pi * hole ** 2 * wall - math.pi * port ** 2 * wall)
    assert report["input"]["volume_mm3"] == pytest.approx(exact, rel=1e-7)
    read_back(out, App, (200.0, 200.0, 200.0), reread=False)   # not rendered again
    assert len(report["pieces"]) >= 2 and all(p["fits"] for p in report["pieces"])
    assert all((out / p["step"]).is_file() for p in report["pieces"])
    assert report["connectors"] and not report["sections_without_connector"]


def test_chop_scad_renders_every_piece_as_it_was_chopped(enclosure, tmp_path):
    out, report, _ = enclosure
    assert report["chop_scad"] == ["chop.scad"]
    for k, piece in enumerate(report["pieces"], 1):
        mesh = render(out / "chop.scad", tmp_path / f"part{k}.stl", f"part={k}")
        assert mesh.is_watertight
        assert mesh.volume == pytest.approx(piece["volume_mm3"], rel=5e-4)
    # all of them, moved apart: as many bodies as pieces, holding their volume together
    exploded = render(out / "chop.scad", tmp_path / "all.stl", "part=0", "explode=30")
    assert len(exploded.split(only_watertight=False)) == len(report["pieces"])
    assert exploded.volume == pytest.approx(sum(p["volume_mm3"] for p in report["pieces"]),
                                            rel=5e-4)


def _gap(male, female, connector):
    """The narrowest gap (mm) between a connector's peg (or key) and its socket (groove): both
    pieces cut across the connector's axis halfway up the peg, the sections measured in 2-D."""
    import trimesh
    from shapely.geometry import Point
    axis = np.array(connector["axis"])
    origin = np.array(connector["position_mm"]) + axis * connector["length_mm"] / 2
    to_plane = trimesh.geometry.plane_transform(origin, axis)

    def section(mesh):
        path = mesh.section(plane_origin=origin, plane_normal=axis)
        return path.to_2D(to_2D=to_plane, check=False)[0].polygons_full

    reach = 2 * connector["circumradius_mm"]
    peg = [p for p in section(male) if p.distance(Point(0, 0)) < reach]
    around = [p for p in section(female) if p.distance(Point(0, 0)) < reach]
    assert peg and around
    return min(p.distance(q) for p in peg for q in around)


def test_a_larger_clearance_in_chop_scad_widens_the_gap_by_the_difference(enclosure, tmp_path):
    out, report, _ = enclosure
    connector = report["connectors"][0]
    names = [p["name"] for p in report["pieces"]]
    male, female = (names.index(connector[role]) + 1 for role in ("male", "female"))
    gaps = {}
    for clearance in (0.2, 0.45):
        meshes = [render(out / "chop.scad", tmp_path / f"part{k}-{clearance}.stl", f"part={k}",
                         f"clearance={clearance}") for k in (male, female)]
        gaps[clearance] = _gap(*meshes, connector)
    assert gaps[0.2] == pytest.approx(0.2, abs=0.005)
    assert gaps[0.45] - gaps[0.2] == pytest.approx(0.25, abs=0.005)


def test_a_hull_goes_the_mesh_path_and_says_so(tmp_path, App):
    model = tmp_path / "capsule.scad"
    model.write_text("hull() { sphere(r = 20); translate([260, 0, 0]) sphere(r = 30); }\n")
    out = tmp_path / "out"
    code, _, stderr = chopper(model, "--printer", PRINTER, "--out", out)
    assert code == 0, stderr
    (line,) = [l for l in stderr.splitlines() if "OpenSCAD's mesh" in l]
    assert line.startswith("chopper: warning: ") and "hull()" in line
    report = read_back(out, App, (200.0, 200.0, 200.0), reread=False)   # not rendered again
    assert report["input"]["kind"] == "scad-mesh"
    assert report["input"]["scad"]["mesh_because"] == "it uses hull()"
    pieces = [p for p in report["pieces"] if not p.get("pin")]   # a dowel pin is a B-rep
    assert len(pieces) >= 2 and all(p["3mf"] and not p["step"] for p in pieces)


def test_a_define_chops_a_variant_and_chop_scad_keeps_it(tmp_path, App):
    out = tmp_path / "short"
    code, _, stderr = chopper(ENCLOSURE, "-D", "length=180", "-D", "wall=4", "--printer", PRINTER,
                              "--out", out, "--quiet")
    assert code == 0, stderr
    report = read_back(out, App, (200.0, 200.0, 200.0), reread=False)   # not rendered again
    assert report["input"]["bbox_mm"] == pytest.approx([180, 120, 60])
    assert report["input"]["scad"]["defines"] == {"length": "180", "wall": "4"}
    assert len(report["pieces"]) == 1          # 180 mm fits the printer: no cut
    mesh = render(out / "chop.scad", tmp_path / "short.stl", "part=1")
    assert mesh.extents == pytest.approx([180, 120, 60], abs=1e-6)


@pytest.mark.parametrize("text, wanted", [
    ("cube([300, 10, 10]);\ncube(10\n", "Parser error"),
    ("module nothing() {}\nnothing();\n", "empty"),
])
def test_a_scad_that_does_not_render_exits_2_with_openscads_error(tmp_path, text, wanted):
    model = tmp_path / "broken.scad"
    model.write_text(text)
    out = tmp_path / "out"
    code, stdout, stderr = chopper(model, "--printer", PRINTER, "--out", out)
    assert code == 2
    (line,) = stderr.strip().splitlines()
    assert line.startswith("chopper: OpenSCAD could not render") and wanted in line, line
    assert not out.exists()


def test_no_openscad_exits_2_saying_how_to_install_it(tmp_path):
    code, _, stderr = chopper(ENCLOSURE, "--openscad", tmp_path / "no-openscad", "--printer",
                              PRINTER, "--out", tmp_path / "out")
    assert code == 2
    (line,) = stderr.strip().splitlines()
    assert "was not found" in line and "apt-get install openscad" in line


def test_a_bad_define_exits_2(tmp_path):
    code, _, stderr = chopper(ENCLOSURE, "-D", "length", "--printer", PRINTER, "--out",
                              tmp_path / "out")
    assert code == 2 and "NAME=VALUE" in stderr and len(stderr.strip().splitlines()) == 1


def test_the_connectors_of_chop_scad_are_those_of_core_joints(tmp_path, App):
    """Each connector module of chop.scad rendered alone has the volume and the height of its
    core.joints Prism (a circle's being the CIRCLE_SEGMENTS-gon there and here)."""
    from ChopperWorkbench.core import joints
    from ChopperWorkbench.cad import scad_out
    r, length, chamfer, clearance, depth = 4.0, 8.0, 0.4, 0.3, 0.5
    cases = {"peg(4, 8, 0.4)": joints.peg(r, length, chamfer),
             "socket(4, 8)": joints.socket(r, length, clearance, depth),
             "key(4, 8, 0.4)": joints.key(r, length, chamfer),
             "groove(4, 8)": joints.groove(r, length, clearance, depth),
             "pin(4, 8, 0.4)": joints.pin(r, length, chamfer),
             "hole(4, 8)": joints.hole(r, length, clearance, depth)}
    head = (f"clearance = {clearance}; depth_clearance = {depth}; "
            f"pin_segments = {joints.CIRCLE_SEGMENTS};\n"
            + scad_out.LIBRARY.format(overlap=joints.OVERLAP_MM,
                                      key_half_width=joints.KEY_HALF_WIDTH, big=100))
    for k, (call, prism) in enumerate(cases.items()):
        program = tmp_path / f"tool{k}.scad"
        program.write_text(head + call + ";\n")
        mesh = render(program, tmp_path / f"tool{k}.stl")
        assert mesh.volume == pytest.approx(prism.volume(), rel=1e-5), call   # STL digits
        assert mesh.bounds[:, 2] == pytest.approx([prism.z0, prism.z1], abs=1e-5), call


def test_chop_scad_of_a_mesh_rebuilds_its_pieces_and_pins_from_the_stl_beside_it(tmp_path, App):
    import trimesh
    bar = tmp_path / "bar.stl"
    trimesh.creation.box((300, 60, 40)).export(bar)
    out = tmp_path / "out"
    code, _, stderr = chopper(bar, "--connector", "dowel", "--printer", PRINTER, "--out", out,
                              "--quiet")
    assert code == 0, stderr
    report = read_back(out, App, (200.0, 200.0, 200.0))
    assert report["chop_scad"] == ["chop.scad", "chop-source.stl"]
    pins = [p for p in report["pieces"] if p.get("pin")]
    assert pins
    for k, piece in enumerate(report["pieces"], 1):
        mesh = render(out / "chop.scad", tmp_path / f"part{k}.stl", f"part={k}")
        # a pin and its holes are 48-gons in OpenSCAD, true circles here: 0.3 % of a pin
        assert mesh.volume == pytest.approx(piece["volume_mm3"], rel=4e-3 if piece.get("pin")
                                            else 2e-4), piece["name"]


def test_an_export_of_a_document_chop_writes_chop_scad_of_its_source(enclosure, tmp_path, App):
    """The GUI's Export (cad.export.export_chop, OpenSCAD ticked) on the document the command
    line saved: chop.scad rebuilds the pieces from the source's STL."""
    from ChopperWorkbench.cad import export
    out, report, _ = enclosure
    doc = App.openDocument(str(out / "enclosure.FCStd"))
    try:
        (chop,) = [o for o in doc.Objects if getattr(getattr(o, "Proxy", None), "TYPE", "")
                   == "Chopper::Chop"]
        doc.recompute()
        paths = export.export_chop(chop, tmp_path / "export", ("stl",), scad=True)
        names = sorted(os.path.basename(p) for p in paths)
        assert {"chop.scad", "chop-source.stl"} <= set(names)
        written = json.loads((tmp_path / "export" / "report.json").read_text())
        assert written["chop_scad"] == ["chop.scad", "chop-source.stl"]
        mesh = render(tmp_path / "export" / "chop.scad", tmp_path / "part1.stl", "part=1")
        # the source's STL has 0.05 mm chords on the rounded edges
        assert mesh.volume == pytest.approx(report["pieces"][0]["volume_mm3"], rel=2e-3)
    finally:
        App.closeDocument(doc.Name)


@pytest.mark.parametrize("csg, wanted", [
    ("cube(size = [10, 10, 10], center = false);\nwobble(3) { cube(size = [1, 1, 1]); }\n",
     "cannot read 'wobble' on line 2"),
    ("linear_extrude(height = 5, center = false, convexity = 1, scale = [1, 1], $fn = 0, $fa = 12,"
     " $fs = 2) { projection(cut = false, convexity = 0) { cube(size = [10, 10, 10], "
     "center = false); } }\n", "no exact form of projection"),
])
def test_the_csg_importer_refuses_what_it_cannot_make_exact(tmp_path, App, csg, wanted):
    """FreeCAD's importer skips a node its grammar lacks and leaves a placeholder where it has
    no exact form, without a word: both are caught (and the model then goes the mesh path)."""
    from ChopperWorkbench.cad import openscad, shapes
    path = tmp_path / "model.csg"
    path.write_text(csg)
    with pytest.raises(shapes.ShapeError, match=wanted):
        openscad.import_csg(str(path), 120)


def test_a_scad_that_uses_a_library_is_rebuilt_from_openscads_mesh_of_it(tmp_path, App):
    """`use <lib.scad>` is allowed only at a file's top level, so chop.scad cannot include such
    a model inside a module: it imports OpenSCAD's mesh of it, written beside it."""
    (tmp_path / "lib.scad").write_text("module bar(l) { cube([l, 50, 40]); }\n")
    model = tmp_path / "bar.scad"
    model.write_text("// a bar from a library (not `use <other.scad>`: a comment)\n"
                     "use <lib.scad>\nlength = 300;\nbar(length);\n")
    out = tmp_path / "out"
    code, _, stderr = chopper(model, "-D", "length=320", "--printer", PRINTER, "--out", out,
                              "--quiet")
    assert code == 0, stderr
    report = read_back(out, App, (200.0, 200.0, 200.0), reread=False)   # not rendered again
    assert report["input"]["kind"] == "scad-csg" and report["input"]["bbox_mm"][0] == 320
    assert report["chop_scad"] == ["chop.scad", "chop-model.stl"]
    text = (out / "chop.scad").read_text()
    assert 'import("chop-model.stl"' in text and "include <" not in text
    for k, piece in enumerate(report["pieces"], 1):
        mesh = render(out / "chop.scad", tmp_path / f"part{k}.stl", f"part={k}")
        assert mesh.volume == pytest.approx(piece["volume_mm3"], rel=1e-5)


def test_each_solid_of_a_scad_gets_a_chop_scad_of_its_own(tmp_path, App):
    """Two separate bars in one .scad are chopped one by one; each folder's chop.scad rebuilds
    its pieces from that solid alone (the whole model in its cells would bring bits of the
    other bar)."""
    model = tmp_path / "two.scad"
    model.write_text("cube([250, 40, 40]);\ntranslate([0, 100, 0]) cube([250, 40, 40]);\n")
    out = tmp_path / "out"
    code, _, stderr = chopper(model, "--printer", PRINTER, "--out", out, "--quiet")
    assert code == 0, stderr
    index = json.loads((out / "report.json").read_text())
    assert index["input"]["kind"] == "scad-csg" and index["input"]["solids"] == 2
    for solid in index["solids"]:
        folder = out / solid["folder"]
        report = json.loads((folder / "report.json").read_text())
        assert report["chop_scad"] == ["chop.scad", "chop-source.stl"]
        mesh = render(folder / "chop.scad", tmp_path / f"{solid['folder']}.stl", "part=1")
        assert mesh.volume == pytest.approx(report["pieces"][0]["volume_mm3"], rel=1e-6)
