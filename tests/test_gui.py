"""The workbench in the real FreeCAD GUI, under Xvfb.

Each test run starts FreeCAD (about 5-10 s each) with a throw-away HOME, so the
user's own configuration, Mod folder and AdditionalPythonPackages are never
read or written. A script given on FreeCAD's command line drives the GUI,
writes what it saw to a JSON file, and leaves with os._exit (FreeCAD's own
shutdown could stop at a "save changes?" dialog).

Two runs:
  * bare: the addon installed as the Addon Manager would (a link in the user
    Mod folder), FreeCAD's own Python only. On Debian's 0.20 trimesh, shapely
    and networkx are absent: the workbench must load anyway and say what is
    missing and how to install it.
  * with dependencies: the addon given with -M, and the project's venv
    site-packages linked as the user AdditionalPythonPackages folder, which
    is exactly where the install hint tells users to put them. Another
    site-packages folder can stand in for the venv: CHOPPER_GUI_SITE_PACKAGES.
    It must be built for FreeCAD's Python (3.11 on Debian 12).
"""

import json
import os
from pathlib import Path

import pytest

from conftest import dependency_site_packages
from tools import freecad_gui

REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 600    # a bound, not a target: CI runs three lanes on two cores
WARNING = "Chopper: missing Python packages"

