"""The Chop task panel's search in the real FreeCAD GUI, under Xvfb (one FreeCAD session): the
search in a worker process (cad.search_process), Cancel within a second, the preview of the
best tree's cuts, sizes refused as typed, every setting back on re-run, the chop recorded as a
document.chop call, ChopJob(obj).run() from FreeCAD's own Python, and the GUI's search time
against the command line's on the same model (measured and printed, not asserted).

Set up as tests/test_gui_tools.py: the addon given with -M, the venv's site-packages linked as
the user AdditionalPythonPackages folder, a throw-away HOME."""

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import run_gui_script

REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 1200   # the whole GUI script: CI runs three lanes on two cores
BRACKET = REPO / "samples" / "shelf_bracket.step"
BRACKET_PRINTER = (200.0, 200.0, 200.0)

GUI_SCRIPT = r'''
import json, os, sys, time, traceback
import FreeCAD as App
import FreeCADGui as Gui
from PySide import QtCore, QtGui

res = {"errors": [], "boxes": []}

def answer_modal():
    w = QtGui.QApplication.activeModalWidget()
    if isinstance(w, QtGui.QMessageBox):
        res["boxes"].append({"title": w.windowTitle(), "text": w.text()})
        w.done(0)

timer = QtCore.QTimer()
timer.timeout.connect(answer_modal)
timer.start(100)

def pump(seconds):
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        QtGui.QApplication.processEvents()
        time.sleep(0.05)

def wait_for(condition, seconds):
    end = time.perf_counter() + seconds
    while not condition() and time.perf_counter() < end:
        QtGui.QApplication.processEvents()
        time.sleep(0.05)
    return condition()

def wait_done(panel, seconds):
    return wait_for(lambda: not (panel.running or panel.timer.isActive()), seconds)

def alive(group):
    """The live (not zombie) processes of a process group: the worker and its own workers."""
    found = []
    for entry in os.listdir("/proc"):
        try:
            with open("/proc/%s/stat" % entry) as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[2]) == group and fields[0] != "Z":
            found.append(int(entry))
    return found

def open_panel(obj):
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(obj)
    Gui.runCommand("Chopper_Chop")
    if not task_panel.ACTIVE:       # the command failed: say why
        task_panel.ChopTaskPanel(obj)
    return task_panel.ACTIVE[0]

def console_text():
    mw = Gui.getMainWindow()
    edits = [w for w in mw.findChildren(QtGui.QPlainTextEdit)
             if w.objectName() == "Python console"]
    return edits[0].toPlainText() if edits else ""

try:
    Gui.activateWorkbench("ChopperWorkbench")
    # FreeCAD opens its Start page once its event loop runs: let it first, so that Chop opens
    # its panel as it does for a user (FreeCAD 1.1 hides the Tasks overlay over the Start page)
    area, shown_by = Gui.getMainWindow().centralWidget(), time.time() + 5
    while time.time() < shown_by and not any(
            w.windowTitle().startswith("Start") for w in area.subWindowList()):
        pump(0.1)
    from ChopperWorkbench.gui import task_panel
    from ChopperWorkbench.cad import document, features, search_process
    res["stdin_has_close"] = hasattr(sys.stdin, "close")
    res["plain_python"] = search_process.plain_python()
    res["interpreter"] = search_process.interpreter()
    doc = App.newDocument("GuiSearch")
    view = Gui.ActiveDocument.ActiveView
    from pivy import coin          # 1.0: getSceneGraph needs pivy loaded
    graph = view.getSceneGraph()

    # --- sizes refused as typed, the estimate, the panel's width
    bar = doc.addObject("Part::Box", "Bar")
    bar.Length, bar.Width, bar.Height = 300, 100, 50
    doc.recompute()
    # FreeCAD 1.1 animates camera moves: a saveImage straight after one drew the
    # model from the front, as the animation had not run yet
    view.setAnimationEnabled(False)
    view.viewIsometric()
    view.fitAll()
    before = [o.Name for o in doc.Objects]
    panel = open_panel(bar)
    pump(0.5)
    res["estimate_initial"] = panel.estimate.text()
    mw = Gui.getMainWindow()
    combo = [d for d in mw.findChildren(QtGui.QDockWidget) if d.objectName() == "Combo View"]
    res["combo_width"] = combo[0].width() if combo else None
    res["form_min_width"] = panel.form.minimumSizeHint().width()
    # every field whole within the panel's width, and no scroll area inside FreeCAD's own
    res["fields_clipped"] = [
        type(w).__name__ for kind in (QtGui.QComboBox, QtGui.QAbstractSpinBox)
        for w in panel.form.findChildren(kind)
        if w.mapTo(panel.form, QtCore.QPoint(w.width(), 0)).x() > panel.form.width()]
    res["own_scroll_areas"] = len(panel.form.findChildren(QtGui.QScrollArea))
    # each entry of the connector box shown whole in it (FreeCAD 1.1's panel cut one to 12
    # characters); the arrow and frame take about 30 px
    metrics = panel.kind.fontMetrics()
    res["kinds_cut"] = [panel.kind.itemText(i) for i in range(panel.kind.count())
                        if metrics.boundingRect(panel.kind.itemText(i)).width() + 30
                        > panel.kind.width()]
    res["kind_tips"] = [panel.kind.itemData(i, QtCore.Qt.ToolTipRole)
                        for i in range(panel.kind.count())]
    # by role: FreeCAD 1.1 adds the task dialog's buttons as its own, not as standard buttons
    def cancel_buttons():
        return [button for b in mw.findChildren(QtGui.QDialogButtonBox) if b.isVisible()
                for button in b.buttons()
                if b.buttonRole(button) == QtGui.QDialogButtonBox.RejectRole]
    # FreeCAD 1.1 slides its Tasks overlay in: whole once the slide is over
    wait_for(lambda: any(b.visibleRegion().boundingRect().width() == b.width()
                         for b in cancel_buttons()), 3.0)
    cancel = cancel_buttons()
    res["cancel_visible"] = [(b.visibleRegion().boundingRect().width(), b.width()) for b in cancel]
    status_top = panel.status.mapTo(panel.form, QtCore.QPoint(0, 0)).y()
    res["status_in_view"] = status_top < 10 and panel.status.isVisible()
    panel.size[0].setValue(0.0)
    res["zero"] = {"estimate": panel.estimate.text(), "accepted": panel.accept(),
                   "status": panel.status.text(), "running": panel.running}
    for box in panel.size:
        box.setValue(1.0)
    res["tiny"] = {"estimate": panel.estimate.text(), "accepted": panel.accept(),
                   "status": panel.status.text(), "running": panel.running,
                   "least": panel.geometry.least((1.0, 1.0, 1.0))}
    panel.preset.setCurrentIndex([panel.preset.itemText(i) for i in
                                  range(panel.preset.count())].index("Prusa MINI (180 x 180 x 180 mm)"))
    res["valid_again"] = {"estimate": panel.estimate.text(),
                          "sizes": [b.value() for b in panel.size],
                          "theta0": panel.geometry.theta0(panel.printer()),
                          "least": panel.geometry.least(panel.printer())}
    res["objects_after_refusals"] = [o.Name for o in doc.Objects]

    # --- a chop with every setting changed, recorded as a macro line; re-run shows them all
    panel.beam.setValue(1)
    panel.spacing.setValue(10.0)
    panel.kind.setCurrentIndex([k for k, *_ in task_panel.TYPES].index("pentagon"))
    panel.radius.setValue(4.0)
    panel.min_radius.setValue(2.5)
    panel.length.setValue(7.0)
    panel.clearance.setValue(0.15)
    panel.depth_clearance.setValue(0.35)
    panel.min_wall.setValue(1.5)
    panel.seed.setValue(7)
    panel.labels.setChecked(False)
    panel.upright.setChecked(True)
    for box, v in zip(panel.up, (0.0, 1.0, 0.0)):
        box.setValue(v)
    panel.structure.setValue(0.5)
    for name, v in (("util", 0.1), ("seam", 0.2), ("symmetry", 0.0)):
        panel.weights[name].setValue(v)
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(bar, "Face1")
    panel.avoid_button.click()
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(bar, "Face3")
    Gui.Selection.addSelection(bar, "Face4")
    panel.prefer_button.click()
    chosen = panel.options()
    res["chosen"] = chosen
    panel.accept()
    res["fields_enabled_while_searching"] = panel.fields.isEnabled()
    res["chop_done"] = wait_done(panel, 240)
    res["chop_status"] = panel.status.text() if task_panel.ACTIVE else "closed"
    # shown by the panel (isHidden: its own flag; whether FreeCAD 1.1's combo view shows its
    # Tasks tab just then is FreeCAD's)
    res["chop_result"] = panel.result.text() if not panel.result.isHidden() else None
    chop = panel.chop
    res["undo_after_chop"] = list(doc.UndoNames)[:1]
    res["kept_by_ok"] = panel.accept() is True and not task_panel.ACTIVE
    res["pieces"] = len(document.pieces_of(chop)) if chop else 0
    res["plan"] = json.loads(chop.Plan) if chop else None
    text = console_text()
    lines = [l for l in text.splitlines() if "ChopperWorkbench.cad.document.chop(" in l]
    res["console_chop_lines"] = len(lines)
    res["console_has_import"] = "import ChopperWorkbench.cad.document" in text
    if chop is not None:
        res["labels_prop"] = chop.Labels
        chop.ViewObject.Proxy.doubleClicked(chop.ViewObject)
        again = task_panel.ACTIVE[0]
        res["rerun_options"] = again.options()
        res["rerun_preset"] = again.preset.currentText()
        res["rerun_last_result"] = [w.text() for w in again.form.findChildren(QtGui.QLabel)
                                    if w.text().startswith("Last result")]
        again.reject()
        # The recorded line, run as a macro would (after undoing the chop), builds the same
        # Chop; without plan= it searches again, to the same plan.
        doc.undo()
        res["after_undo"] = [o.Name for o in doc.Objects]
        if lines:
            line = lines[-1].lstrip(">. ")
            namespace = {"App": App, "Gui": Gui}
            exec("import ChopperWorkbench.cad.document\n_chop = " + line, namespace)
            replayed = namespace["_chop"]
            res["replayed_plan"] = json.loads(replayed.Plan)
            res["replayed_pieces"] = len(document.pieces_of(replayed))
            document.remove_chop(replayed)
            searched = line.split(", plan=")[0] + ", **" + line.split("**", 1)[1]
            exec("_chop = " + searched, namespace)
            res["searched_again_cuts"] = json.loads(namespace["_chop"].Plan)["cuts"]
            document.remove_chop(namespace["_chop"])
    doc.recompute()

    # --- Cancel after the chop is shown removes it: the document is as it was
    objects, undo = [o.Name for o in doc.Objects], doc.UndoCount
    panel = open_panel(bar)
    panel.accept()
    wait_done(panel, 240)
    res["discard"] = {"made": panel.chop is not None, "panel_open": bool(task_panel.ACTIVE),
                      "objects_made": len(doc.Objects) - len(objects)}
    panel.reject()
    res["discard"].update(objects=[o.Name for o in doc.Objects] == objects,
                          undo=doc.UndoCount - undo, closed=not task_panel.ACTIVE,
                          source_visible=bar.ViewObject.Visibility,
                          recompute=doc.recompute())

    # --- the preview during a search, then Cancel: within a second, workers gone, preview gone
    ball = doc.addObject("Part::Sphere", "Ball")
    ball.Radius = 150
    doc.recompute()
    objects, undo = [o.Name for o in doc.Objects], doc.UndoCount
    res["undo_before_cancel"] = undo
    panel = open_panel(ball)
    for box in panel.size:
        box.setValue(100.0)
    panel.accept()
    res["preview_seen"] = wait_for(lambda: panel.preview is not None, 120)
    res["worker_pid"] = panel.job.worker.pid if panel.job.worker else None
    res["worker_folder"] = panel.job.worker.folder if panel.job.worker else None
    res["group_during_search"] = alive(res["worker_pid"]) if res["worker_pid"] else []
    if panel.preview is not None:
        node = panel.preview.node
        res["preview_planes"] = panel.preview.planes
        res["preview_in_graph"] = graph.findChild(node) >= 0
        res["objects_during_search"] = [o.Name for o in doc.Objects]
        res["undo_during_search"] = doc.UndoCount
        res["fields_enabled_during_search"] = panel.fields.isEnabled()
        res["status_during_search"] = panel.status.text()
        started = time.perf_counter()
        panel.reject()
        res["cancel_s"] = time.perf_counter() - started
        res["preview_after_cancel"] = graph.findChild(node) >= 0
        res["group_during_search"] = len(res["group_during_search"])
        # SIGKILL is sent to the group at once; its processes die as the kernel gets to them
        wait_for(lambda: not alive(res["worker_pid"]), 1.0)
        res["group_gone_s"] = time.perf_counter() - started
        res["worker_alive_after_cancel"] = alive(res["worker_pid"]) if res["worker_pid"] else None
        # its folder, with the temporary files of its own workers, is removed with it
        res["worker_folder_left"] = not wait_for(
            lambda: not os.path.exists(res["worker_folder"]), 5.0)
        res["panel_closed"] = not task_panel.ACTIVE
    res["objects_after_cancel"] = [o.Name for o in doc.Objects]
    res["objects_before_cancel"] = objects
    res["undo_after_cancel"] = doc.UndoCount - undo

    # --- "Use the best plan so far" during the search: that plan, finished, is chopped. A rod
    # 1000 mm long on a 100 mm printer: ten beam steps, each quick, so the search is still on
    # when the button is pressed after the first
    rod = doc.addObject("Part::Box", "Rod")
    rod.Length, rod.Width, rod.Height = 1000, 20, 20
    doc.recompute()
    panel = open_panel(rod)
    res["hurry_source"] = panel.source.Name
    for box in panel.size:
        box.setValue(100.0)
    panel.labels.setChecked(False)
    panel.accept()
    res["hurry_visible_during_search"] = wait_for(
        lambda: panel.progress is not None, 120) and panel.hurry.isVisible()
    panel.hurry.click()
    res["hurry_status"] = panel.status.text()
    wait_for(lambda: panel.chop is not None or panel.error is not None, 600)
    res["hurry_error"] = str(panel.error) if panel.error is not None else None
    if panel.chop is not None:
        res["hurry_stopped"] = panel.chop.SearchStopped
        res["hurry_fit"] = [p.FitsPrinter for p in document.pieces_of(panel.chop)]
        res["hurry_visible_after"] = panel.hurry.isVisible()
        panel.accept()                          # OK keeps it
    else:
        panel.reject()

    # --- the document API from FreeCAD's own Python: ChopJob(obj).run() finishes
    started = time.perf_counter()
    job = document.ChopJob(bar, document.default_settings(
        document.ConnectorSettings(), (180.0, 180.0, 180.0)))
    job.run()
    res["chopjob"] = {"seconds": time.perf_counter() - started, "leaves": len(job.plan.leaves)}
    # and where no interpreter is found: in this process, on one core, saying so
    search_process._FOUND[sys.prefix] = (None, "none for this test")
    try:
        started = time.perf_counter()
        job = document.ChopJob(bar, document.default_settings(
            document.ConnectorSettings(), (180.0, 180.0, 180.0)))
        job.run()
        res["chopjob_here"] = {"seconds": time.perf_counter() - started,
                               "leaves": len(job.plan.leaves)}
    finally:
        del search_process._FOUND[sys.prefix]

    # --- the search time of the panel on the shelf bracket, default settings
    import Part
    shape = Part.read(os.environ["CHOPPER_BRACKET"])
    bracket = doc.addObject("Part::Feature", "Bracket")
    bracket.Shape = shape
    doc.recompute()
    panel = open_panel(bracket)
    printer = json.loads(os.environ["CHOPPER_BRACKET_PRINTER"])
    panel.preset.setCurrentIndex(panel.preset.count() - 1)
    for box, v in zip(panel.size, printer):
        box.setValue(v)
    res["bracket_estimate"] = panel.estimate.text()
    seen = []
    original = panel._progress
    panel._progress = lambda p: (seen.append(time.perf_counter()), original(p))
    import resource
    cpu = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    res["load_before_bracket"] = os.getloadavg()
    started = time.perf_counter()
    panel.accept()
    wait_for(lambda: not panel.running, 400)
    res["bracket_search_s"] = time.perf_counter() - started
    res["bracket_cpu_s"] = [resource.getrusage(w).ru_utime + resource.getrusage(w).ru_stime
                            - c.ru_utime - c.ru_stime
                            for w, c in zip((resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN), cpu)]
    res["bracket_steps"] = len(seen)
    res["bracket_worker_search_s"] = panel.progress.elapsed_s if panel.progress else None
    wait_done(panel, 200)
    res["bracket_plan"] = json.loads(panel.chop.Plan) if panel.chop else None
    res["bracket_status"] = panel.status.text() if task_panel.ACTIVE else "closed"
    panel.accept()
except Exception:
    res["errors"].append(traceback.format_exc())
finally:
    with open(os.environ["CHOPPER_GUI_OUT"], "w") as f:
        json.dump(res, f, indent=1)
    os._exit(0)
'''


