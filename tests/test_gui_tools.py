"""Explode, Export and the preferences page in the real FreeCAD GUI, under Xvfb (one run), plus
explode.offsets headless.

The GUI run is set up like tests/test_gui.py's run with dependencies: the addon given with -M,
the project's venv site-packages linked as the user AdditionalPythonPackages folder (or
CHOPPER_GUI_SITE_PACKAGES), a throw-away HOME. The chop is built without the search (a plan of
two x-cuts, as tests/test_joints.py does), so the run takes seconds, not minutes."""

import json
import math
import os
from pathlib import Path

import pytest

from conftest import run_gui_script

REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 600    # a bound, not a target: CI runs three lanes on two cores
DIAGONAL = math.sqrt(450 ** 2 + 100 ** 2 + 60 ** 2)

# Runs inside FreeCAD. Paths come in through the environment.
GUI_SCRIPT = r'''
import json, os, sys, traceback
import FreeCAD as App
import FreeCADGui as Gui
from PySide import QtCore, QtGui

res = {"errors": [], "boxes": [], "preferences_dialog": None}
tmp = os.environ["CHOPPER_GUI_TMP"]

def answer_modal():
    # Close any modal window (recording what it was); the preferences dialog after a look.
    w = QtGui.QApplication.activeModalWidget()
    if w is None:
        return
    if isinstance(w, QtGui.QMessageBox):
        res["boxes"].append({"title": w.windowTitle(), "text": w.text()})
        w.done(0)
        return
    page = w.findChild(QtGui.QWidget, "ChopperPreferences")
    res["preferences_dialog"] = {"class": type(w).__name__, "has_page": page is not None,
                                 "title": page.windowTitle() if page is not None else None}
    w.reject()

timer = QtCore.QTimer()
timer.timeout.connect(answer_modal)
timer.start(100)

def image_stats(path):
    img = QtGui.QImage(path)
    pixels = [img.pixel(x, y) for x in range(0, img.width(), 4) for y in range(0, img.height(), 4)]
    white = QtGui.QColor(255, 255, 255).rgb()
    return {"colours": len(set(pixels)), "non_white": sum(p != white for p in pixels) / len(pixels),
            "pixels": pixels}

def snapshot(doc, objs):
    return {"touched": sorted(o.Name for o in doc.Objects if "Touched" in o.State),
            "placements": {o.Name: list(o.Placement.toMatrix().A) for o in objs},
            "undo": doc.UndoCount, "undo_names": list(doc.UndoNames),
            "modified": bool(Gui.getDocument(doc.Name).Modified)}

def centres(objs):
    from pivy import coin
    found = {}
    for o in objs:
        if not o.ViewObject.Visibility:
            continue
        action = coin.SoGetBoundingBoxAction(coin.SbViewportRegion(800, 600))
        action.apply(o.ViewObject.RootNode)
        found[o.Name] = list(action.getBoundingBox().getCenter().getValue())
    return found

try:
    Gui.activateWorkbench("ChopperWorkbench")
    from ChopperWorkbench.gui import explode, export_command, preferences
    for name, command in (("Chopper_Explode", explode.ExplodeCommand),
                          ("Chopper_Export", export_command.ExportCommand)):
        if name not in Gui.listCommands():
            Gui.addCommand(name, command())
    res["commands"] = sorted(c for c in Gui.listCommands() if c.startswith("Chopper_"))

    from ChopperWorkbench.cad import document, export, printing
    from ChopperWorkbench.core.connectors import ConnectorSettings
    sys.path.insert(0, os.environ["CHOPPER_TESTS_DIR"])
    from test_joints import chop_bar          # the same bar chop the headless tests use

    doc = App.newDocument("GuiTools")
    doc.openTransaction("Chop")
    chop, _ = chop_bar(doc, ConnectorSettings(kind="dowel"))
    doc.commitTransaction()
    source = chop.Source
    source.ViewObject.Visibility = False
    pieces, joined = document.pieces_of(chop), document.connectors_of(chop)
    objs = pieces + joined
    res["pieces"] = [p.Name for p in pieces]
    res["pins"] = [c.Name for c in joined if c.Type == "Dowel"]
    # FreeCAD attaches (draws) a Python feature's view provider only once the view provider has
    # a Proxy: every Chopper object must get one.
    res["unattached"] = [o.Name for o in objs if o.ViewObject.Proxy is None]

    view = Gui.ActiveDocument.ActiveView
    # FreeCAD 1.1 animates camera moves: a saveImage straight after one drew the
    # model from the front, as the animation had not run yet
    view.setAnimationEnabled(False)
    view.viewIsometric()
    view.fitAll()
    Gui.Selection.clearSelection()
    res["active_without_selection"] = [Gui.isCommandActive(c)
                                       for c in ("Chopper_Explode", "Chopper_Export")]
    Gui.Selection.addSelection(source)
    res["active_with_source"] = [Gui.isCommandActive(c)
                                 for c in ("Chopper_Explode", "Chopper_Export")]
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(pieces[1])          # a piece selects its chop
    res["active_with_piece"] = [Gui.isCommandActive(c)
                                for c in ("Chopper_Explode", "Chopper_Export")]

    before, centres_before = snapshot(doc, objs), centres(objs)
    assembled = os.path.join(tmp, "assembled.png")
    view.saveImage(assembled, 800, 600, "White")
    Gui.runCommand("Chopper_Explode")
    res["exploded"] = explode.is_exploded(chop)
    res["view_offsets"] = {o.Name: list(explode.view_offset(o)) for o in objs}
    res["offsets"] = {k: list(v) for k, v in printing.explode_offsets(chop).items()}
    res["first_nodes"] = sorted({o.ViewObject.RootNode.getChild(0).getName().getString() for o in objs})
    centres_after = centres(objs)
    res["centre_shift"] = {k: [a - b for a, b in zip(centres_after[k], centres_before[k])]
                           for k in centres_after}
    res["before"], res["after"] = before, snapshot(doc, objs)
    res["recomputed_after_explode"] = doc.recompute()
    Gui.Selection.clearSelection()
    view.fitAll()
    exploded = os.environ["CHOPPER_GUI_PNG"]
    view.saveImage(exploded, 800, 600, "White")
    stats, stats0 = image_stats(exploded), image_stats(assembled)
    res["image"] = {"colours": stats["colours"], "non_white": stats["non_white"],
                    "differs": sum(a != b for a, b in zip(stats["pixels"], stats0["pixels"]))}

    Gui.Selection.addSelection(chop)                 # the Chop itself, this time
    Gui.runCommand("Chopper_Explode")
    res["exploded_again"] = explode.is_exploded(chop)
    res["view_offsets_back"] = {o.Name: list(explode.view_offset(o)) for o in objs}
    res["first_nodes_back"] = sorted({o.ViewObject.RootNode.getChild(0).getName().getString() for o in objs})
    res["final"] = snapshot(doc, objs)

    res["export"] = {}
    for pose, formats in (("assembly", ("step", "stl")), ("print", ("step", "3mf"))):
        paths = export.export_chop(chop, os.path.join(tmp, pose), formats, pose)
        res["export"][pose] = sorted(os.path.basename(p) for p in paths)
    dialog = export_command.ExportDialog(chop)
    res["dialog_options"] = list(dialog.options())
    dialog.pose.setCurrentIndex(1)
    dialog.folder.setText(os.path.join(tmp, "chosen"))
    dialog.scad.setChecked(True)
    dialog.print_ready.setChecked(False)
    res["dialog_options_edited"] = list(dialog.options())
    for b in dialog.formats.values():
        b.setChecked(False)
    res["dialog_ok_without_format"] = dialog.buttons.button(QtGui.QDialogButtonBox.Ok).isEnabled()
    dialog.deleteLater()

    preferences.register()
    preferences.register()                         # once only
    page = preferences.PreferencesPage()
    page.loadSettings()
    res["prefs_loaded"] = preferences.defaults()
    page.clearance.setValue(0.35)
    page.preset.setCurrentIndex(page.preset.findData("Prusa MK4"))
    res["prefs_size_from_preset"] = [b.value() for b in page.size]
    page.beam_width.setValue(6)
    page.saveSettings()
    group = App.ParamGet(preferences.PARAM_PATH)
    res["params"] = {"Clearance": group.GetFloat("Clearance"),
                     "PrinterName": group.GetString("PrinterName"),
                     "PrinterX": group.GetFloat("PrinterX"), "BeamWidth": group.GetInt("BeamWidth")}
    res["prefs_saved"] = preferences.defaults()
    group.SetFloat("PlaneSpacing", 7.5)
    page.size[0].setValue(300.0)                   # a size typed by hand: a custom printer
    res["prefs_custom_after_edit"] = page.preset.itemData(page.preset.currentIndex())
    page.loadSettings()
    res["prefs_reloaded"] = {"plane_spacing": page.plane_spacing.value(),
                             "printer": page.preset.itemData(page.preset.currentIndex()),
                             "x": page.size[0].value()}
    Gui.showPreferences("Chopper")                  # modal: answer_modal looks and closes it
except Exception:
    res["errors"].append(traceback.format_exc())
finally:
    with open(os.environ["CHOPPER_GUI_OUT"], "w") as f:
        json.dump(res, f, indent=1)
    os._exit(0)
'''


