"""`make bench-edits`: the engineer's loop after a chop, headless and in the GUI. Each model is
chopped once through the document API the GUI uses (cad.document.chop, default settings), then,
in the same document: Clearance edited (0.2 → 0.3, 0.25, 0.35: each a recompute), the last edit
undone and redone (a recompute each). In the GUI (FreeCAD under Xvfb, the pieces shown) each
step's seconds include the redraw its recompute queues. Writes bench/edits.json with the seconds
of each step, stamped with the commit measured; with --baseline JSON (the same run on an earlier
commit) also bench/edits.md, the two side by side.

Usage: python bench/edits.py [--out DIR] [--models bracket,chair] [--baseline JSON] [--no-gui]"""

import argparse
import json
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, HERE)             # the checkout this file is in, before any installed copy
from bench.run import CORPUS, ROOT, measured_commit  # noqa: E402

MODELS = {
    "bracket": (os.path.join(ROOT, "samples", "shelf_bracket.step"), (200.0, 200.0, 200.0)),
    "chair": (os.path.join(CORPUS, "step", "freecadlib_SimpleChair.step"), (200.0, 200.0, 200.0)),
}
CLEARANCES = (0.3, 0.25, 0.35)

GUI_SCRIPT = r'''
import json, os, sys, traceback
try:
    sys.path.insert(0, os.environ["EDITS_ROOT"])
    import FreeCADGui as Gui
    from PySide import QtGui
    Gui.activateWorkbench("ChopperWorkbench")
    from bench import edits
    def settle():
        Gui.updateGui()
        QtGui.QApplication.processEvents()
    result = {"rows": [edits.measure(name, settle) for name in json.loads(os.environ["EDITS_MODELS"])]}
except Exception:
    result = {"error": traceback.format_exc()}
with open(os.environ["EDITS_OUT"], "w") as f:
    json.dump(result, f)
os._exit(0)
'''


def measure_in_gui(names):
    """measure() of each model in FreeCAD's GUI under Xvfb, with this Python's packages where
    the install hint puts them."""
    import sysconfig
    import tempfile
    from ChopperWorkbench.cad.freecad import ensure_freecad
    from tools import freecad_gui
    App = ensure_freecad()
    packages = freecad_gui.dependency_packages(sysconfig.get_paths()["purelib"],
                                               (int(v) for v in App.Version()[:2]))
    with tempfile.TemporaryDirectory() as work:
        out = os.path.join(work, "rows.json")
        _, output, _ = freecad_gui.run(
            GUI_SCRIPT, work, args=["-M", ROOT], packages=packages, timeout=1800 * len(names),
            env={"EDITS_OUT": out, "EDITS_ROOT": ROOT, "EDITS_MODELS": json.dumps(names)})
        if not os.path.exists(out):
            raise SystemExit("the GUI run wrote no result; FreeCAD said:\n" + output[-3000:])
        with open(out) as f:
            result = json.load(f)
    if "error" in result:
        raise SystemExit("the GUI run failed:\n" + result["error"])
    return result["rows"]


def measure(name, settle=lambda: None):
    """{model, pieces, connectors, chop_s, clearance_s [3], undo_s, redo_s}; ``settle()`` runs
    after each recompute, inside the time (the GUI's event loop: its redraw)."""
    from ChopperWorkbench.cad.freecad import ensure_freecad
    App = ensure_freecad()
    import Part
    from ChopperWorkbench.cad import document
    path, printer = MODELS[name]
    doc = App.newDocument("Edits")
    doc.UndoMode = 1
    source = doc.addObject("Part::Feature", "Model")
    source.Shape = Part.read(path)
    doc.recompute()
    start = time.perf_counter()
    chop = document.chop(source, printer=printer)
    row = {"model": name, "chop_s": time.perf_counter() - start,
           "pieces": len(document.pieces_of(chop)),
           "connectors": len(document.connectors_of(chop)), "clearance_s": []}
    for clearance in CLEARANCES:
        doc.openTransaction("Clearance")
        chop.Clearance = clearance
        doc.commitTransaction()
        start = time.perf_counter()
        doc.recompute()
        settle()
        row["clearance_s"].append(time.perf_counter() - start)
    for step in ("undo", "redo"):
        getattr(doc, step)()
        start = time.perf_counter()
        doc.recompute()
        settle()
        row[step + "_s"] = time.perf_counter() - start
    assert chop.Clearance.Value == CLEARANCES[-1]
    App.closeDocument(doc.Name)
    return row


def table(rows, baseline):
    before = {r["model"]: r for r in (baseline or {}).get("rows", [])}
    lines = ["| model | pieces | connectors | chop s | Clearance edit s (median of 3) | undo s "
             "| redo s |", "|---|---|---|---|---|---|---|"]

    def cell(row, key, base):
        value = statistics.median(row[key]) if isinstance(row[key], list) else row[key]
        if base is None:
            return f"{value:.1f}"
        old = statistics.median(base[key]) if isinstance(base[key], list) else base[key]
        return f"{value:.1f} (was {old:.1f}, {old / value:.1f}× faster)"

    for row in rows:
        base = before.get(row["model"])
        lines.append(f"| {row['model']} | {row['pieces']} | {row['connectors']} | "
                     + " | ".join(cell(row, k, base) for k in
                                  ("chop_s", "clearance_s", "undo_s", "redo_s")) + " |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--baseline", help="edits.json of the same run on an earlier commit")
    parser.add_argument("--no-gui", action="store_true", help="headless only")
    args = parser.parse_args()
    commit = measured_commit()
    names = args.models.split(",")
    rows = [measure(name) for name in names]
    if not args.no_gui:
        rows += [dict(row, model=row["model"] + " (GUI)") for row in measure_in_gui(names)]
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "edits.json"), "w") as f:
        json.dump({"commit": commit, "rows": rows}, f, indent=1)
    if args.baseline:
        with open(args.baseline) as f:
            baseline = json.load(f)
        with open(os.path.join(args.out, "edits.md"), "w") as f:
            f.write(f"Measured at commit {commit} by `make bench-edits`, against commit "
                    f"{baseline['commit']} (the same script, the same machine: 2 cores), "
                    "headless: each model chopped once through cad.document.chop at default "
                    "settings (200 mm printer), then Clearance set to "
                    + ", ".join(map(str, CLEARANCES)) + " (a recompute each), the last edit "
                    "undone and redone (a recompute each). Seconds of the recompute alone; "
                    "in the GUI (FreeCAD under Xvfb, '(GUI)' rows) with the redraw it "
                    "queues.\n\n"
                    + table(rows, baseline) + "\n")
    print(table(rows, None))


if __name__ == "__main__":
    main()