@pytest.fixture(scope="module")
def gui(tmp_path_factory):
    """One FreeCAD GUI run of GUI_SCRIPT: its result dict."""
    work = tmp_path_factory.mktemp("gui_search")
    result, _ = run_gui_script(GUI_SCRIPT, work, TIMEOUT_S, {
        "CHOPPER_BRACKET": str(BRACKET), "CHOPPER_BRACKET_PRINTER": json.dumps(BRACKET_PRINTER)})
    assert result["boxes"] == [], result["boxes"]
    # the Report view's lines, from FreeCAD's log file (1.1 does not echo them on stdout)
    log = (work / "freecad.log").read_text(errors="replace")
    result["stage_lines"] = [line for line in log.splitlines()
                             if "Chopper:" in line and re.search(r"search|cutting", line)]
    return result


def test_use_the_best_plan_so_far_chops_it_finished(gui):
    assert gui["hurry_visible_during_search"] is True
    assert "Finishing the best plan so far" in gui["hurry_status"]
    assert gui["hurry_error"] is None
    assert gui["hurry_stopped"] == "asked"                  # the worker was told, and said so
    assert gui["hurry_source"] == "Rod"
    assert len(gui["hurry_fit"]) >= 10 and all(gui["hurry_fit"])     # 1000 mm in 100 mm pieces
    assert gui["hurry_visible_after"] is False


