"""`make bench-memory`: memory of one long FreeCAD session, two ways. Ten chops of the sample
bracket (1) in one Python process through the document API the GUI uses (cad.document.chop_job
→ run → build, then the export the GUI's Export writes), and (2) in the FreeCAD GUI itself,
under Xvfb, as a user makes them: the Chop panel's OK (the search runs in its worker process),
OK on the result, the export, the document closed. Each in a new document closed after it;
the process's resident memory (VmRSS) after each, and its peak (VmHWM). A leak shows as a rise
chop after chop. Each chop's search time too, both ways: the GUI's worker against the headless
search (the command line's), the ratio README quotes; then, in the GUI, searches cancelled
(Cancel latency). Writes bench/memory.md and memory.json stamped with the commit measured.

Usage: python bench/memory.py [--out DIR] [--chops N]"""

import argparse
import gc
import json
import math
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from bench.run import ROOT, measured_commit  # noqa: E402

MODEL = os.path.join(ROOT, "samples", "shelf_bracket.step")
PRINTER = (200.0, 200.0, 200.0)
CANCELS = 5           # GUI searches cancelled after their first step, after the chops

# The same chops in FreeCAD's GUI: the panel as a user drives it. $MEMORY_OUT gets the rows.
GUI_SCRIPT = r'''
import gc, json, os, tempfile, time, traceback
import FreeCAD as App
import FreeCADGui as Gui
from PySide import QtGui

def status_mb(field):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0

def live_in_group(group):
    """Whether a process of the group still runs (a killed one is a zombie until its parent,
    init for the worker's own workers, reaps it: it has ended)."""
    for entry in os.listdir("/proc"):
        try:
            with open("/proc/%s/stat" % entry) as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[2]) == group and fields[0] != "Z":
            return True
    return False

def pump_until(condition, seconds):
    end = time.perf_counter() + seconds
    while not condition() and time.perf_counter() < end:
        QtGui.QApplication.processEvents()
        time.sleep(0.05)
    return condition()

res = {"rows": [], "errors": []}
try:
    Gui.activateWorkbench("ChopperWorkbench")
    import Part
    from ChopperWorkbench.gui import task_panel
    from ChopperWorkbench.cad import document, export
    printer = json.loads(os.environ["MEMORY_PRINTER"])
    scratch = tempfile.mkdtemp()
    import numpy
    res["numpy"] = numpy.__version__          # the worker's too: it has FreeCAD's sys.path
    res["rows"].append({"chop": 0, "seconds": 0.0, "rss_mb": status_mb("VmRSS"), "pieces": 0})
    for k in range(1, int(os.environ["MEMORY_CHOPS"]) + 1):
        started = time.perf_counter()
        doc = App.newDocument("Memory%d" % k)
        source = doc.addObject("Part::Feature", "Bracket")
        source.Shape = Part.read(os.environ["MEMORY_MODEL"])
        doc.recompute()
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(source)
        Gui.runCommand("Chopper_Chop")
        panel = task_panel.ACTIVE[0]
        panel.preset.setCurrentIndex(panel.preset.count() - 1)      # Custom
        for box, v in zip(panel.size, printer):
            box.setValue(v)
        ok = time.perf_counter()
        panel.accept()
        if not pump_until(lambda: not (panel.running or panel.timer.isActive()), 900):
            raise RuntimeError("chop %d did not finish" % k)
        to_result = time.perf_counter() - ok
        search_s = panel.progress.elapsed_s          # the worker's own search
        if panel.chop is None:
            raise RuntimeError("chop %d: %s" % (k, panel.status.text()))
        pieces = len(document.pieces_of(panel.chop))
        export.export_chop(panel.chop, os.path.join(scratch, "chop%d" % k))
        panel.accept()                       # OK on the result: keep it
        App.closeDocument(doc.Name)
        del panel, source, doc
        gc.collect()
        pump_until(lambda: False, 0.5)       # let Qt delete what the closed document showed
        res["rows"].append({"chop": k, "seconds": time.perf_counter() - started,
                            "rss_mb": status_mb("VmRSS"), "pieces": pieces,
                            "search_s": search_s, "to_result_s": to_result})
    res["peak_mb"] = status_mb("VmHWM")
    # Cancel during the search (once its first step is in): until the panel is closed, and
    # until the worker's process group (it and its own workers) is gone.
    res["cancels"] = []
    for k in range(int(os.environ["MEMORY_CANCELS"])):
        doc = App.newDocument("Cancel%d" % k)
        source = doc.addObject("Part::Feature", "Bracket")
        source.Shape = Part.read(os.environ["MEMORY_MODEL"])
        doc.recompute()
        Gui.Selection.clearSelection()
        Gui.Selection.addSelection(source)
        Gui.runCommand("Chopper_Chop")
        panel = task_panel.ACTIVE[0]
        panel.preset.setCurrentIndex(panel.preset.count() - 1)
        for box, v in zip(panel.size, printer):
            box.setValue(v)
        panel.accept()
        if not pump_until(lambda: panel.progress is not None, 300):
            raise RuntimeError("cancel %d: no search step in 300 s" % k)
        group = panel.job.worker.pid
        started = time.perf_counter()
        panel.reject()
        closed = time.perf_counter() - started
        gone = pump_until(lambda: not live_in_group(group), 5.0)
        res["cancels"].append({"closed_s": closed, "panel_open": bool(task_panel.ACTIVE),
                               "gone_s": time.perf_counter() - started if gone else None})
        App.closeDocument(doc.Name)
except Exception:
    res["errors"].append(traceback.format_exc())
finally:
    with open(os.environ["MEMORY_OUT"], "w") as f:
        json.dump(res, f)
    os._exit(0)
'''


