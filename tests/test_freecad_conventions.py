"""The Chop behaves as FreeCAD's own features do (issue 15: 1, 5, 6, 7): deleting it takes what
it made along (or keeps the pieces as plain solids) in one undo step; settings no recompute reads
touch nothing; sources are read where the 3D view shows them; piece labels count from 1 per chop
and name the STEP products; the tree's claimChildren loads no search; the preferences page has
its icon; the install hint resolves against FreeCAD's own numpy. Headless tests first, then one
FreeCAD GUI session under Xvfb for the GUI-only points."""

import json
import os
import re
import subprocess
import sys
import textwrap

import pytest

from conftest import ROOT, run_gui_script
from test_joints import bar_plan, chop_bar
from tools import freecad_gui

from ChopperWorkbench.core.connectors import ConnectorSettings
from ChopperWorkbench.core.search import SearchSettings


def chopper_objects(doc):
    return [o.Name for o in doc.Objects
            if type(getattr(o, "Proxy", None)).__module__.startswith("ChopperWorkbench")]


# -- 5: settings only the search reads ------------------------------------------------------

def test_search_only_settings_are_read_only_and_recompute_nothing(doc, App):
    from ChopperWorkbench.cad import document, features
    chop, _ = chop_bar(doc)
    pieces = document.pieces_of(chop)
    shapes_before = [p.Shape for p in pieces]
    search_only = [row for row in features.Chop.PROPERTIES if row[5] == features.SEARCH_ONLY]
    assert {r[1] for r in search_only} >= {
        "BeamWidth", "PlaneSpacing", "Upright", "AvoidSeams", "PreferSeams",
        *features.Chop.WEIGHTS.values()}
    new_values = {"App::PropertyFloat": 3.5, "App::PropertyInteger": 9,
                  "App::PropertyLength": 7.0, "App::PropertyVector": App.Vector(0, 0, 1),
                  "App::PropertyLinkSubListGlobal": [(chop.Source, ["Face1"])]}
    for kind, name, _, _, _, _ in search_only:
        assert chop.getEditorMode(name) == ["ReadOnly"], name
        assert "Chop panel" in chop.getDocumentationOfProperty(name), name
        setattr(chop, name, new_values[kind])
        assert "Touched" not in chop.State, name
    assert doc.recompute() == 0
    assert all(p.Shape.isSame(before) for p, before in zip(pieces, shapes_before))
    # Place connectors' settings stay editable, and touch nothing either.
    for name, value in (("Seed", 5), ("MinCircumradius", 1.5), ("ConnectorType", "Key")):
        assert chop.getEditorMode(name) == [], name
        setattr(chop, name, value)
    assert doc.recompute() == 0
    # The check can fail: a setting the pieces read does recompute them.
    chop.LabelDepth = 0.8
    assert doc.recompute() > 0
    assert not any(p.Shape.isSame(before) for p, before in zip(pieces, shapes_before))


def test_an_older_document_gets_the_modes_and_tooltips(doc, App, tmp_path):
    from ChopperWorkbench.cad import features
    chop, _ = chop_bar(doc)
    chop.setEditorMode("WeightPart", 0)               # as an older version left it
    chop.setPropertyStatus("WeightPart", "-Output")
    chop.setDocumentationOfProperty("WeightPart", "old tip")
    assert "Output" not in chop.getPropertyStatus("WeightPart")
    path, name = str(tmp_path / "old.FCStd"), chop.Name
    doc.saveAs(path)
    App.closeDocument(doc.Name)
    reopened = App.openDocument(path)
    try:
        chop = reopened.getObject(name)
        assert chop.getEditorMode("WeightPart") == ["ReadOnly"]
        assert features.NOTES[features.SEARCH_ONLY] in chop.getDocumentationOfProperty("WeightPart")
        chop.WeightPart = 4.0
        assert reopened.recompute() == 0
    finally:
        App.closeDocument(reopened.Name)


# -- 1: deleting a chop (the Python side; the GUI's Std_Delete is tested below) -------------