def test_search_runs_in_a_worker_process_of_freecads_python(gui):
    # Inside FreeCAD the search cannot start its own workers (its stdin has no close()) ...
    assert gui["stdin_has_close"] is False and gui["plain_python"] is False
    # ... so it runs in a Python of FreeCAD's version beside it.
    python, why = gui["interpreter"]
    assert python and why == "", why


def test_sizes_are_refused_as_typed(gui):
    assert "At least" in gui["estimate_initial"]
    zero = gui["zero"]
    assert "more than 0 mm" in zero["estimate"]
    assert zero["accepted"] is False and zero["running"] is False
    assert "more than 0 mm" in zero["status"]
    tiny = gui["tiny"]
    assert tiny["least"] > 300 and str(tiny["least"]) in tiny["estimate"]
    assert tiny["accepted"] is False and tiny["running"] is False
    assert str(tiny["least"]) in tiny["status"]
    valid = gui["valid_again"]
    assert valid["sizes"] == [180.0, 180.0, 180.0]
    # 300 x 100 x 50 mm: 1.5e6 mm³ fits one 180 mm cube by volume; its box needs 2 of them.
    assert valid["least"] == 1 and valid["theta0"] == 2
    assert "At least 1 piece (by volume)" in valid["estimate"]         # one, not "1 pieces"
    assert "spans 2 printer volumes" in valid["estimate"] and "Θ" not in valid["estimate"]
    assert gui["objects_after_refusals"] == ["Bar"]