# Runs inside FreeCAD. Paths come in through the environment.
GUI_SCRIPT = r'''
import json, os, sys, time, traceback
import FreeCAD as App
import FreeCADGui as Gui
from PySide import QtCore, QtGui

res = {"errors": [], "boxes": [], "python": "%d.%d" % sys.version_info[:2]}

def answer_message_boxes():
    # Chop reports problems in modal message boxes: read them, then close them.
    w = QtGui.QApplication.activeModalWidget()
    if isinstance(w, QtGui.QMessageBox):
        res["boxes"].append({"title": w.windowTitle(), "text": w.text()})
        w.done(0)
    elif w is not None and w.objectName() == "ChopperInstallDialog":
        answer_install_dialog(w)

def answer_install_dialog(w):
    # the missing packages' dialog: read it, then Install (CHOPPER_GUI_INSTALL) or Close
    widget = lambda name: w.findChild(QtCore.QObject, name)
    if "install" not in res:
        res["install"] = {"title": w.windowTitle(), "intro": widget("intro").text(),
                          "hint": widget("log").toPlainText(),
                          "install_enabled": widget("install").isEnabled()}
        if os.environ.get("CHOPPER_GUI_INSTALL") and widget("install").isEnabled():
            res["install"]["started"] = time.time()
            widget("install").click()
            return
    if "started" in res["install"] and "closed_while_installing" not in res["install"]:
        w.reject()                     # Escape while pip runs: the dialog stays
        res["install"]["closed_while_installing"] = not w.isVisible()
    if widget("close").isEnabled():    # pip has finished (or was never started)
        res["install"]["status"] = widget("status").text()
        res["install"]["log"] = widget("log").toPlainText()[-4000:]
        res["install"]["restart_offered"] = widget("restart").isVisible()
        res["install"]["seconds"] = time.time() - res["install"].get("started", time.time())
        widget("close").click()

timer = QtCore.QTimer()
timer.timeout.connect(answer_message_boxes)
timer.start(100)

try:
    Gui.activateWorkbench("ChopperWorkbench")
    wb = Gui.activeWorkbench()
    res["workbench"] = wb.name()
    res["workbench_class"] = type(wb).__name__
    res["commands"] = sorted(c for c in Gui.listCommands() if c.startswith("Chopper_"))

    from ChopperWorkbench.gui import install
    res["missing"] = install.missing_python_packages()
    res["packages_dir"] = install.user_packages_dir()
    res["user_data_dir"] = App.getUserAppDataDir()
    res["hint"] = install.install_hint(res["missing"])
    res["hint_python"] = install.pip_python()
    res["hint_script"] = os.path.abspath(install.dependencies.__file__)

    doc = App.newDocument("GuiTest")
    box = doc.addObject("Part::Box", "Box")
    doc.recompute()
    view = Gui.ActiveDocument.ActiveView
    # FreeCAD 1.1 animates camera moves: a saveImage straight after one drew the
    # box from the front, as the animation had not run yet
    view.setAnimationEnabled(False)
    view.viewIsometric()
    view.fitAll()
    Gui.Selection.clearSelection()
    res["active_without_selection"] = Gui.isCommandActive("Chopper_Chop")
    png = os.environ["CHOPPER_GUI_PNG"]
    view.saveImage(png, 800, 600, "White")
    img = QtGui.QImage(png)
    res["png_colours"] = len({img.pixel(x, y) for x in range(0, 800, 10) for y in range(0, 600, 10)})

    Gui.Selection.addSelection(box)
    res["active_with_box"] = Gui.isCommandActive("Chopper_Chop")
    res["objects_before"] = [o.Name for o in doc.Objects]
    Gui.runCommand("Chopper_Chop")

    def wait(panel, seconds=120):
        end = time.time() + seconds
        while (panel.running or panel.timer.isActive()) and time.time() < end:
            QtGui.QApplication.processEvents()
            time.sleep(0.02)

    if os.environ.get("CHOPPER_GUI_INSTALL"):
        # after the install dialog: Chop went on to its panel; a small chop with what pip put
        res["missing_after_install"] = install.missing_python_packages()
        from ChopperWorkbench.gui import task_panel
        res["panel_after_install"] = bool(task_panel.ACTIVE)
        if task_panel.ACTIVE:
            panel = task_panel.ACTIVE[0]
            panel.preset.setCurrentIndex(panel.preset.findText("Custom"))
            for axis, v in zip(panel.size, (6.0, 12.0, 12.0)):
                axis.setValue(v)
            panel.beam.setValue(1)
            panel.accept()
            wait(panel)
            panel.accept()
            from ChopperWorkbench.cad import document
            res["pieces_after_install"] = len(document.pieces_of(panel.chop)) if panel.chop else 0
    elif not res["missing"]:
        from ChopperWorkbench.gui import task_panel
        task_panel.ACTIVE[0].reject()       # opened on the box: closing it changes nothing
        # Cancel during a search that takes long: a big sphere for a tiny printer.
        ball = doc.addObject("Part::Sphere", "Ball")
        ball.Radius = 150
        doc.recompute()
        res["objects_before"] = [o.Name for o in doc.Objects]
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(ball)
        Gui.runCommand("Chopper_Chop")
        panel = task_panel.ACTIVE[0]
        for axis in panel.size:      # 9 pieces at least: long enough to cancel in
            axis.setValue(100.0)
        panel.accept()
        res["running_after_ok"] = panel.running
        t = time.time()
        while time.time() - t < 1.0:
            QtGui.QApplication.processEvents()
        panel.reject()
        res["after_cancel"] = [o.Name for o in doc.Objects]
        res["undo_after_cancel"] = list(doc.UndoNames)
        res["panel_closed"] = not task_panel.ACTIVE

        # Then a real chop, with the panel's values set as a user would.
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(box)
        Gui.runCommand("Chopper_Chop")
        panel = task_panel.ACTIVE[0]
        res["presets"] = [panel.preset.itemText(i) for i in range(panel.preset.count())]
        panel.preset.setCurrentIndex(res["presets"].index("Custom"))
        for axis, v in zip(panel.size, (6.0, 12.0, 12.0)):
            axis.setValue(v)
        panel.beam.setValue(1)
        panel.spacing.setValue(2.0)
        panel.min_radius.setValue(1.0)
        panel.radius.setValue(1.5)
        panel.accept()
        wait(panel)
        res["status"] = panel.status.text() if task_panel.ACTIVE else "closed after the chop"
        panel.accept()                 # OK on the result shown: keep it
        res["closed_by_ok"] = not task_panel.ACTIVE
        res["objects_after"] = [o.Name for o in doc.Objects]
        res["undo"] = list(doc.UndoNames)
        chop = panel.chop
        if chop is not None:
            from ChopperWorkbench.cad import document
            pieces = document.pieces_of(chop)
            res["pieces"] = len(pieces)
            res["tree"] = sorted(o.Name for o in chop.ViewObject.claimChildren())
            res["source_visible"] = box.ViewObject.Visibility
            joined = document.connectors_of(chop)
            res["connectors"] = len(joined)
            if joined:
                target = joined[0]
                female = target.Female
                before = female.Shape.Volume
                chop.Clearance = 0.4
                doc.recompute()
                res["female_volume_change"] = female.Shape.Volume - before
            view.fitAll()
            view.saveImage(os.environ["CHOPPER_GUI_PNG"].replace(".png", "_chopped.png"),
                           800, 600, "White")
            doc.undo()
            res["after_undo"] = [o.Name for o in doc.Objects]
            doc.redo()
            res["after_redo"] = sorted(o.Name for o in doc.Objects)
            # Place connectors again, as after moving a cut: one more undo step. (At 0.4 mm
            # clearance the 5 mm pieces have no room left for a socket and its wall.)
            chop.Clearance = 0.2
            doc.recompute()
            Gui.Selection.clearSelection()
            Gui.Selection.addSelection(chop)
            Gui.runCommand("Chopper_PlaceConnectors")
            res["undo_after_place"] = list(doc.UndoNames)[:1]
            res["connectors_after_place"] = len(document.connectors_of(chop))
            # Double-click the Chop: its panel, with its settings; OK replaces it.
            chop.ViewObject.Proxy.doubleClicked(chop.ViewObject)
            panel = task_panel.ACTIVE[0]
            res["reopened_beam"] = panel.beam.value()
            res["reopened_size"] = [b.value() for b in panel.size]
            panel.accept()
            wait(panel)
            panel.accept()
            try:                       # the old Chop was deleted (FreeCAD may reuse its name)
                old_gone = chop.Name is None       # 1.0: a deleted object has no Name
            except Exception:
                old_gone = True                    # 0.20: it raises
            res["replaced"] = old_gone and panel.chop is not None
            res["chops_after_rerun"] = sum(1 for o in doc.Objects
                                           if type(getattr(o, "Proxy", None)).__name__ == "Chop")
            while doc.UndoCount:
                doc.undo()
            res["after_all_undone"] = [o.Name for o in doc.Objects]
            # A new Chop starts from the printer of the last chop kept (a custom one here).
            Gui.Selection.clearSelection()
            Gui.Selection.addSelection(box)
            Gui.runCommand("Chopper_Chop")
            panel = task_panel.ACTIVE[0]
            res["next_printer"] = [b.value() for b in panel.size]
            res["next_preset"] = panel.preset.currentText()
            panel.reject()
    else:
        res["objects_after"] = [o.Name for o in doc.Objects]
        res["undo"] = list(doc.UndoNames)
except Exception:
    res["errors"].append(traceback.format_exc())
finally:
    with open(os.environ["CHOPPER_GUI_OUT"], "w") as f:
        json.dump(res, f, indent=1)
    os._exit(0)
'''