def test_remove_chop_leaves_no_orphan_and_undoes_in_one_step(doc, App):
    from ChopperWorkbench.cad import document
    doc.UndoMode = 1
    chop, _ = chop_bar(doc, ConnectorSettings(kind="dowel"))
    before = sorted(o.Name for o in doc.Objects)
    doc.openTransaction("Delete")
    document.remove_chop(chop)
    doc.commitTransaction()
    assert [o.Name for o in doc.Objects] == ["Bar"]
    doc.recompute()
    assert doc.getObject("Bar").isValid()
    doc.undo()
    assert sorted(o.Name for o in doc.Objects) == before
    chop = doc.getObject(chop.Name)
    assert len(document.pieces_of(chop)) == 3 and document.connectors_of(chop)
    for piece in document.pieces_of(chop):
        piece.touch()
    doc.recompute()
    assert all(o.isValid() for o in doc.Objects), [o.Name for o in doc.Objects if not o.isValid()]


def test_remove_chop_can_keep_the_pieces_as_plain_solids(doc, App):
    from ChopperWorkbench.cad import document, printing
    chop, _ = chop_bar(doc, ConnectorSettings(kind="dowel"))
    parts = document.pieces_of(chop) + printing.pins_of(chop)
    wanted = {p.Label: (p.Shape.Volume, p.Shape.BoundBox) for p in parts}
    kept = document.remove_chop(chop, keep_pieces=True)
    assert chopper_objects(doc) == []
    assert sorted(o.TypeId for o in kept) == ["Part::Feature"] * len(parts)
    assert {o.Label for o in kept} == set(wanted)      # the labels, not "Piece 004"
    for obj in kept:
        volume, box = wanted[obj.Label]
        assert obj.Shape.Volume == pytest.approx(volume, rel=1e-9)
        assert obj.Shape.BoundBox.isInside(box.Center) and \
            obj.Shape.BoundBox.DiagonalLength == pytest.approx(box.DiagonalLength)
    assert doc.recompute() >= 0 and all(o.isValid() for o in doc.Objects)


# -- 6a: sources where the 3D view shows them -------------------------------------------------

def _chop_placed(doc, source):
    """The bar plan (cuts at x = 150, 300) applied to ``source``, without connectors."""
    from ChopperWorkbench.cad import document
    return document.build(doc, source, bar_plan(), SearchSettings(printer=(200.0,) * 3))


def _assert_pieces_where_shown(doc, source, App):
    from ChopperWorkbench.cad import document, features
    shown = features.source_shape(source)
    chop = _chop_placed(doc, source)
    pieces = document.pieces_of(chop)
    box = App.BoundBox()
    for p in pieces:
        assert p.isValid(), p.getStatusString()
        box.add(p.Shape.BoundBox)
    assert len(pieces) == 3
    for got, want in zip((box.XMin, box.YMin, box.ZMin, box.XMax, box.YMax, box.ZMax),
                         (shown.BoundBox.XMin, shown.BoundBox.YMin, shown.BoundBox.ZMin,
                          shown.BoundBox.XMax, shown.BoundBox.YMax, shown.BoundBox.ZMax)):
        assert got == pytest.approx(want, abs=1e-6)
    assert sum(p.Shape.Volume + p.LabelVolume for p in pieces) == pytest.approx(shown.Volume,
                                                                        rel=1e-9)
    return shown


def test_a_link_is_chopped_where_it_is_shown(doc, App):
    import Part
    box = doc.addObject("Part::Feature", "Bar")
    box.Shape = Part.makeBox(450, 100, 60)
    link = doc.addObject("App::Link", "Link")
    link.LinkedObject = box
    link.Placement = App.Placement(App.Vector(0, 300, 50), App.Rotation(App.Vector(1, 0, 0), 90))
    doc.recompute()
    shown = _assert_pieces_where_shown(doc, link, App)
    assert shown.BoundBox.YMin == pytest.approx(240)   # not the bar's own place (y 0…100)


def test_a_body_in_a_placed_part_is_chopped_where_it_is_shown(doc, App):
    part = doc.addObject("App::Part", "Part")
    part.Placement = App.Placement(App.Vector(0, -200, 0), App.Rotation(App.Vector(1, 0, 0), 30))
    body = doc.addObject("PartDesign::Body", "Body")
    part.addObject(body)
    body.Placement = App.Placement(App.Vector(0, 0, 30), App.Rotation())
    block = doc.addObject("PartDesign::AdditiveBox", "Block")
    body.addObject(block)
    block.Length, block.Width, block.Height = 450, 100, 60
    doc.recompute()
    shown = _assert_pieces_where_shown(doc, body, App)
    assert shown.BoundBox.YMin < -200                  # moved and turned by the Part


