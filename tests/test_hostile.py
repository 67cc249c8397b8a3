"""Hostile and broken input to `chopper chop` (issue 6): a real process each time.

Every refusal must be exactly one line on stderr, "chopper: <what is wrong>; <what to do>", no
traceback, exit 2 (bad input, or an output folder or disk that cannot take the pieces), no
output folder and no hidden staging folder (".<name>.*", see export.staged_folder) left behind,
and the input file byte for byte as it was. Models are tiny and the search fast (beam 1, 20 mm
spacing, one worker)."""

import json
import os
import resource
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, coil, model_case
from test_cli import chopper, read_back

FAST = ("--beam-width", "1", "--plane-spacing", "20", "--workers", "1")
PRINTER = ("--printer", "200x200x200")


# ---------------------------------------------------------------------------------------------
# Helpers

def left_behind(out):
    """What a run left at --out: the folder itself, and any staging folder beside it."""
    out = os.fspath(out)
    parent, name = os.path.split(out)
    found = [out] if os.path.lexists(out) else []
    if os.path.isdir(parent):
        found += [os.path.join(parent, n) for n in os.listdir(parent) if n.startswith(f".{name}.")]
    return found


def run(path, out, *args):
    """Run `chopper chop path --out out ...`, checking the input's bytes did not change."""
    before = open(path, "rb").read() if os.path.isfile(path) else None
    code, stdout, stderr = chopper(path, "--out", out, *args)
    if before is not None:
        assert open(path, "rb").read() == before, "the input file was modified"
    return code, stdout, stderr


def assert_refused(result, out, *words):
    """Exit 2 (bad input or settings, or an output folder that cannot take the pieces) with one
    clear line on stderr naming the problem and what to do; nothing written."""
    got, _, stderr = result
    assert got == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    line = lines[0]
    assert line.startswith("chopper: ") and "Traceback" not in stderr
    assert "; " in line, f"no advice in: {line}"       # "<what is wrong>; <what to do>"
    for word in words:
        assert word in line, f"{word!r} not in: {line}"
    assert not left_behind(out), left_behind(out)
    return line


def assert_chopped(result, out, App, pieces=None, reread=True):
    """Exit 0, no staging folder left, and the pieces read back valid, fitting and holding the
    input's material (test_cli.read_back; ``reread`` False: an input verify cannot read again,
    e.g. a mesh the chop repaired); returns (report, stderr)."""
    code, _, stderr = result
    assert code == 0, stderr
    assert "Traceback" not in stderr
    assert not left_behind(out)[1:], "a staging folder was left beside the output"
    report = read_back(out, App, (200.0, 200.0, 200.0), reread)
    if pieces is not None:
        assert len(report["pieces"]) == pieces
    return report, stderr


def warnings_of(stderr):
    return [line for line in stderr.splitlines() if line.startswith("chopper: warning: ")]


def box_stl(path, extents=(300, 40, 40), offset=(0, 0, 0), extra=None):
    import trimesh
    mesh = trimesh.creation.box(extents)
    mesh.apply_translation(np.asarray(offset, float) + np.asarray(extents) / 2)
    if extra is not None:
        mesh = extra(mesh)
    mesh.export(str(path))
    return path


def ascii_stl(path, triangles):
    lines = ["solid t"]
    for triangle in triangles:
        lines += ["facet normal 0 0 0", "outer loop",
                  *(f"vertex {' '.join(str(v) for v in p)}" for p in triangle),
                  "endloop", "endfacet"]
    path.write_text("\n".join(lines + ["endsolid t", ""]))
    return path


# ---------------------------------------------------------------------------------------------
# Files that are not models

def test_nonexistent_input(tmp_path):
    out = tmp_path / "out"
    line = assert_refused(run(tmp_path / "nope.step", out, *PRINTER), out, "not found")
    assert "nope.step" in line


def test_directory_as_input(tmp_path):
    folder = tmp_path / "model.step"
    folder.mkdir()
    out = tmp_path / "out"
    assert_refused(run(folder, out, *PRINTER), out, "is a folder")