def _run_gui(tmp, extra_args=(), link_addon=False, packages=None):
    """Start FreeCAD's GUI on the script; return (result dict, log text, png path).

    link_addon: install the repo as <user data>/Mod/ChopperWorkbench, by link.
    packages: (path inside the user data dir, site-packages folder to link there).
    """
    xvfb, freecad = freecad_gui.find_binaries()
    if not (freecad and xvfb):
        pytest.skip("needs xvfb-run and the FreeCAD GUI binary (found: xvfb-run=%s, freecad=%s)"
                    % (xvfb, freecad))
    out, png, log = tmp / "result.json", tmp / "view.png", tmp / freecad_gui.LOG_NAME
    try:
        returncode, output, elapsed = freecad_gui.run(
            GUI_SCRIPT, tmp, args=extra_args, link_addon=link_addon, packages=packages,
            env={"CHOPPER_GUI_OUT": str(out), "CHOPPER_GUI_PNG": str(png)}, timeout=TIMEOUT_S)
    except TimeoutError as error:
        pytest.fail(str(error))
    print("FreeCAD GUI run: %.1f s, exit %s" % (elapsed, returncode))
    assert out.exists(), "no result from the GUI script; FreeCAD said:\n" + output[-3000:]
    result = json.loads(out.read_text())
    assert result["errors"] == [], result["errors"]
    return result, log.read_text(errors="replace") if log.exists() else "", png