def status_mb(field):
    """A VmRSS/VmHWM line of /proc/self/status, in MB."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def in_process(App, chops):
    """(rows, peak MB) of ``chops`` chops through the document API in this process."""
    import Part
    from ChopperWorkbench.cad import document, export
    rows = [{"chop": 0, "seconds": 0.0, "rss_mb": status_mb("VmRSS"), "pieces": 0}]
    with tempfile.TemporaryDirectory() as scratch:
        for k in range(1, chops + 1):
            started = time.perf_counter()
            doc = App.newDocument(f"Memory{k}")
            source = doc.addObject("Part::Feature", "Bracket")
            source.Shape = Part.read(MODEL)
            job = document.chop_job(source, printer=PRINTER)
            steps = []
            job.run(progress=steps.append)
            chop = job.build(doc)
            pieces = len(document.pieces_of(chop))
            export.export_chop(chop, os.path.join(scratch, f"chop{k}"))
            App.closeDocument(doc.Name)
            del job, chop, source, doc
            gc.collect()
            rows.append({"chop": k, "seconds": time.perf_counter() - started,
                         "rss_mb": status_mb("VmRSS"), "pieces": pieces,
                         "search_s": steps[-1].elapsed_s})
            print(json.dumps(rows[-1]), flush=True)
    import numpy
    return rows, status_mb("VmHWM"), numpy.__version__


def searches(App, count):
    """Search seconds of ``count`` searches through the document API in this process."""
    import Part
    from ChopperWorkbench.cad import document
    seconds = []
    for k in range(count):
        doc = App.newDocument(f"Search{k}")
        source = doc.addObject("Part::Feature", "Bracket")
        source.Shape = Part.read(MODEL)
        steps = []
        document.chop_job(source, printer=PRINTER).search(progress=steps.append)
        App.closeDocument(doc.Name)
        seconds.append(steps[-1].elapsed_s)
    return seconds


def with_freecads_numpy(count):
    """(search seconds, numpy version) of ``count`` headless searches run as the GUI's worker
    runs: by the system's Python of this version, FreeCAD's modules and numpy first, this venv's
    packages after them (where FreeCAD puts AdditionalPythonPackages)."""
    import shutil
    import subprocess
    import sysconfig
    python = shutil.which("python%d.%d" % sys.version_info[:2], path="/usr/local/bin:/usr/bin")
    run = subprocess.run([python, os.path.abspath(__file__), "--searches", str(count),
                          "--after-path", sysconfig.get_paths()["purelib"]],
                         capture_output=True, text=True, check=True)
    result = json.loads(run.stdout.strip().splitlines()[-1])
    return result["search_s"], result["numpy"]


def in_gui(App, chops):
    """(rows, peak MB) of ``chops`` chops through the Chop panel in FreeCAD's GUI (Xvfb), with
    this Python's packages where the install hint puts them."""
    import sysconfig
    from tools import freecad_gui
    packages = freecad_gui.dependency_packages(sysconfig.get_paths()["purelib"],
                                               (int(v) for v in App.Version()[:2]))
    with tempfile.TemporaryDirectory() as work:
        out = os.path.join(work, "rows.json")
        _, output, _ = freecad_gui.run(
            GUI_SCRIPT, work, args=["-M", ROOT], packages=packages, timeout=600 * chops,
            env={"MEMORY_OUT": out, "MEMORY_CHOPS": str(chops), "MEMORY_MODEL": MODEL,
                 "MEMORY_CANCELS": str(CANCELS),
                 "MEMORY_PRINTER": json.dumps(PRINTER)})
        if not os.path.exists(out):
            raise SystemExit("the GUI run wrote no result; FreeCAD said:\n" + output[-3000:])
        with open(out) as f:
            result = json.load(f)
    if result["errors"]:
        raise SystemExit("the GUI run failed:\n" + "\n".join(result["errors"]))
    return (result["rows"], result["peak_mb"], result["numpy"]), result["cancels"]