def test_pipe_as_input(tmp_path):
    pipe = tmp_path / "model.stl"
    os.mkfifo(pipe)                 # reading it would block: it must not be opened
    out = tmp_path / "out"
    assert_refused(run(pipe, out, *PRINTER), out, "not a regular file")


@pytest.mark.parametrize("option, value, message", [
    ("--printer", "nanx200x200", "more than 0 mm"),
    ("--printer", "200xinfx200", "more than 0 mm"),
    ("--scale", "nan", "--scale nan is not a number"),
    ("--clearance", "nan", "--clearance nan is not a number"),
    ("--density", "inf", "--density inf is not a number"),
])
def test_settings_that_are_not_numbers(option, value, message, small_box, tmp_path):
    out = tmp_path / "out"
    printer = () if option == "--printer" else PRINTER
    assert_refused(run(small_box, out, *printer, option, value), out, message)


def test_unknown_extension(tmp_path):
    path = tmp_path / "model.xyz"
    path.write_text("1 2 3\n")
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "unknown input type '.xyz'", ".step", ".stl")


@pytest.mark.parametrize("name", ["empty.step", "empty.stl"])
def test_empty_file(name, tmp_path):
    path = tmp_path / name
    path.write_bytes(b"")
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "is empty", "re-export")


def test_truncated_step(tmp_path):
    data = open(model_case("trimesh_featuretype.step")["path"], "rb").read()
    path = tmp_path / "half.step"
    path.write_bytes(data[:len(data) // 2])
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "half.step", "cut short",
                   "export or download it again")


def test_corrupt_step(tmp_path):
    path = tmp_path / "noise.step"
    path.write_bytes(np.random.default_rng(6).bytes(4000))
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "could not read", "noise.step")


# ---------------------------------------------------------------------------------------------
# CAD files that are not (one) solid

def test_step_with_only_a_face(tmp_path, App):
    import Part
    path = tmp_path / "face.step"
    Part.makePlane(100, 100).exportStep(str(path))
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "no solid", "closed solid")


def test_step_open_shell(tmp_path, App):
    import Part
    box = Part.makeBox(300, 40, 40)
    shell = Part.Shell(box.Faces[:-1])          # a box with its top face removed
    assert not shell.isClosed()
    path = tmp_path / "open_shell.step"
    shell.exportStep(str(path))
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "no solid", "closed solid")


@pytest.mark.parametrize("top, words", [
    (100, ("encloses no volume", "2 self-intersecting faces")),     # the halves cancel
    (30, ("cannot be closed", "2 self-intersecting faces")),
])
def test_step_with_a_face_crossing_itself(top, words, tmp_path, App):
    """A prism on a bow tie: OCC's validity check passes it once read from STEP, its
    argument check finds the faces crossing themselves, and its tessellation is not closed."""
    import Part
    corners = [(0, 0), (100, 0), (0, 50), (top, 50), (0, 0)]
    bow_tie = Part.Face(Part.makePolygon([App.Vector(x, y, 0) for x, y in corners]))
    path = tmp_path / "bow_tie.step"
    bow_tie.extrude(App.Vector(0, 0, 20)).exportStep(str(path))
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER, *FAST), out, *words, "Part > Check geometry")