@pytest.fixture(scope="module")
def bare(tmp_path_factory):
    """The addon linked into the user Mod folder; FreeCAD's own Python only."""
    return _run_gui(tmp_path_factory.mktemp("gui_bare"), link_addon=True)


def _assert_workbench_loaded(result):
    assert result["workbench"] == "ChopperWorkbench"
    assert result["workbench_class"] == "ChopperWorkbench"
    assert set(result["commands"]) >= {"Chopper_Chop", "Chopper_PlaceConnectors"}
    assert result["active_without_selection"] is False
    assert result["active_with_box"] is True


def test_workbench_loads_from_user_mod_folder(bare):
    result, _, png = bare
    _assert_workbench_loaded(result)
    # The 3D view rendered something: a PNG with more than background colour.
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 2000
    assert result["png_colours"] >= 3


def test_missing_dependencies_are_reported(bare):
    result, log, _ = bare
    missing = result["missing"]
    if not missing:
        pytest.skip("FreeCAD's own Python has every dependency: nothing to report")
    hint = result["hint"]
    # FreeCAD's own Python runs dependencies.py, which resolves against its numpy and scipy
    python, script = result["hint_python"], result["hint_script"]
    assert hint.startswith(python) and os.path.isfile(python.strip('"'))
    assert script.endswith("dependencies.py") and os.path.isfile(script)
    assert hint.endswith(" \"%s\" \"%s\" %s"
                         % (script, result["packages_dir"], " ".join(missing)))
    assert "--target" not in hint
    # One warning line in the Report view when the workbench initialises.
    warnings = [line for line in log.splitlines() if WARNING in line]
    assert warnings, log[-3000:]
    assert all(hint in line for line in warnings)
    # Chop itself explains, in the install dialog, and changes nothing.
    assert result["boxes"] == []
    dialog = result["install"]
    assert all(name in dialog["intro"] for name in missing)
    assert result["hint"] in dialog["hint"]
    assert result["objects_after"] == result["objects_before"]


