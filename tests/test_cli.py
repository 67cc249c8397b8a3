"""`chopper chop` as a user runs it: a real process, real files written and read back."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, model_case
from tools import verify


def chopper(*args, cwd=None):
    """Run the command line; returns (exit code, stdout, stderr)."""
    run = subprocess.run([sys.executable, "-m", "ChopperWorkbench.cli", "chop", *map(str, args)],
                         capture_output=True, text=True, cwd=cwd or ROOT, timeout=900)
    return run.returncode, run.stdout, run.stderr


def read_back(out, App, printer, reread=True):
    """Check the output folder independently of the run (tools/verify.py: every piece reads back
    valid and closed, fits the printer in its reported rotation, none overlap, the input read
    again less the pieces is only joints' gaps and labels, the volumes add up); ``reread``: the
    input is one verify reads again itself (False: one it cannot, None: either). Returns the
    report."""
    notes = []
    report, problems = verify.check_folder(out, notes)
    assert not problems, problems
    if reread is not None:
        assert not notes if reread else notes, notes
    assert report["printer_mm"] == list(printer)
    assert set(report["timings_s"]) >= {"search", "cad", "export", "total"}
    return report


def thin_plate(tmp_path):
    """An STL of a 320 × 60 × 2 mm plate: thinner than the thinnest key (2.2 mm at the defaults)."""
    import trimesh
    path = tmp_path / "plate.stl"
    trimesh.creation.box((320, 60, 2)).export(path)
    return str(path)


def test_verbose_shows_the_library_debug_lines_and_quiet_does_not(tmp_path):
    """--verbose: the library's loggers' debug detail on stderr; --quiet and the default: none."""
    import trimesh
    box = tmp_path / "box.stl"
    trimesh.creation.box((150, 40, 40)).export(box)            # one cut on a 100 mm printer
    quick = (box, "--printer", "100x100x100", "--connector", "none", "--no-labels",
             "--beam-width", "1")
    code, _, verbose = chopper(*quick, "--out", tmp_path / "verbose", "--verbose")
    assert code == 0, verbose
    assert "chopper: debug core.search: plan: 1 cuts, 2 parts" in verbose
    assert "chopper: debug cad.export: Piece 1: wrote Piece_1.3mf, Piece_1.stl" in verbose
    for flag in ("--quiet", None):
        code, stdout, stderr = chopper(*quick, "--out", tmp_path / str(flag),
                                       *[flag] if flag else [])
        assert code == 0 and "debug" not in stderr, stderr
        assert (stdout == "") == (flag == "--quiet")


def test_allowed_missing_connectors_exit_0_with_one_warning(tmp_path, App):
    """The corpus runs (test_corpus.py) use defaults; this is the flag that accepts glue."""
    out = tmp_path / "out"
    code, stdout, stderr = chopper(thin_plate(tmp_path), "--printer", "200x200x200", "--out",
                                   out, "--allow-missing-connectors")
    assert code == 0, stderr
    assert "step 1:" in stdout                   # one progress line per beam step
    (line,) = stderr.strip().splitlines()
    assert line.startswith("chopper: warning: ") and "must be glued" in line
    report = read_back(out, App, (200.0, 200.0, 200.0))
    assert report["sections_without_connector"]


def test_glue_only_pieces_hold_exactly_the_input(tmp_path, App):
    case = model_case("Bunny-LowPoly.stl")
    out = tmp_path / "glued"
    code, _, stderr = chopper(case["path"], "--scale", case["scale"], "--printer", "200x200x200",
                              "--out", out, "--connector", "none", "--quiet")
    assert code == 0, stderr
    report = read_back(out, App, (200.0, 200.0, 200.0))   # volumes add up to the input's
    assert report["connectors"] == [] and report["sections_without_connector"] == []
    assert len(report["pieces"]) >= 2


def test_thin_model_is_chopped_glued_and_exits_2_with_the_way_out(tmp_path, App):
    """2 mm thick: no key has its walls in it. The pieces are written, complete and checked,
    the sections left for glue are listed, and the run says so in one line, exit 2."""
    out = tmp_path / "o"
    code, _, stderr = chopper(thin_plate(tmp_path), "--printer", "200x200x200", "--out", out)
    assert code == 2
    assert len(stderr.strip().splitlines()) == 1
    assert "must be glued" in stderr and "the pieces are written" in stderr
    assert "--allow-missing-connectors" in stderr and "--connector none" in stderr
    report = read_back(out, App, (200.0, 200.0, 200.0))
    assert len(report["pieces"]) >= 2 and report["sections_without_connector"]
    assert all("too thin" in s["reason"] and "2.2 mm wall" in s["reason"]
               for s in report["sections_without_connector"])


def test_a_wall_too_thin_for_a_peg_is_keyed(tmp_path, App):
    """6 mm thick (moon_wrench at 3×): no 2 mm peg has its 1.2 mm walls in it; keys join it."""
    case = model_case("moon_wrench.stl")
    out = tmp_path / "k"
    code, _, stderr = chopper(case["path"], "--scale", case["scale"], "--printer", "200x200x200",
                              "--out", out, "--quiet", "--step")
    assert code == 0, stderr
    report = read_back(out, App, (200.0, 200.0, 200.0))
    assert report["connectors"] and not report["sections_without_connector"]
    assert {c["type"] for c in report["connectors"]} == {"key"}
    assert all(c["width_mm"] == pytest.approx(0.5 * c["circumradius_mm"])
               for c in report["connectors"])
    # verify measures each key's gap on the STEP pieces (--step: of the mesh pieces too): a
    # report that claims another clearance than the pieces have is caught
    import json
    path = out / "report.json"
    claimed = json.loads(path.read_text())
    claimed["connectors"][0]["clearance_mm"] = 0.35
    path.write_text(json.dumps(claimed))
    _, problems = verify.check_folder(out)
    (problem,) = problems
    assert problem.startswith("Connector 1: ") and "0.200 mm from" in problem
    assert "0.300 mm" in problem


@pytest.mark.parametrize("suffix", [".step", ".stl"])
def test_verify_finds_material_the_pieces_lost_or_gained(suffix, tmp_path, App):
    """tools/verify.py reads the input again and takes the pieces from it: a 6 mm cube cut out
    of a piece at the bar's end (far from every cut), or stuck on there, is found, with its
    volume and thickness."""
    import Part
    import trimesh
    path = tmp_path / f"bar{suffix}"
    if suffix == ".step":
        Part.makeBox(380, 60, 60).exportStep(str(path))
    else:
        trimesh.creation.box((380, 60, 60)).apply_translation((190, 30, 30)).export(str(path))
    out = tmp_path / "out"
    code, _, stderr = chopper(path, "--printer", "200x200x200", "--out", out, "--beam-width",
                              "1", "--plane-spacing", "20", "--quiet")
    assert code == 0, stderr
    report = read_back(out, App, (200.0, 200.0, 200.0))
    assert report["connectors"]
    (end,) = [p for p in report["pieces"]          # the piece at x = 0
              if p["name"] == min(report["pieces"], key=lambda p: _x_min(out, p))["name"]]
    name = end["step"] if suffix == ".step" else end["stl"]
    files = [f for f in (end["step"], end["stl"], end.get("3mf")) if f]
    original = {f: (out / f).read_bytes() for f in files}
    for change, words in (("cut", "taken from the input"), ("fuse", "added to the input")):
        at = (0.0, 20.0, 20.0) if change == "cut" else (-6.0, 20.0, 20.0)
        if suffix == ".step":
            shape = Part.Shape()
            shape.read(str(out / name))
            lump = Part.makeBox(6, 6, 6, App.Vector(*at))
            getattr(shape, change)(lump).exportStep(str(out / name))
        else:
            mesh = trimesh.load(str(out / name), force="mesh")
            lump = trimesh.creation.box((6, 6, 6)).apply_translation(np.add(at, 3.0))
            edited = mesh.difference(lump) if change == "cut" else mesh.union(lump)
            for file in filter(None, (end["stl"], end.get("3mf"))):
                edited.export(str(out / file))
        _, problems = verify.check_folder(out)
        assert any(words in p and p.startswith("216 mm³") and "2.00 mm thick" in p
                   for p in problems), problems
        for f in files:
            (out / f).write_bytes(original[f])


def _x_min(out, entry):
    import trimesh
    return trimesh.load(str(out / entry["stl"]), force="mesh").bounds[0][0]


@pytest.mark.parametrize("suffix", [".step", ".stl"])
def test_dowel_pins_are_written_where_they_go(suffix, tmp_path, App):
    """Regression: FreeCAD 0.20's Import.export dropped the pins' placement, so every pin's STEP
    stood at the origin (tools/verify.py checks each pin's centre against its connector)."""
    import Part
    import trimesh
    path = tmp_path / f"bar{suffix}"
    if suffix == ".step":
        Part.makeBox(380, 60, 60).exportStep(str(path))
    else:
        trimesh.creation.box((380, 60, 60)).export(str(path))
    out = tmp_path / "out"
    code, _, stderr = chopper(path, "--printer", "200x200x200", "--out", out, "--connector",
                              "dowel", "--beam-width", "1", "--plane-spacing", "20", "--quiet")
    assert code == 0, stderr
    report = read_back(out, App, (200.0, 200.0, 200.0))
    pins = [p for p in report["pieces"] if p.get("pin")]
    assert len(pins) >= 2 and all(p["step"] for p in pins)


def test_model_that_fits_gives_one_piece_and_no_cuts(tmp_path, App):
    case = model_case("moon_wrench.stl")
    code, _, stderr = chopper(case["path"], "--printer", "300x300x300", "--out", tmp_path / "o",
                              "--quiet")
    assert code == 0, stderr
    report = read_back(tmp_path / "o", App, (300.0, 300.0, 300.0))
    assert len(report["pieces"]) == 1 and report["cuts"] == []


def test_fcstd_input_takes_the_labelled_solid(tmp_path, App):
    import Part
    doc = App.newDocument("TwoSolids")
    for label, length in (("Small", 50), ("Long", 300)):
        obj = doc.addObject("Part::Feature", label)
        obj.Label, obj.Shape = label, Part.makeBox(length, 40, 40)
    path = str(tmp_path / "two.FCStd")
    doc.saveAs(path)
    App.closeDocument(doc.Name)
    before = open(path, "rb").read()
    code, _, stderr = chopper(path, "--object", "Long", "--printer", "200x200x200",
                              "--out", tmp_path / "o", "--quiet")
    assert code == 0, stderr
    report = read_back(tmp_path / "o", App, (200.0, 200.0, 200.0))
    assert report["input"]["volume_mm3"] == pytest.approx(300 * 40 * 40, rel=1e-6)
    assert report["input"]["volume_method"] == "occ"       # OCC's volumes added up
    assert open(path, "rb").read() == before           # the input document is untouched
    code, _, stderr = chopper(path, "--object", "Nope", "--printer", "200x200x200",
                              "--out", tmp_path / "o2")
    assert code == 2 and "no solid labelled 'Nope'" in stderr


def _partdesign_document(App, path):
    """A document as a PartDesign user makes one: a Body in an App::Part placed at (100, 50, 0),
    padded 30 mm from a sketched 260 x 40 rectangle, with an App::Link showing it again at
    z = 200; beside them a Part::Cut whose Base, larger than the Body, it consumes."""
    import Part
    doc = App.newDocument("PartDesignUser")
    part = doc.addObject("App::Part", "Part")
    part.Placement.Base = App.Vector(100, 0, 0)
    body = doc.addObject("PartDesign::Body", "Body")
    part.addObject(body)
    body.Placement.Base = App.Vector(0, 50, 0)
    sketch = body.newObject("Sketcher::SketchObject", "Sketch")
    corners = [App.Vector(*c) for c in ((0, 0, 0), (260, 0, 0), (260, 40, 0), (0, 40, 0))]
    for a, b in zip(corners, corners[1:] + corners[:1]):
        sketch.addGeometry(Part.LineSegment(a, b))
    pad = body.newObject("PartDesign::Pad", "Pad")
    pad.Profile, pad.Length = sketch, 30
    link = doc.addObject("App::Link", "Link")
    link.LinkedObject, link.Placement.Base = body, App.Vector(0, 0, 200)
    base, tool = (doc.addObject("Part::Box", name) for name in ("BigBox", "Tool"))
    base.Length = base.Width = base.Height = 80               # 512,000 mm³, the Body 312,000
    tool.Length, tool.Width, tool.Height = 80, 80, 60          # the Cut keeps 128,000
    cut = doc.addObject("Part::Cut", "Cut")
    cut.Base, cut.Tool = base, tool
    doc.recompute()
    doc.saveAs(path)
    App.closeDocument(doc.Name)


def test_a_partdesign_body_chops_from_the_command_line_where_it_is_shown(tmp_path, App):
    """The headless FreeCAD loads PartDesign's module for the Body's features; the models are
    the Body, its Link and the Cut (not the Pad inside the Body, the App::Part holding it, nor
    the BigBox the Cut consumes, though the BigBox is the largest solid of all)."""
    import Part
    path = str(tmp_path / "body.FCStd")
    _partdesign_document(App, path)
    code, _, stderr = chopper(path, "--printer", "150x150x150", "--out", tmp_path / "o",
                              "--connector", "none", "--no-labels")
    assert code == 0, stderr
    assert "3 solid objects" in stderr and "chopping the largest, 'Body'" in stderr
    report = read_back(tmp_path / "o", App, (150.0, 150.0, 150.0))
    assert report["input"]["volume_mm3"] == pytest.approx(260 * 40 * 30, rel=1e-6)
    pieces = [Part.read(str(p)) for p in sorted((tmp_path / "o").glob("Piece_*.step"))]
    assert len(pieces) >= 2
    box = pieces[0].BoundBox
    for piece in pieces[1:]:
        box.add(piece.BoundBox)
    # where the 3D view shows the Body: the Part's and the Body's placements applied
    assert (box.XMin, box.YMin, box.ZMin) == pytest.approx((100, 50, 0), abs=1e-6)
    assert (box.XMax, box.YMax, box.ZMax) == pytest.approx((360, 90, 30), abs=1e-6)
    code, _, stderr = chopper(path, "--object", "Pad", "--printer", "150x150x150",
                              "--out", tmp_path / "pad", "--quiet")
    assert code == 0, stderr                          # a feature named by the user is chopped
    assert read_back(tmp_path / "pad", App, (150.0, 150.0, 150.0))["input"]["volume_mm3"] \
        == pytest.approx(260 * 40 * 30, rel=1e-6)


def _write(path, text):
    path.write_text(text)
    return path


OPEN_STL = """solid open
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 10 0 0
vertex 0 10 0
endloop
endfacet
endsolid open
"""


@pytest.mark.parametrize("make_input, printer, message", [
    (lambda d: d / "missing.step", "200x200x200", "not found"),
    (lambda d: _write(d / "model.xyz", "1 2 3"), "200x200x200", "unknown input type"),
    (lambda d: _write(d / "empty.step", ""), "200x200x200", "is empty"),
    (lambda d: _write(d / "open.stl", OPEN_STL), "200x200x200", "flat sheet"),
    (lambda d: _write(d / "junk.step", "ISO-10303-21;\nthis is not step\n"), "200x200x200",
     "could not read"),
    (lambda d: model_case("moon_wrench.stl")["path"], "200x0x200", "more than 0 mm"),
    (lambda d: model_case("moon_wrench.stl")["path"], "200x200", "not a printer size"),
])
def test_bad_input_gives_one_line_exit_2_and_no_output(make_input, printer, message, tmp_path):
    out = tmp_path / "out"
    code, _, stderr = chopper(make_input(tmp_path), "--printer", printer, "--out", out)
    assert code == 2, stderr
    assert message in stderr
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]   # no staging left


@pytest.mark.parametrize("suffix", [".stl", ".step"])
def test_a_piece_in_separate_bodies_is_named_never_silent(suffix, tmp_path, App):
    """An arch 270 mm high on a 200 mm printer is cut once across its legs: the piece below is
    two legs. The run says so in a warning line and the report counts its bodies."""
    import Part
    legs = [Part.makeBox(20, 60, 250, App.Vector(x, 0, 0)) for x in (0, 160)]
    arch = legs[0].fuse([legs[1], Part.makeBox(180, 60, 20, App.Vector(0, 0, 250))])
    arch = arch.removeSplitter()
    path = tmp_path / f"arch{suffix}"
    if suffix == ".step":
        arch.exportStep(str(path))
    else:
        import Mesh
        Mesh.Mesh(arch.tessellate(0.1)).write(str(path))
    out = tmp_path / "out"
    code, _, stderr = chopper(path, "--printer", "200x200x200", "--out", out, "--quiet")
    assert code == 0, stderr
    report = read_back(out, App, (200.0, 200.0, 200.0), reread=None)
    bodies = {p["name"]: p["bodies"] for p in report["pieces"] if not p.get("pin")}
    assert sorted(bodies.values()) == [1, 2], bodies
    two = next(name for name, n in bodies.items() if n == 2)
    assert f"{two} is 2 separate bodies" in stderr
    assert any(f"{two} is 2 separate bodies" in w for w in report["warnings"])


@pytest.mark.parametrize("angle", ["95", "0"])
def test_an_overhang_angle_outside_0_to_90_is_refused(angle, tmp_path):
    out = tmp_path / "out"
    code, _, stderr = chopper(model_case("moon_wrench.stl")["path"], "--printer", "200x200x200",
                              "--overhang", angle, "--out", out)
    assert code == 2 and "--overhang must be between 0 and 90 degrees" in stderr, stderr
    assert len(stderr.strip().splitlines()) == 1 and not out.exists()


def test_open_mesh_is_repaired_with_a_warning(tmp_path, App):
    import trimesh
    box = trimesh.creation.box((300, 50, 50))
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1])      # one triangle missing
    path = tmp_path / "open_box.stl"
    open_box.export(str(path))
    before = path.read_bytes()
    code, _, stderr = chopper(path, "--printer", "200x200x200", "--out", tmp_path / "o",
                              "--quiet")
    assert code == 0, stderr
    assert "repaired" in stderr and "filled 1 hole" in stderr
    report = read_back(tmp_path / "o", App, (200.0, 200.0, 200.0), reread=False)
    assert report["input"]["volume_mm3"] == pytest.approx(300 * 50 * 50, rel=1e-9)
    assert report["input"]["volume_method"] == "mesh"
    assert path.read_bytes() == before                       # the input file is untouched


def test_step_with_no_solid_is_refused(tmp_path, App):
    import Part
    face = Part.makePlane(10, 10)
    path = str(tmp_path / "face.step")
    face.exportStep(path)
    code, _, stderr = chopper(path, "--printer", "200x200x200", "--out", tmp_path / "o")
    assert code == 2 and "no solid" in stderr
    assert not (tmp_path / "o").exists()


def test_output_folder_with_files_is_refused_unless_overwrite(tmp_path, App):
    case = model_case("moon_wrench.stl")
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    code, _, stderr = chopper(case["path"], "--printer", "300x300x300", "--out", out)
    assert code == 2 and "already holds files" in stderr
    assert (out / "keep.txt").read_text() == "mine"
    code, _, stderr = chopper(case["path"], "--printer", "300x300x300", "--out", out,
                              "--overwrite", "--quiet")
    assert code == 0, stderr
    assert not (out / "keep.txt").exists() and (out / "report.json").exists()


def test_help_explains_every_option():
    code, stdout, _ = chopper("--help")
    assert code == 0
    for option in ("--printer", "--out", "--scale", "--beam-width", "--plane-spacing",
                   "--connector", "--object", "--quiet", "--overwrite"):
        assert option in stdout