@pytest.fixture(scope="module")
def gui(tmp_path_factory):
    """One FreeCAD GUI run of GUI_SCRIPT: (result dict, folder of its files)."""
    tmp = tmp_path_factory.mktemp("gui_tools")
    files = tmp / "files"
    files.mkdir()
    result, _ = run_gui_script(GUI_SCRIPT, tmp, TIMEOUT_S, {
        "CHOPPER_GUI_TMP": str(files), "CHOPPER_TESTS_DIR": str(REPO / "tests"),
        "CHOPPER_GUI_PNG": str(files / "exploded.png")})
    assert result["boxes"] == [], result["boxes"]
    return result, files


def test_commands_act_on_a_chop_through_any_of_its_objects(gui):
    result, _ = gui
    assert {"Chopper_Explode", "Chopper_Export"} <= set(result["commands"])
    assert result["active_without_selection"] == [False, False]
    assert result["active_with_source"] == [False, False]
    assert result["active_with_piece"] == [True, True]


def test_chop_objects_are_drawn_without_help(gui):
    result, _ = gui
    assert result["unattached"] == [], (
        "these Chopper objects have no view-provider Proxy, so FreeCAD never attaches their view "
        "provider and draws nothing for them: %s" % result["unattached"])


def test_explode_moves_the_view_only(gui):
    result, files = gui
    assert result["exploded"] is True
    assert len(result["pieces"]) == 3 and result["pins"]
    offsets = result["offsets"]
    assert set(offsets) == set(result["view_offsets"])
    for name, offset in result["view_offsets"].items():
        assert offset == pytest.approx(offsets[name], abs=1e-3)
    # Bar cut at x = 150 (root), then at x = 300: -d, +d - d/2, +d + d/2 with d = diagonal / 4.
    d = 0.25 * DIAGONAL
    for name, x in zip(result["pieces"], (-d, d / 2, 1.5 * d)):
        assert offsets[name] == pytest.approx([x, 0, 0], abs=1e-6)
    for pin in result["pins"]:      # halfway between its pieces: cut 1 at -d/4, cut 2 at +d
        assert min(abs(offsets[pin][0] + d / 4), abs(offsets[pin][0] - d)) < 1e-6
    # What is drawn moved by the offset ...
    for name, shift in result["centre_shift"].items():
        assert shift == pytest.approx(offsets[name], abs=1e-2)
    assert result["first_nodes"] == ["ChopperExplode"]
    # ... and the document did not change at all.
    assert result["after"] == result["before"]
    assert result["before"]["touched"] == [] and result["before"]["undo_names"] == ["Chop"]
    assert result["recomputed_after_explode"] == 0
    assert result["image"]["colours"] >= 4
    assert result["image"]["non_white"] > 0.02
    assert result["image"]["differs"] > 100
    assert (files / "exploded.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_explode_toggles_back(gui):
    result, _ = gui
    assert result["exploded_again"] is False
    assert all(v == [0.0, 0.0, 0.0] for v in result["view_offsets_back"].values())
    assert "ChopperExplode" not in result["first_nodes_back"]
    assert result["final"] == result["before"]


def test_export_writes_both_poses(gui):
    result, files = gui
    stems = [n.replace(" ", "_") for n in ("Piece 1", "Piece 2", "Piece 3")]
    for pose, formats in (("assembly", ("step", "stl")), ("print", ("step", "3mf"))):
        names = result["export"][pose]
        assert "report.json" in names
        assert {f"{s}.{ext}" for s in stems for ext in formats} <= set(names)
        # and report.json, the assembly sheet (svg, html), the plates folder and the print list
        assert len(names) == (3 + len(result["pins"])) * 2 + 5
        assert {"assembly.svg", "assembly.html", "plates"} <= set(names)
        assert sorted(os.listdir(files / pose)) == names
        assert json.loads((files / pose / "report.json").read_text())["pose"] == pose
    folder, formats, pose, scad, print_ready = result["dialog_options"]
    assert folder.endswith("Bar_chopped") and formats == ["step", "stl"] and pose == "assembly"
    assert scad is False and print_ready is True
    assert result["dialog_options_edited"] == [str(files / "chosen"), ["step", "stl"], "print",
                                               True, False]
    assert result["dialog_ok_without_format"] is False


def test_preferences_page_saves_and_loads_parameters(gui):
    result, _ = gui
    assert result["prefs_loaded"]["printer"] == [200.0, 200.0, 200.0]
    assert result["prefs_size_from_preset"] == [250.0, 210.0, 220.0]
    assert result["params"] == {"Clearance": pytest.approx(0.35), "PrinterName": "Prusa MK4",
                                "PrinterX": 250.0, "BeamWidth": 6}
    saved = result["prefs_saved"]
    assert saved["printer_name"] == "Prusa MK4" and saved["printer"] == [250.0, 210.0, 220.0]
    assert saved["clearance"] == pytest.approx(0.35) and saved["beam_width"] == 6
    assert result["prefs_custom_after_edit"] == "Custom"
    assert result["prefs_reloaded"] == {"plane_spacing": 7.5, "printer": "Prusa MK4", "x": 250.0}
    # addPreferencePage took the Python class: the page is in Edit > Preferences.
    assert result["preferences_dialog"]["has_page"] is True
    assert result["preferences_dialog"]["title"] == "Chopper"


def test_offsets_are_computed_from_the_document_headless(doc):
    from ChopperWorkbench.core.connectors import ConnectorSettings
    from ChopperWorkbench.cad import printing
    from ChopperWorkbench.gui import selection
    from test_export import chop_bar
    chop = chop_bar(doc, ConnectorSettings(kind="dowel"))
    d = 0.25 * DIAGONAL
    moved = printing.explode_offsets(chop, factor=2.0)
    from ChopperWorkbench.cad import document
    pieces = document.pieces_of(chop)
    for piece, x in zip(pieces, (-2 * d, d, 3 * d)):
        assert moved[piece.Name] == pytest.approx((x, 0, 0))
    for pin in document.connectors_of(chop):
        halfway = [(a + b) / 2 for a, b in zip(moved[pin.Male.Name], moved[pin.Female.Name])]
        assert moved[pin.Name] == pytest.approx(halfway)
    assert selection.chop_of(pieces[0]) == chop and selection.chop_of(chop) == chop
    assert selection.chop_of(chop.Source) is None