def test_step_assembly_is_chopped_where_its_nested_placements_put_it(tmp_path, App):
    """A bar in a placed App::Part in another, in a third: STEP keeps each placement as a
    transform of the assembly; the pieces are where FreeCAD shows the bar."""
    import Import
    import Part
    doc = App.newDocument("Nested")
    try:
        root, outer, inner = (doc.addObject("App::Part", n) for n in ("Root", "Outer", "Inner"))
        outer.Placement = App.Placement(App.Vector(100, 0, 0), App.Rotation(App.Vector(0, 0, 1),
                                                                           90))
        inner.Placement = App.Placement(App.Vector(0, 50, 10), App.Rotation())
        bar = doc.addObject("Part::Box", "Bar")
        bar.Length, bar.Width, bar.Height = 300, 40, 30
        root.addObject(outer)
        outer.addObject(inner)
        inner.addObject(bar)
        doc.recompute()
        shown = Part.getShape(bar).copy()
        shown.Placement = bar.getGlobalPlacement()
        path = tmp_path / "assembly.step"
        Import.export([root], str(path))
    finally:
        App.closeDocument(doc.Name)
    out = tmp_path / "out"
    report, _ = assert_chopped(run(path, out, *PRINTER, *FAST, "--quiet"), out, App)
    assert len(report["pieces"]) == 2
    box = App.BoundBox()
    for piece in report["pieces"]:
        shape = Part.Shape()
        shape.read(str(out / piece["step"]))
        box.add(shape.BoundBox)
    wanted = shown.BoundBox           # x 10…50, y 0…300: turned and moved twice
    assert (wanted.XMin, wanted.YLength) == pytest.approx((10, 300), abs=1e-6)
    assert [box.XMin, box.YMin, box.ZMin, box.XMax, box.YMax, box.ZMax] == pytest.approx(
        [wanted.XMin, wanted.YMin, wanted.ZMin, wanted.XMax, wanted.YMax, wanted.ZMax],
        abs=1e-6)


def test_step_in_inches_is_read_in_millimetres(tmp_path, App):
    """A STEP file whose length unit is the inch: OCC's reader gives millimetres, and the
    chop is made at that size (10 x 2 x 2 in: 254 mm long, two pieces)."""
    import Part
    path = tmp_path / "inches.step"
    Part.makeBox(10, 2, 2).exportStep(str(path))
    text = path.read_text()
    millimetre = "( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) )"
    assert millimetre in text
    text = text.replace(millimetre, "( CONVERSION_BASED_UNIT('INCH',#9000) LENGTH_UNIT() "
                                    "NAMED_UNIT(#9001) )", 1)
    end = text.rindex("ENDSEC;")
    path.write_text(text[:end] + "#9000 = LENGTH_MEASURE_WITH_UNIT(LENGTH_MEASURE(25.4),#9002);\n"
                    "#9001 = DIMENSIONAL_EXPONENTS(1.,0.,0.,0.,0.,0.,0.);\n"
                    f"#9002 = {millimetre};\n" + text[end:])
    out = tmp_path / "out"
    report, _ = assert_chopped(run(path, out, *PRINTER, *FAST, "--quiet"), out, App, pieces=2)
    assert report["input"]["bbox_mm"] == pytest.approx([254, 50.8, 50.8], rel=1e-9)
    assert report["input"]["volume_mm3"] == pytest.approx(10 * 2 * 2 * 25.4 ** 3, rel=1e-9)


def test_fcstd_with_no_solid(tmp_path, App):
    import Part
    doc = App.newDocument("NoSolid")
    doc.addObject("Part::Feature", "Sheet").Shape = Part.makePlane(100, 100)
    path = tmp_path / "sheet.FCStd"
    doc.saveAs(str(path))
    App.closeDocument(doc.Name)
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "no solid")


def two_solids(tmp_path, App):
    """A STEP file with a 300 mm bar (needs a cut) and a 100 mm bar beside it (fits)."""
    import Part
    second = Part.makeBox(100, 40, 40)
    second.translate(App.Vector(0, 100, 0))
    path = tmp_path / "two.step"
    Part.makeCompound([Part.makeBox(300, 40, 40), second]).exportStep(str(path))
    return path


def test_compound_of_two_solids_is_chopped_solid_by_solid(tmp_path, App):
    """Each solid is chopped on its own into a folder of its own (no piece holds bits of both),
    and the top report indexes them."""
    path = two_solids(tmp_path, App)
    out = tmp_path / "out"
    code, stdout, stderr = run(path, out, *PRINTER, *FAST)
    assert code == 0, stderr
    assert "2 separate solids" in stdout
    with open(out / "report.json") as f:
        index = json.load(f)
    assert index["input"]["solids"] == 2
    assert index["input"]["volume_mm3"] == pytest.approx(400 * 40 * 40, rel=1e-6)
    first, second = index["solids"]
    assert (first["folder"], second["folder"]) == ("two-solid1", "two-solid2")
    reports = [read_back(out / s["folder"], App, (200.0, 200.0, 200.0)) for s in index["solids"]]
    assert [r["input"]["volume_mm3"] for r in reports] == pytest.approx(
        [300 * 40 * 40, 100 * 40 * 40], rel=1e-6)
    assert len(reports[0]["pieces"]) >= 2 and len(reports[1]["pieces"]) == 1
    assert first["pieces"] == [f"two-solid1/{p['name']}" for p in reports[0]["pieces"]]
    assert not left_behind(out)[1:]