# -- 6e, 6f: labels per chop, and in the STEP product names -----------------------------------

def test_a_second_chop_counts_its_pieces_from_one(doc, App, tmp_path):
    from ChopperWorkbench.cad import document, export, printing
    first, _ = chop_bar(doc)
    second, _ = chop_bar(doc, ConnectorSettings(kind="dowel"))
    assert [p.Label for p in document.pieces_of(first)] == ["Piece 1", "Piece 2", "Piece 3"]
    prefix = second.Label + " "
    assert [p.Label for p in document.pieces_of(second)] == [
        prefix + f"Piece {k}" for k in (1, 2, 3)]
    assert [p.Label for p in document.planes_of(second)] == [prefix + "Cut 1", prefix + "Cut 2"]
    for chop, start in ((first, "Connector "), (second, prefix + "Connector ")):
        labels = [c.Label for c in document.connectors_of(chop)]
        assert labels == [f"{start}{k}" for k in range(1, len(labels) + 1)] and labels
    assert list(printing.piece_numbers(second).values()) == [1, 2, 3]
    for pose in ("assembly", "print"):
        folder = tmp_path / pose
        export.export_chop(second, str(folder), ("step",), pose)
        parts = document.pieces_of(second) + printing.pins_of(second)
        for part, stem in zip(parts, export.unique_stems(p.Label for p in parts)):
            text = (folder / f"{stem}.step").read_text(errors="replace")
            names = re.findall(r"PRODUCT\('([^']*)'", text)
            assert names == [part.Label], (pose, stem, names)
            assert "Open CASCADE STEP translator" not in "".join(names)
    # the pins, placed off the origin, keep their place in the file
    import Part
    parts = document.pieces_of(second) + printing.pins_of(second)
    pins = printing.pins_of(second)
    assert pins and all(not pin.Placement.isIdentity() for pin in pins)
    for part, stem in zip(parts, export.unique_stems(p.Label for p in parts)):
        if part in pins:
            read = Part.read(str(tmp_path / "assembly" / f"{stem}.step"))
            assert read.BoundBox.Center.distanceToPoint(part.Shape.BoundBox.Center) < 1e-6
            assert read.Volume == pytest.approx(part.Shape.Volume, rel=1e-6)


# -- 7: the install hint's script ---------------------------------------------------------------