def summary(rows, peak, numpy_version):
    second = rows[2]["rss_mb"] if len(rows) > 2 else rows[-1]["rss_mb"]
    last = rows[-1]["rss_mb"]
    per_chop = (last - second) / max(len(rows) - 3, 1)
    return (f"resident memory after the 2nd chop {second:.0f} MB, after the last {last:.0f} MB "
            f"({per_chop:+.1f} MB per chop from the 2nd on, {100 * (last / second - 1):+.0f} %); "
            f"peak {peak:.0f} MB; before the first chop {rows[0]['rss_mb']:.0f} MB; search "
            f"median {median(rows, 'search_s'):.1f} s (numpy {numpy_version})")


def median(rows, key):
    return statistics.median(r[key] for r in rows[1:])


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--chops", type=int, default=10)
    parser.add_argument("--searches", type=int, help=argparse.SUPPRESS)    # with_freecads_numpy
    parser.add_argument("--after-path", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.after_path:
        sys.path.append(args.after_path)
    from ChopperWorkbench.cad.freecad import ensure_freecad
    App = ensure_freecad()
    if args.searches:
        import numpy
        print(json.dumps({"search_s": searches(App, args.searches), "numpy": numpy.__version__}))
        return
    process = in_process(App, args.chops)
    gui, cancels = in_gui(App, args.chops)
    same_numpy, same_version = with_freecads_numpy(args.chops)
    runs = {"process": process, "gui": gui}
    commit = measured_commit()
    lines = [f"Measured at commit {commit} by `make bench-memory`: {args.chops} chops of "
             f"samples/shelf_bracket.step ({'x'.join(f'{v:g}' for v in PRINTER)} mm printer, "
             "default settings), each searched, built, exported and its document closed "
             f"(load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores).",
             "",
             f"- In one Python process through the document API (FreeCAD "
             f"{'.'.join(App.Version()[:3])} and the workbench imported first): "
             f"{summary(*runs['process'])}.",
             "- In the FreeCAD GUI under Xvfb, through the Chop panel (its search in a worker "
             f"process, not counted here): {summary(*runs['gui'])}; OK to the result shown, "
             f"median {median(runs['gui'][0], 'to_result_s'):.1f} s.",
             f"- The GUI's search against the headless one (the command line's: the same "
             f"search, forking its workers): the ratio of their medians "
             f"{median(runs['gui'][0], 'search_s') / median(runs['process'][0], 'search_s'):.2f}×."
             " The seconds are the search's own (its last progress step).",
             f"- The headless search run as the GUI's worker runs (the system's Python, "
             f"FreeCAD's numpy {same_version} first; {len(same_numpy)} searches): median "
             f"{statistics.median(same_numpy):.1f} s; the GUI's search against it "
             f"{median(runs['gui'][0], 'search_s') / statistics.median(same_numpy):.2f}×, "
             f"numpy {same_version} against {process[2]} "
             f"{statistics.median(same_numpy) / median(runs['process'][0], 'search_s'):.2f}×.",
             f"- Cancel during the GUI's search ({len(cancels)} times, once its first step was "
             "in): the panel closed in a median "
             f"{statistics.median(c['closed_s'] for c in cancels):.3f} s (at most "
             f"{max(c['closed_s'] for c in cancels):.3f} s), every process of the worker and "
             "its own workers ended (a zombie or gone) in at most "
             f"{max(c['gone_s'] or math.inf for c in cancels):.3f} s.", "",
             "| chop | pieces | search s | s | resident MB | GUI: pieces | search s | OK to "
             "result s | s | resident MB |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for mine, gui in zip(runs["process"][0], runs["gui"][0]):
        lines.append(f"| {mine['chop']} | {mine['pieces']} | {mine.get('search_s', 0):.1f} | "
                     f"{mine['seconds']:.1f} | {mine['rss_mb']:.0f} | {gui['pieces']} | "
                     f"{gui.get('search_s', 0):.1f} | {gui.get('to_result_s', 0):.1f} | "
                     f"{gui['seconds']:.1f} | {gui['rss_mb']:.0f} |")
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "memory.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(args.out, "memory.json"), "w") as f:
        json.dump({"commit": commit, "cancels": cancels,
                   "freecads_numpy": {"numpy": same_version, "search_s": same_numpy},
                   **{name: {"peak_mb": peak, "numpy": numpy_version, "rows": rows}
                      for name, (rows, peak, numpy_version) in runs.items()}},
                  f, indent=1)
    print("written to", os.path.join(args.out, "memory.md"))


if __name__ == "__main__":
    main()