def test_one_solid_of_a_compound_is_chosen_with_solid(tmp_path, App):
    path = two_solids(tmp_path, App)
    out = tmp_path / "out"
    report, stderr = assert_chopped(run(path, out, *PRINTER, *FAST, "--solid", "2", "--quiet"),
                                    out, App, pieces=1)
    assert report["input"]["volume_mm3"] == pytest.approx(100 * 40 * 40, rel=1e-6)
    assert any("chopping solid 2 of the 2" in w for w in warnings_of(stderr)), stderr
    assert_refused(run(path, tmp_path / "bad", *PRINTER, *FAST, "--solid", "3"),
                   tmp_path / "bad", "--solid 3", "from 1 to 2")


def test_mesh_bodies_are_chopped_one_by_one_and_a_void_stays_with_its_body(tmp_path, App):
    """Two bodies, the long one hollow: two folders, the void inside the first body's pieces."""
    import trimesh
    long = trimesh.creation.box((300, 60, 60))
    void = trimesh.creation.box((100, 20, 20))
    void.invert()
    small = trimesh.creation.box((50, 50, 50))
    small.apply_translation((0, 200, 0))
    path = tmp_path / "bodies.stl"
    trimesh.util.concatenate([long, void, small]).export(str(path))
    out = tmp_path / "out"
    code, _, stderr = run(path, out, *PRINTER, *FAST, "--quiet")
    assert code == 0, stderr
    with open(out / "report.json") as f:
        index = json.load(f)
    read_back(out, App, (200.0, 200.0, 200.0))     # the material of both, against the input
    volumes = [read_back(out / s["folder"], App, (200.0, 200.0, 200.0), reread=None)[
        "input"]["volume_mm3"] for s in index["solids"]]
    assert volumes == pytest.approx([300 * 60 * 60 - 100 * 20 * 20, 50 ** 3], rel=1e-9)


# ---------------------------------------------------------------------------------------------
# Broken meshes

def test_self_intersecting_mesh_is_united_with_a_warning(tmp_path, App):
    import trimesh
    long = trimesh.creation.box((300, 40, 40))
    tall = trimesh.creation.box((40, 40, 100))      # through the middle of the long one
    path = tmp_path / "overlap.stl"
    trimesh.util.concatenate([long, tall]).export(str(path))
    out = tmp_path / "out"
    # reread False: tools/verify.py cannot measure against two overlapping bodies with mesh
    # booleans (they give negative volumes) and says so
    report, stderr = assert_chopped(run(path, out, *PRINTER, *FAST, "--quiet"), out, App,
                                    reread=False)
    union = 300 * 40 * 40 + 40 * 40 * 60
    (warning,) = warnings_of(stderr)
    assert "united 2 overlapping bodies into 1" in warning
    assert report["input"]["volume_mm3"] == pytest.approx(union, rel=1e-9)