def test_the_install_dialog_makes_a_fresh_user_folder_work(tmp_path):
    """A fresh FreeCAD user folder, FreeCAD's own Python: Chop's dialog installs what is
    missing with the real pip into AdditionalPythonPackages, and the same Chop goes on to a
    chop with what was installed, without a restart."""
    workdir = tmp_path / "fresh"
    workdir.mkdir()
    xvfb, freecad = freecad_gui.find_binaries()
    if not (freecad and xvfb):
        pytest.skip("needs xvfb-run and the FreeCAD GUI binary")
    out = workdir / "result.json"
    try:
        _, output, elapsed = freecad_gui.run(
            GUI_SCRIPT, workdir, link_addon=True, timeout=TIMEOUT_S,
            env={"CHOPPER_GUI_OUT": str(out), "CHOPPER_GUI_PNG": str(workdir / "view.png"),
                 "CHOPPER_GUI_INSTALL": "1"})
    except TimeoutError as error:
        pytest.fail(str(error))
    result = json.loads(out.read_text())
    assert result["errors"] == [], result["errors"]
    if not result["missing"]:
        pytest.skip("FreeCAD's own Python has every dependency: nothing to install")
    dialog = result["install"]
    assert dialog["install_enabled"], "no pip for FreeCAD's Python: " + dialog.get("status", "")
    print("pip installed %s in %.0f s" % (", ".join(result["missing"]), dialog["seconds"]))
    assert dialog["closed_while_installing"] is False
    assert dialog["status"] == "Installed: Chopper is ready.", dialog["log"]
    assert not dialog["restart_offered"]
    installed = Path(result["packages_dir"])
    names = {p.name.split("-")[0].split(".")[0] for p in installed.iterdir()}
    assert {"trimesh", "manifold3d", "rtree"} <= names, sorted(names)
    assert result["missing_after_install"] == []
    assert result["panel_after_install"] is True
    assert result["pieces_after_install"] >= 2
    # what was there before is kept: numpy (and scipy, when FreeCAD's Python has it) not added
    assert not (installed / "numpy").exists()


def test_chop_with_dependencies(bare, tmp_path):
    bare_result, _, _ = bare
    if bare_result["missing"]:
        # Provide them where the hint says: link a site-packages folder that has
        # them (the project's venv, built for FreeCAD's Python version).
        site = dependency_site_packages(bare_result["python"])
        if site is None or not site.is_dir():
            pytest.skip("FreeCAD lacks %s and there is no %s to provide them"
                        % (", ".join(bare_result["missing"]), site))
        # packages_dir is <user data>/AdditionalPythonPackages[/pyXY]: same place here.
        rel = os.path.relpath(bare_result["packages_dir"], bare_result["user_data_dir"])
        packages = (rel, site)
    else:
        packages = None
    # -M: the other way to load an addon that is not installed.
    result, log, _ = _run_gui(tmp_path, ["-M", str(REPO)], packages=packages)
    _assert_workbench_loaded(result)
    assert result["missing"] == []
    assert WARNING not in log

    # Cancel during the search: the worker was running, and nothing was added or recorded.
    assert result["running_after_ok"] is True
    assert result["after_cancel"] == result["objects_before"]
    assert result["undo_after_cancel"] == []
    assert result["panel_closed"] is True
    # The printer presets of real machines, then a chop through the panel's OK.
    # (each with the size it stands for)
    assert {"Prusa MK4 (250 x 210 x 220 mm)", "Bambu Lab A1 mini (180 x 180 x 180 mm)",
            "Voron 2.4 (350 x 350 x 340 mm)", "Custom"} <= set(result["presets"])
    added = [n for n in result["objects_after"] if n not in result["objects_before"]]
    assert result["boxes"] == [], "Chop failed in the GUI: %s" % result["boxes"]
    assert added, result["status"]
    assert result["undo"][:1] == ["Chop"] and result["closed_by_ok"] is True
    assert result["pieces"] >= 2 and result["source_visible"] is False
    assert all(n in result["tree"] for n in added if n.startswith(("Piece", "CutPlane")))
    # Editing the Chop's clearance recomputes the sockets: the female piece loses volume.
    assert result["connectors"] >= 1 and result["female_volume_change"] < 0
    # One undo takes the document back to the source alone.
    assert result["after_undo"] == result["objects_before"]
    assert result["after_redo"] == sorted(result["objects_after"])
    assert result["undo_after_place"] == ["Place connectors"]
    assert result["connectors_after_place"] >= 1
    # Double-clicking the Chop reopens its settings; OK replaces it by the new result.
    assert result["reopened_beam"] == 1 and result["reopened_size"] == [6.0, 12.0, 12.0]
    assert result["replaced"] is True and result["chops_after_rerun"] == 1
    assert result["after_all_undone"] == result["objects_before"]
    assert result["next_printer"] == [6.0, 12.0, 12.0] and result["next_preset"] == "Custom"