def test_panel_fits_the_combo_view_with_status_on_top(gui):
    assert gui["cancel_visible"], "no Cancel button found"
    for shown, width in gui["cancel_visible"]:
        assert shown == width, "the Cancel button is cut off: %d of %d px shown" % (shown, width)
    assert gui["combo_width"] is None or gui["form_min_width"] <= gui["combo_width"]
    assert gui["status_in_view"] is True
    assert gui["fields_clipped"] == [] and gui["own_scroll_areas"] == 0
    assert gui["kinds_cut"] == [], "connector kinds cut off in their box"
    assert all(gui["kind_tips"]), "each connector kind says what it makes"


def test_chop_is_recorded_and_rerun_restores_every_setting(gui):
    assert gui["chop_done"] is True
    assert gui["fields_enabled_while_searching"] is False
    assert gui["undo_after_chop"] == ["Chop"], gui["chop_status"]
    assert gui["pieces"] >= 2 and gui["labels_prop"] is False
    # The panel stays open on the result: pieces, connectors and the objective's terms (the
    # paper's user study found people read them); OK keeps it.
    assert f"into {gui['pieces']} pieces" in gui["chop_status"], gui["chop_status"]
    assert gui["chop_result"] and "f = " in gui["chop_result"] and "part " in gui["chop_result"]
    assert gui["kept_by_ok"] is True
    chosen, rerun = gui["chosen"], gui["rerun_options"]
    assert chosen["avoid"] == ["Face1"] and chosen["prefer"] == ["Face3", "Face4"]
    assert chosen["upright"] == [0.0, 1.0, 0.0] and chosen["seed"] == 7
    assert rerun == chosen
    assert gui["rerun_preset"] == "Prusa MINI (180 x 180 x 180 mm)"     # its size shown
    assert gui["rerun_last_result"] and "f = " in gui["rerun_last_result"][0]
    # The macro line: the same pipeline, giving the same Chop, and without the plan the same
    # search.
    assert gui["console_chop_lines"] >= 1 and gui["console_has_import"] is True
    # the stages' times in the Report view, the search apart from the cutting
    stages = "\n".join(gui["stage_lines"])
    assert re.search(r"Chopper: search [0-9.]+ s \(first plan after [0-9.]+ s\); objective",
                     stages), stages
    assert re.search(r"connectors [0-9.]+ s, cutting [0-9.]+ s", stages), stages
    assert gui["after_undo"] == ["Bar"]
    assert gui["replayed_plan"] == gui["plan"]
    assert gui["replayed_pieces"] == gui["pieces"]
    assert gui["searched_again_cuts"] == gui["plan"]["cuts"]