def test_the_dependency_install_pins_this_pythons_numpy(tmp_path):
    """Resolved against this Python's numpy and scipy: what it has already is not installed
    again (pip --target alone would put a numpy of its choosing in the folder)."""
    from importlib import metadata
    target = tmp_path / "packages"
    run = subprocess.run([sys.executable, os.path.join(ROOT, "ChopperWorkbench", "dependencies.py"),
                          str(target), "numpy", "scipy", "trimesh"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "nothing to install" in run.stdout
    assert not target.exists()
    assert metadata.version("numpy") == __import__("numpy").__version__


# -- 6b: the tree's claimChildren -------------------------------------------------------------

def test_claim_children_loads_no_search(App, tmp_path, doc):
    """A chopped document opened (headless, as the GUI's tree would ask): claimChildren gives
    the planes, pieces and connectors without importing cad.document or the search."""
    chop, _ = chop_bar(doc)
    path = tmp_path / "chopped.FCStd"
    doc.saveAs(str(path))
    out = tmp_path / "claimed.json"
    script = tmp_path / "claim.py"
    script.write_text(textwrap.dedent(f"""
        import json, sys, time
        sys.path.insert(0, {ROOT!r})
        from ChopperWorkbench.cad.freecad import ensure_freecad
        App = ensure_freecad()
        doc = App.openDocument({str(path)!r})
        chop = doc.getObject({chop.Name!r})
        from ChopperWorkbench.gui.view_providers import ViewProviderChop
        vp = ViewProviderChop.__new__(ViewProviderChop)
        vp.Object = chop
        start = time.perf_counter()
        children = [o.Name for o in vp.claimChildren()]
        first = time.perf_counter() - start
        json.dump({{"children": children, "seconds": first,
                   "loaded": sorted(m for m in sys.modules if m.startswith("ChopperWorkbench"))}},
                  open({str(out)!r}, "w"))
        """))
    subprocess.run([sys.executable, str(script)], check=True, timeout=120,
                   capture_output=True)
    seen = json.loads(out.read_text())
    from ChopperWorkbench.cad import document
    assert seen["children"] == [o.Name for o in document.planes_of(chop)
                                + document.pieces_of(chop) + document.connectors_of(chop)]
    assert "ChopperWorkbench.cad.document" not in seen["loaded"]
    assert "ChopperWorkbench.core.search" not in seen["loaded"]
    print("first claimChildren: %.4f s" % seen["seconds"])


# -- In the FreeCAD GUI: Std_Delete of a Chop (1), a Link chopped where it is drawn (6a), the
# preferences page's icon (6d). One session; a timer answers the dialogs as a user would.

GUI_SCRIPT = r'''
import json, os, sys, traceback
import FreeCAD as App
import FreeCADGui as Gui
from PySide import QtCore, QtGui

res = {"errors": [], "dialogs": []}
answer = [None]            # the button text to press in our "Delete chop" question

def answer_modal():
    w = QtGui.QApplication.activeModalWidget()
    if w is None:
        return
    if isinstance(w, QtGui.QMessageBox):
        res["dialogs"].append({"title": w.windowTitle(), "text": w.text(),
                               "buttons": [b.text() for b in w.buttons()]})
        chosen = [b for b in w.buttons() if b.text() == answer[0]]
        if chosen:
            chosen[0].click()
        else:
            w.done(0)
        return
    w.reject()                 # the preferences dialog: it has been built, icons and all

timer = QtCore.QTimer()
timer.timeout.connect(answer_modal)
timer.start(100)

def chopper(doc):
    return sorted(o.Name for o in doc.Objects
                  if type(getattr(o, "Proxy", None)).__module__.startswith("ChopperWorkbench"))

def delete(doc, objs, button):
    answer[0] = button
    del res["dialogs"][:]
    Gui.Selection.clearSelection()
    for o in objs:
        Gui.Selection.addSelection(o)
    Gui.runCommand("Std_Delete")
    for _ in range(5):
        QtGui.QApplication.processEvents()
    return {"dialogs": [dict(d) for d in res["dialogs"]],
            "chopper": chopper(doc), "names": sorted(o.Name for o in doc.Objects),
            "undo": list(doc.UndoNames)[:1], "recompute": doc.recompute(),
            "invalid": sorted(o.Name for o in doc.Objects if not o.isValid()),
            "source_visible": doc.getObject("Bar").ViewObject.Visibility}

def view_box(objs):
    from pivy import coin
    box = coin.SbBox3f()
    for o in objs:
        action = coin.SoGetBoundingBoxAction(coin.SbViewportRegion(800, 600))
        action.apply(o.ViewObject.RootNode)
        box.extendBy(action.getBoundingBox())
    return [list(box.getMin().getValue()), list(box.getMax().getValue())]

try:
    Gui.activateWorkbench("ChopperWorkbench")
    sys.path.insert(0, os.environ["CHOPPER_TESTS_DIR"])
    from test_joints import chop_bar, bar_plan
    from ChopperWorkbench.cad import document
    from ChopperWorkbench.core.connectors import ConnectorSettings
    from ChopperWorkbench.core.search import SearchSettings

    doc = App.newDocument("Conventions")
    doc.openTransaction("Chop")
    chop, _ = chop_bar(doc, ConnectorSettings(kind="dowel"))
    doc.commitTransaction()
    doc.getObject("Bar").ViewObject.Visibility = False
    res["before"] = sorted(o.Name for o in doc.Objects)
    res["children"] = len(chop.ViewObject.claimChildren())
    pieces = document.pieces_of(chop)
    pins = [c for c in document.connectors_of(chop) if c.Type == "Dowel"]
    res["labels"] = sorted(p.Label for p in pieces + pins)

    res["cancel"] = delete(doc, [chop], "Cancel")
    res["delete"] = delete(doc, [chop, pieces[1]], "Delete all")   # a child selected too
    doc.undo()
    chop = doc.getObject(chop.Name)
    res["after_undo"] = sorted(o.Name for o in doc.Objects)
    res["children_after_undo"] = len(chop.ViewObject.claimChildren())
    res["recompute_after_undo"] = doc.recompute()
    res["invalid_after_undo"] = sorted(o.Name for o in doc.Objects if not o.isValid())
    res["keep"] = delete(doc, [chop], "Keep the pieces as solids")
    res["kept"] = sorted((o.Label, o.TypeId) for o in doc.Objects if o.Name.startswith("Solid"))

    # A Link to a bar, placed: its pieces are drawn where the link is drawn.
    bar = doc.addObject("Part::Feature", "Bar2")
    import Part
    bar.Shape = Part.makeBox(450, 100, 60)
    link = doc.addObject("App::Link", "Link")
    link.LinkedObject = bar
    link.Placement = App.Placement(App.Vector(0, 300, 50), App.Rotation(App.Vector(1, 0, 0), 90))
    doc.recompute()
    res["link_box"] = view_box([link])
    bar.ViewObject.Visibility = False
    linked = document.build(doc, link, bar_plan(), SearchSettings(printer=(200.0,) * 3))
    res["link_pieces_box"] = view_box(document.pieces_of(linked))

    Gui.showPreferences("Chopper")                  # modal: answer_modal closes it
except Exception:
    res["errors"].append(traceback.format_exc())
finally:
    with open(os.environ["CHOPPER_GUI_OUT"], "w") as f:
        json.dump(res, f, indent=1)
    os._exit(0)
'''


@pytest.fixture(scope="module")
def gui(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("gui_conventions")
    result, output = run_gui_script(GUI_SCRIPT, tmp, 600,
                                    {"CHOPPER_TESTS_DIR": os.path.join(ROOT, "tests")})
    log = tmp / freecad_gui.LOG_NAME
    return result, (log.read_text(errors="replace") if log.exists() else "") + output


def test_deleting_a_chop_asks_once_and_takes_what_it_made(gui):
    result, _ = gui
    cancel, deleted = result["cancel"], result["delete"]
    # Cancel: nothing goes, and nothing is recorded.
    assert cancel["names"] == result["before"] and cancel["undo"] == ["Chop"]
    # One question, ours (FreeCAD's "Object dependencies" warning is not needed: the Chop's
    # objects say they may go with it, canDelete), naming what goes.
    assert [d["title"] for d in deleted["dialogs"]] == ["Delete chop"]
    assert "3 pieces" in deleted["dialogs"][0]["text"]
    assert deleted["chopper"] == [] and deleted["names"] == ["Bar"]
    assert deleted["invalid"] == [] and deleted["source_visible"] is True
    assert deleted["undo"] == ["Delete"]
    # One undo brings the Chop back with every child, and it recomputes cleanly.
    assert result["after_undo"] == result["before"]
    assert result["children_after_undo"] == result["children"] > 3
    assert result["invalid_after_undo"] == []


def test_deleting_a_chop_can_keep_the_pieces(gui):
    result, _ = gui
    keep = result["keep"]
    assert keep["chopper"] == [] and keep["invalid"] == [] and keep["undo"] == ["Delete"]
    assert [d["title"] for d in keep["dialogs"]] == ["Delete chop"]
    assert len(result["labels"]) > 3 and "Piece 1" in result["labels"]     # and the pins
    assert result["kept"] == [[label, "Part::Feature"] for label in result["labels"]]
    assert keep["source_visible"] is False           # the pieces stand in for it


def test_a_link_is_chopped_where_it_is_drawn(gui):
    result, _ = gui
    for got, want in zip(result["link_pieces_box"], result["link_box"]):
        assert got == pytest.approx(want, abs=0.05)
    assert result["link_box"][0][1] == pytest.approx(240, abs=0.05)   # the link's place


def test_the_preferences_page_has_its_icon(gui):
    _, log = gui
    assert "preferences-chopper" not in log, [l for l in log.splitlines()
                                              if "preferences-chopper" in l]