def test_mesh_passing_through_itself_is_chopped_as_what_it_encloses(tmp_path, App):
    """A coil whose turns overlap (conftest.coil, at 4 × its size): one surface passing through
    itself. Chopped as the solid it encloses, the overlap counted once. Before, a socket's
    check inside such an overlap read a negative volume and passed, and the piece came out no
    solid (cow.obj at the paper's settings)."""
    import trimesh
    from ChopperWorkbench.core import meshcut
    source = coil()
    source.apply_scale(4.0)
    path = tmp_path / "coil.stl"
    source.export(str(path))
    out = tmp_path / "out"
    # reread False: tools/verify.py cannot measure the material against this input (exact mesh
    # booleans with it give negative volumes) and says so
    report, stderr = assert_chopped(run(path, out, *PRINTER, *FAST, "--quiet"), out, App,
                                    reread=False)
    assert len(report["pieces"]) > 1 and report["connectors"]
    (warning,) = warnings_of(stderr)
    assert "resolved the surface passing through itself" in warning
    repaired, _ = meshcut.repair(trimesh.load(str(path), force="mesh"))
    assert report["input"]["volume_mm3"] == pytest.approx(repaired.volume, rel=1e-9)
    assert report["input"]["volume_mm3"] < source.volume - 4 ** 3 * 300


def test_mesh_passing_through_itself_in_one_plane_is_refused(tmp_path):
    """A flat-sided ring swept 1.3 times round at one height: where it overlaps itself, its top
    and bottom faces lie in the planes of the turn below's. No crossing curve splits such faces,
    so it is refused, saying where, rather than chopped wrong."""
    import shapely
    import trimesh
    t = np.linspace(0.0, 2.6 * np.pi, 90)
    path = np.column_stack([30 * np.cos(t), 30 * np.sin(t), np.zeros_like(t)])
    square = shapely.Polygon([(4, 4), (-4, 4), (-4, -4), (4, -4)])
    path_ring = trimesh.creation.sweep_polygon(square, path)
    path_ring.apply_scale(4.0)
    stl = tmp_path / "ring.stl"
    path_ring.export(str(stl))
    out = tmp_path / "out"
    assert_refused(run(stl, out, *PRINTER), out, "the surface passes through itself and",
                   " near (", "repair it first")


def test_triangles_meeting_at_one_edge_are_refused(tmp_path):
    """Three triangles sharing an edge: split there, they are three flat sheets, no solid."""
    a, b = (0, 0, 0), (0, 0, 50)
    path = ascii_stl(tmp_path / "fins.stl", [(a, b, (30, 0, 0)), (a, b, (0, 30, 0)),
                                            (a, b, (-20, -20, 0))])
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "1 non-manifold edge", "enclose no volume",
                   "repair it")


@pytest.mark.parametrize("shape", ["box with a fin", "two boxes sharing an edge"])
def test_non_manifold_edge_is_split_as_slicers_do(shape, tmp_path, App):
    """An edge shared by more than two triangles is split: a box keeps its own two faces there
    and a loose fin on it is dropped; two boxes touching along it become two solids."""
    import trimesh
    box = trimesh.creation.box((300, 40, 50))
    box.apply_translation((150, 20, 25))          # its edge x = y = 0 runs along z
    if shape == "box with a fin":
        triangles = list(box.triangles) + [((0, 0, 0), (0, 0, 50), (-20, -20, 0))]
    else:
        other = trimesh.creation.box((40, 300, 50))
        other.apply_translation((-20, -150, 25))    # touches the first along that edge only
        triangles = list(box.triangles) + list(other.triangles)
    path = ascii_stl(tmp_path / "touching.stl", triangles)
    out = tmp_path / "out"
    report, stderr = assert_chopped(run(path, out, *PRINTER, *FAST, "--quiet"), out, App,
                                    reread=False)
    warning = " ".join(warnings_of(stderr))
    assert "split 1 non-manifold edge" in warning, stderr
    if shape == "box with a fin":
        assert "removed 1 loose flat sheet" in warning
        assert report["input"]["volume_mm3"] == pytest.approx(300 * 40 * 50, rel=1e-9)
    else:
        assert [s["volume_mm3"] for s in report["solids"]] == pytest.approx(
            [300 * 40 * 50] * 2, rel=1e-9)