def test_cancel_on_the_result_removes_the_chop(gui):
    d = gui["discard"]
    assert d["made"] is True and d["panel_open"] is True and d["objects_made"] > 0
    assert d["objects"] is True and d["undo"] == 0 and d["closed"] is True
    assert d["source_visible"] is True and d["recompute"] == 0


def test_preview_during_the_search_and_cancel_within_a_second(gui):
    assert gui["preview_seen"] is True
    assert gui["preview_planes"] >= 1 and gui["preview_in_graph"] is True
    # the quick first plan's line, or a beam step's
    assert re.match(r"(A first plan: \d+ pieces|Step \d+: )", gui["status_during_search"])
    assert gui["fields_enabled_during_search"] is False
    # the preview is no document object and no undo step
    assert gui["objects_during_search"] == gui["objects_before_cancel"]
    assert gui["undo_during_search"] == gui["undo_before_cancel"]
    print("Cancel returned in %.3f s" % gui["cancel_s"])
    assert gui["cancel_s"] <= 1.0      # the bound (bench/memory.md: ~0.05 s, quiet)
    # the worker and its pool (2 cores here) were running, and are gone
    assert gui["worker_pid"] and gui["group_during_search"] >= 2
    assert gui["worker_alive_after_cancel"] == []
    assert gui["worker_folder"] and not gui["worker_folder_left"]
    print("the worker's process group was gone %.3f s after Cancel" % gui["group_gone_s"])
    assert gui["preview_after_cancel"] is False and gui["panel_closed"] is True
    assert gui["objects_after_cancel"] == gui["objects_before_cancel"]
    assert gui["undo_after_cancel"] == 0


