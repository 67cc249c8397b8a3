"""`make bench-memory`: memory of one long FreeCAD session. Ten chops of the sample bracket in
one process through the document API the GUI uses (cad.document.chop_job → run → build, then
the export the GUI's Export writes), each in a new document closed after it; the process's
resident memory (VmRSS) after each, and its peak (VmHWM). A leak shows as a rise chop after
chop. Writes bench/memory.md and memory.json stamped with the commit measured.

Usage: python bench/memory.py [--out DIR] [--chops N]"""

import argparse
import gc
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from bench.run import ROOT, measured_commit  # noqa: E402

MODEL = os.path.join(ROOT, "samples", "shelf_bracket.step")


def status_mb(field):
    """A VmRSS/VmHWM line of /proc/self/status, in MB."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--chops", type=int, default=10)
    args = parser.parse_args()
    from ChopperWorkbench.cad.freecad import ensure_freecad
    App = ensure_freecad()
    import Part
    from ChopperWorkbench.cad import document, export
    rows = [{"chop": 0, "seconds": 0.0, "rss_mb": status_mb("VmRSS"), "pieces": 0}]
    with tempfile.TemporaryDirectory() as scratch:
        for k in range(1, args.chops + 1):
            started = time.perf_counter()
            doc = App.newDocument(f"Memory{k}")
            source = doc.addObject("Part::Feature", "Bracket")
            source.Shape = Part.read(MODEL)
            job = document.chop_job(source)
            job.run()
            chop = job.build(doc)
            pieces = len(document.pieces_of(chop))
            export.export_chop(chop, os.path.join(scratch, f"chop{k}"))
            App.closeDocument(doc.Name)
            del job, chop, source, doc
            gc.collect()
            rows.append({"chop": k, "seconds": time.perf_counter() - started,
                         "rss_mb": status_mb("VmRSS"), "pieces": pieces})
            print(json.dumps(rows[-1]), flush=True)
    peak = status_mb("VmHWM")
    commit = measured_commit()
    second, last = rows[2]["rss_mb"] if len(rows) > 2 else rows[-1]["rss_mb"], rows[-1]["rss_mb"]
    per_chop = (last - second) / max(len(rows) - 3, 1)
    lines = [f"Measured at commit {commit} by `make bench-memory`: {args.chops} chops of "
             "samples/shelf_bracket.step (200 mm printer, defaults) in one process, each "
             "searched, built, exported and its document closed.", "",
             f"Resident memory after the 2nd chop {second:.0f} MB, after the last "
             f"{last:.0f} MB ({per_chop:+.1f} MB per chop from the 2nd on); peak "
             f"{peak:.0f} MB. Before the first chop (FreeCAD and the workbench imported): "
             f"{rows[0]['rss_mb']:.0f} MB.", "",
             "| chop | pieces | s | resident MB |", "|---|---|---|---|"]
    lines += [f"| {r['chop']} | {r['pieces']} | {r['seconds']:.1f} | {r['rss_mb']:.0f} |"
              for r in rows]
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "memory.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(args.out, "memory.json"), "w") as f:
        json.dump({"commit": commit, "peak_mb": peak, "rows": rows}, f, indent=1)
    print("written to", os.path.join(args.out, "memory.md"))


if __name__ == "__main__":
    main()