def test_degenerate_triangles_are_accepted(tmp_path, App):
    import trimesh
    box = trimesh.creation.box((300, 40, 40))
    vertices, faces = box.vertices.copy(), box.faces.copy()
    # Split one edge a-b at its midpoint m on one side only and close the seam with the sliver
    # (a, b, m): zero area but still closed (a T-junction, as exporters make). Add a triangle
    # with two equal corners too (it merges to a face with a repeated vertex).
    f = 0
    a, b, c = faces[f]
    m = len(vertices)
    vertices = np.vstack([vertices, (vertices[a] + vertices[b]) / 2])
    faces = np.vstack([np.delete(faces, f, axis=0), [(a, m, c), (m, b, c), (a, b, m)]])
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert mesh.is_watertight and np.isclose(mesh.area_faces, 0).sum() == 1
    triangles = list(mesh.triangles) + [np.array([vertices[a], vertices[a], vertices[c]])]
    path = ascii_stl(tmp_path / "slivers.stl", triangles)
    out = tmp_path / "out"
    report, stderr = assert_chopped(run(path, out, *PRINTER, *FAST, "--quiet"), out, App,
                                    reread=False)
    assert any("degenerate face" in w for w in warnings_of(stderr)), stderr
    assert report["input"]["volume_mm3"] == pytest.approx(300 * 40 * 40, rel=1e-9)
    assert len(report["pieces"]) == 2


@pytest.mark.parametrize("name, text", [
    ("nan.stl", "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex nan 0 0\n"
                "vertex 0 1 0\nendloop\nendfacet\nendsolid t\n"),
    ("nan.obj", "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 nan\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"),
    ("inf.obj", "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 inf\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"),
])
def test_nan_or_infinite_coordinates(name, text, tmp_path):
    path = tmp_path / name
    path.write_text(text)
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "NaN or infinite", "re-export")


def test_nan_in_binary_stl(tmp_path):
    def poison(mesh):
        vertices = mesh.vertices.copy()
        vertices[0] = np.nan
        return type(mesh)(vertices, mesh.faces, process=False)
    path = box_stl(tmp_path / "nan_binary.stl", extra=poison)
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER), out, "NaN or infinite")


# ---------------------------------------------------------------------------------------------
# Sizes and places that cannot be printed as given

@pytest.mark.parametrize("kind", ["stl", "step"])
def test_model_far_from_the_origin_is_refused(kind, tmp_path, App):
    path = tmp_path / f"far.{kind}"
    if kind == "stl":
        box_stl(path, offset=(1e7, 0, 0))            # 10 km
    else:
        import Part
        Part.makeBox(300, 40, 40, App.Vector(1e7, 0, 0)).exportStep(str(path))
    out = tmp_path / "out"
    assert_refused(run(path, out, *PRINTER, *FAST, "--connector", "none"), out,
                   "from the origin", "move it")


@pytest.mark.parametrize("kind", ["stl", "step"])
def test_model_in_metres_is_chopped_with_a_hint_to_scale(kind, tmp_path, App):
    path = tmp_path / f"metres.{kind}"
    if kind == "stl":
        box_stl(path, extents=(0.3, 0.04, 0.04))
    else:
        import Part
        Part.makeBox(0.3, 0.04, 0.04).exportStep(str(path))
    out = tmp_path / "out"
    report, stderr = assert_chopped(run(path, out, *PRINTER, *FAST, "--quiet"), out, App,
                                    pieces=1)
    (warning,) = warnings_of(stderr)
    assert "--scale 1000" in warning and "metres" in warning
    assert report["input"]["volume_mm3"] == pytest.approx(0.3 * 0.04 * 0.04, rel=1e-6)


def test_printer_smaller_than_a_connector(tmp_path):
    path = box_stl(tmp_path / "box.stl")
    out = tmp_path / "out"
    assert_refused(run(path, out, "--printer", "3x3x3", *FAST), out, "--printer",
                   "--connector none")


def test_printer_far_too_small_for_the_model(tmp_path):
    path = box_stl(tmp_path / "box.stl")
    out = tmp_path / "out"
    assert_refused(run(path, out, "--printer", "3x3x3", *FAST, "--connector", "none"), out,
                   "pieces", "--printer", "--scale")


# ---------------------------------------------------------------------------------------------
# Output folders

@pytest.fixture(scope="module")
def small_box(tmp_path_factory):
    return box_stl(tmp_path_factory.mktemp("input") / "box.stl")