def test_chopjob_run_inside_freecad_finishes(gui):
    for key in ("chopjob", "chopjob_here"):
        assert gui[key]["leaves"] == 2, gui[key]
        assert gui[key]["seconds"] < 120, gui[key]
    print("ChopJob.run inside FreeCAD: %.1f s in a worker process, %.1f s in FreeCAD's own"
          % (gui["chopjob"]["seconds"], gui["chopjob_here"]["seconds"]))


def test_gui_search_time_against_the_command_line(gui, tmp_path):
    """The same model and settings through `chopper chop`: the same plan; the times are
    printed (the machine is shared: no ratio is asserted)."""
    assert gui["bracket_plan"] is not None, gui["bracket_status"]
    out = tmp_path / "out"
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "ChopperWorkbench.cli", "chop", str(BRACKET),
                    "--printer", "x".join("%g" % v for v in BRACKET_PRINTER), "--out", str(out),
                    "--quiet"], check=True, cwd=REPO, timeout=600)
    wall = time.perf_counter() - started
    report = json.loads((out / "report.json").read_text())
    cli = report["timings_s"]["search"]
    assert len(report["cuts"]) == len(gui["bracket_plan"]["cuts"])
    for mine, theirs in zip(gui["bracket_plan"]["cuts"], report["cuts"]):
        assert mine["normal"] == pytest.approx(theirs["normal"], abs=1e-9)
        assert mine["offset_mm"] == pytest.approx(theirs["offset_mm"], abs=1e-6)
    print("shelf bracket, %s mm printer: search %.1f s in the GUI (OK to result, %d steps), "
          "%.1f s by the command line (its whole run %.1f s): GUI / CLI = %.2f"
          % ("x".join("%g" % v for v in BRACKET_PRINTER), gui["bracket_search_s"],
             gui["bracket_steps"], cli, wall, gui["bracket_search_s"] / cli))
    print("of which the worker's search itself %.1f s; CPU during it: FreeCAD %.1f s, "
          "the worker and its pool %.1f s; load before %s"
          % (gui["bracket_worker_search_s"], *gui["bracket_cpu_s"], gui["load_before_bracket"]))
    print("estimate shown: " + gui["bracket_estimate"])


def test_worker_process_finds_the_plan_of_the_search_in_process():
    """Headless: cad.search_process's worker, run by this Python, gives the plan the search in
    this process gives, and its progress, with the best tree's cuts."""
    import trimesh
    from ChopperWorkbench.cad import search_process
    from ChopperWorkbench.core.part import prepare_mesh
    from ChopperWorkbench.core.search import SearchSettings, search
    box = trimesh.creation.box((300, 120, 80))
    mesh = prepare_mesh(box.vertices, box.faces)
    settings = SearchSettings(printer=(120, 120, 120), beam_width=2, normal_count=25)
    here = search(mesh, settings)
    seen = []
    there = search_process.run_worker(mesh, settings, sys.executable, seen.append)
    assert there.to_dict() == here.to_dict()
    assert [p.step for p in seen] == [0, 1, 2]          # 0: the quick plan
    assert 0 < there.first_plan_s <= seen[0].elapsed_s + 1e-6
    assert len(seen[-1].cuts) == len(here.cuts) == 2
    assert seen[-1].cuts[0][0] == pytest.approx(here.cuts[0].normal)