@pytest.mark.parametrize("below", ["out", "deeper/out"])
def test_output_under_a_file(below, small_box, tmp_path):
    # Tests may run as root, where chmod 0o555 does not stop writes: a file as the parent is
    # refused for everyone. test_output_in_a_read_only_folder covers chmod when not root.
    blocker = tmp_path / "a_file"
    blocker.write_text("mine")
    out = blocker / below
    assert_refused(run(small_box, out, *PRINTER, *FAST), out, f"{blocker} is a file",
                   "choose another --out")
    assert blocker.read_text() == "mine" and sorted(os.listdir(tmp_path)) == ["a_file"]


def test_output_in_proc(small_box):
    out = "/proc/chopper-hostile-test/out"        # /proc takes no new folders, even from root
    assert_refused(run(small_box, out, *PRINTER, *FAST), out, "cannot make the folder",
                   "writable --out")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through chmod 0o555")
def test_output_in_a_read_only_folder(small_box, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        out = locked / "out"
        assert_refused(run(small_box, out, *PRINTER, *FAST), out, "cannot write", "--out")
    finally:
        locked.chmod(0o755)


def test_output_folder_is_created_several_levels_deep(small_box, tmp_path, App):
    out = tmp_path / "a" / "b" / "c" / "out"
    assert_chopped(run(small_box, out, *PRINTER, *FAST, "--quiet"), out, App, pieces=2)


def test_bad_input_leaves_no_created_parent_folders(tmp_path):
    path = tmp_path / "empty.stl"
    path.write_bytes(b"")
    out = tmp_path / "a" / "b" / "out"
    assert_refused(run(path, out, *PRINTER), out, "is empty")
    assert not (tmp_path / "a").exists()


def test_output_folder_with_files(small_box, tmp_path, App):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    result = run(small_box, out, *PRINTER, *FAST)
    code, _, stderr = result
    assert code == 2 and len(stderr.strip().splitlines()) == 1
    assert "already holds files" in stderr and "--overwrite" in stderr
    assert sorted(os.listdir(out)) == ["keep.txt"] and (out / "keep.txt").read_text() == "mine"
    assert not left_behind(out)[1:]
    assert_chopped(run(small_box, out, *PRINTER, *FAST, "--quiet", "--overwrite"), out, App,
                   pieces=2)
    assert not (out / "keep.txt").exists()


def test_two_runs_into_one_output_folder(small_box, tmp_path, App):
    """A run takes a lock beside its --out (.out.lock, its process id) for as long as it
    writes: a second run given that --out meanwhile is refused in one line naming the first,
    and writes nothing. A lock left by a run that was killed is taken over."""
    out = tmp_path / "out"
    lock = tmp_path / ".out.lock"
    first = subprocess.Popen(["sleep", "60"])        # stands for a live run holding the lock
    try:
        lock.write_text(str(first.pid))
        code, _, stderr = run(small_box, out, *PRINTER, *FAST)
        assert code == 2 and len(stderr.strip().splitlines()) == 1, stderr
        assert f"another chopper run (process {first.pid}) is writing" in stderr
        assert not out.exists() and lock.read_text() == str(first.pid)   # its lock, untouched
    finally:
        first.kill()
        first.wait()
    assert_chopped(run(small_box, out, *PRINTER, *FAST, "--quiet"), out, App)   # taken over
    assert not lock.exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads through chmod 0")
def test_unreadable_input(tmp_path):
    path = box_stl(tmp_path / "secret.stl")
    path.chmod(0)
    out = tmp_path / "out"
    try:
        assert_refused(chopper(path, "--out", out, *PRINTER), out, "cannot read", "readable")
    finally:
        path.chmod(0o644)


def test_output_is_a_file(small_box, tmp_path):
    out = tmp_path / "out"
    out.write_text("mine")
    code, _, stderr = run(small_box, out, *PRINTER, *FAST)
    assert code == 2 and len(stderr.strip().splitlines()) == 1
    assert "is a file" in stderr and "; " in stderr
    assert out.read_text() == "mine"


def test_overwrite_refuses_an_output_folder_holding_the_input(tmp_path):
    folder = tmp_path / "models"
    folder.mkdir()
    path = box_stl(folder / "box.stl")
    code, _, stderr = run(path, folder, *PRINTER, *FAST, "--overwrite")
    assert code == 2 and len(stderr.strip().splitlines()) == 1
    assert "is inside --out" in stderr and "choose another --out" in stderr
    assert sorted(os.listdir(folder)) == ["box.stl"]
    assert not left_behind(folder)[1:]


# ---------------------------------------------------------------------------------------------
# A disk that fills up while the pieces are written

@pytest.fixture(scope="module")
def small_step(tmp_path_factory, App):
    import Part
    path = tmp_path_factory.mktemp("input") / "box.step"
    Part.makeBox(300, 40, 40).exportStep(str(path))
    return path


def _no_bigger_files_than(limit):
    def limit_files():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)     # a write past the limit fails: EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return limit_files


@pytest.mark.parametrize("kind, limit", [
    ("stl", 3_000),       # the first piece's STL: trimesh's write fails with EFBIG
    ("stl", 10_000),      # the pieces fit; FreeCAD's saveAs stops the .FCStd there, silently
    ("step", 50_000),     # OCC's STEP writer fails: "Cannot open file", without an errno
])
def test_file_size_limit_mid_export(kind, limit, small_box, small_step, tmp_path):
    """RLIMIT_FSIZE makes every write past ``limit`` bytes fail with EFBIG, much as a full disk
    fails with ENOSPC (test_disk_full_mid_export, which needs a tmpfs mount)."""
    path = small_box if kind == "stl" else small_step
    out = tmp_path / "out"
    before = path.read_bytes()
    done = subprocess.run([sys.executable, "-m", "ChopperWorkbench.cli", "chop", str(path),
                           "--out", str(out), *PRINTER, *FAST],
                          capture_output=True, text=True, cwd=ROOT, timeout=300,
                          preexec_fn=_no_bigger_files_than(limit))
    assert path.read_bytes() == before
    assert_refused((done.returncode, done.stdout, done.stderr), out, "file too large",
                   str(out), "ulimit -f")
    assert "step 1:" in done.stdout          # it failed while writing, not before
    assert not os.listdir(tmp_path)


@pytest.fixture
def small_disk(tmp_path):
    """A 200 kB tmpfs, or skip where mounting is not allowed."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(disk)],
                             capture_output=True)
    if mounted.returncode:
        pytest.skip(f"cannot mount a tmpfs: {mounted.stderr.decode().strip()}")
    try:
        yield disk
    finally:
        if subprocess.run(["umount", str(disk)]).returncode:
            subprocess.run(["umount", "-l", str(disk)])


@pytest.fixture(scope="module")
def step_output_bytes(small_step, tmp_path_factory):
    """What the chop of small_step writes, in bytes (the installed OCC sets the STEP sizes)."""
    out = tmp_path_factory.mktemp("whole") / "out"
    code, _, stderr = run(small_step, out, *PRINTER, *FAST)
    assert code == 0, stderr
    return sum(f.stat().st_size for f in out.rglob("*") if f.is_file())


@pytest.mark.parametrize("kind", ["stl", "step"])
def test_disk_full_mid_export(kind, small_box, small_step, small_disk, request):
    # mesh pieces are small: room for them, not for the document; a chop of the STEP box:
    # room for half of what it writes
    room = 24_000 if kind == "stl" else request.getfixturevalue("step_output_bytes") // 2
    free = shutil.disk_usage(small_disk).free
    if free > room:
        with open(small_disk / "filler", "wb") as f:
            f.write(b"\0" * (free - room))
    made = os.listdir(small_disk)
    path = small_box if kind == "stl" else small_step
    out = small_disk / "out"
    result = run(path, out, *PRINTER, *FAST)
    assert_refused(result, out, "no space left", str(out), "free some space")
    assert "step 1:" in result[1]
    assert sorted(os.listdir(small_disk)) == made
