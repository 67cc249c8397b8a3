"""`make bench-print [BASELINE=commit]`: how the pieces print, judged by a real slicer. The sample
bracket and corpus cases (a CAD chair, a scanned mesh, a thin-walled housing) are chopped at the
defaults by a checkout's command line; every plate it writes is sliced by PrusaSlicer with its
stock PLA profile (bench/slicer.py), with supports and without. Per model: pieces, plates and
the footprint bound (the pieces' outline areas over the bed, rounded up), print hours, filament,
the share of it that is support, plates that will not slice without supports (a piece not
sitting on the bed), labels skipped. Writes bench/print.json (and print-baseline.json for
--checkout's run) and bench/print.md with both side by side; docs/images/assembly_bracket.png
(the bracket's assembly sheet, drawn by rsvg-convert).

Usage: python bench/print.py [--out DIR] [--checkout DIR] [--only NAME ...] [--timeout S]"""

import argparse
import glob
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, HERE)
from bench import slicer  # noqa: E402
from bench.run import CORPUS, ROOT, measured_commit  # noqa: E402

CASES = [  # name, model, scale, printer
    ("bracket", os.path.join(ROOT, "samples", "shelf_bracket.step"), 1.0, (200, 200, 200)),
    ("chair", "freecadlib_SimpleChair.step", None, None),     # corpus cases (cases.json)
    ("bunny", "stanford-bunny.obj", None, None),
    ("housing", "electronics_housing.stl", None, None),
]
IMAGE = os.path.join(ROOT, "docs", "images", "assembly_bracket.png")


def _corpus_case(model):
    """Scale and printer of a corpus model, from its case in cases.json."""
    with open(os.path.join(CORPUS, "cases.json")) as f:
        cases = json.load(f)["cases"]
    case = next(c for c in cases if os.path.basename(c["file"]) == model)
    return case["scale"], tuple(case["printer_mm"]), os.path.join(CORPUS, case["file"])


def chop(checkout, model, scale, printer, out, timeout):
    env = dict(os.environ, PYTHONPATH=checkout)
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "ChopperWorkbench.cli", "chop", model,
                           "--scale", str(scale), "--printer", "x".join(f"{v:g}" for v in printer),
                           "--out", out, "--overwrite", "--quiet"], cwd=checkout, env=env,
                          capture_output=True, text=True, timeout=timeout)
    return done.returncode, time.perf_counter() - started, done.stderr.strip()


def judge(out, printer):
    """What the slicer makes of the plates of one chop in ``out``."""
    with open(os.path.join(out, "report.json")) as f:
        report = json.load(f)
    plates = sorted(glob.glob(os.path.join(out, "plates", "plate_*.3mf")),
                    key=lambda p: int(p.rsplit("_", 1)[1].split(".")[0]))

    def both(plate):
        sliced = slicer.slice_plate(plate, printer)
        try:
            slicer.slice_plate(plate, printer, supports=False)
            sliced["without_supports"] = None
        except slicer.SliceError as error:
            sliced["without_supports"] = str(error)
        return sliced

    with ThreadPoolExecutor(2) as pool:
        sliced = list(pool.map(both, plates))
    bed = report["plates"]["bed_mm"]
    used = sum(p["bed_area_used_mm2"] for p in report["plates"]["plates"])
    filament = sum(s["filament_m"] for s in sliced)
    notes = [n for p in report["pieces"] for n in p.get("labels", [])]
    return {"pieces": sum(p["name"].startswith("Piece") for p in report["pieces"]),
            "glued": len(report["sections_without_connector"]),
            "plates": len(plates), "footprint_bound": math.ceil(used / (bed[0] * bed[1])),
            "hours": sum(s["hours"] for s in sliced), "filament_m": filament,
            "support_share": sum(s["support_m"] for s in sliced) / filament,
            "plate_support_shares": [round(s["support_share"], 3) for s in sliced],
            "not_without_supports": sum(s["without_supports"] is not None for s in sliced),
            "labels_skipped": sum("skipped" in n for n in notes)}


def measure(checkout, only, timeout):
    rows = []
    for name, model, scale, printer in CASES:
        if only and name not in only:
            continue
        if scale is None:
            scale, printer, model = _corpus_case(model)
        with tempfile.TemporaryDirectory(prefix="chopper-print-") as out:
            code, wall, errors = chop(checkout, model, scale, printer, out, timeout)
            row = {"model": name, "exit": code, "wall_s": wall}
            if os.path.isfile(os.path.join(out, "report.json")):
                row.update(judge(out, printer))
                if name == "bracket" and checkout == ROOT and shutil.which("rsvg-convert"):
                    subprocess.run(["rsvg-convert", "-w", "1000", "-b", "white", "-o", IMAGE,
                                    os.path.join(out, "assembly.svg")], check=True)
            else:
                row["error"] = errors.splitlines()[-1] if errors else ""
        print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


def _cell(row, key, text, baseline):
    if key not in row:
        return "–"
    value = text(row[key])
    if baseline and key in baseline:
        value += f" (was {text(baseline[key])})"
    return value


COLUMNS = [("pieces", "pieces", str), ("glued", "glued sections", str),
           ("plates", "plates", str), ("footprint_bound", "footprint bound", str),
           ("hours", "print h", lambda v: f"{v:.1f}"),
           ("filament_m", "filament m", lambda v: f"{v:.0f}"),
           ("support_share", "support", lambda v: f"{100 * v:.1f} %"),
           ("not_without_supports", "plates that need supports to slice", str),
           ("labels_skipped", "labels skipped", str)]


def write_table(folder, rows, commit, baseline):
    old = {r["model"]: r for r in baseline["rows"]} if baseline else {}
    lines = [f"Measured at {commit}" + (f" against {baseline['commit']}" if baseline else "")
             + " by `make bench-print`, one chop each at the defaults, 2 cores. Every plate "
             "sliced by PrusaSlicer 2.5 (the CLI, stock profile: 0.20mm QUALITY @MK3, "
             "Prusament PLA, supports where its 50° threshold wants them, bed and height set "
             "to the chop's printer). Support: the share of all filament extruded as support "
             "material or its interface. 'footprint bound': the pieces' outline areas over the "
             "bed's, rounded up (no packing needs fewer plates).", "",
             "| model | " + " | ".join(title for _, title, _ in COLUMNS) + " |",
             "|---" * (len(COLUMNS) + 1) + "|"]
    for row in rows:
        before = old.get(row["model"])
        lines.append(f"| {row['model']} | " + " | ".join(
            _cell(row, key, text, before) for key, _, text in COLUMNS) + " |")
    with open(os.path.join(folder, "print.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--checkout", help="also measure this checkout (the baseline)")
    parser.add_argument("--only", nargs="*", default=[])
    parser.add_argument("--timeout", type=float, default=1800)
    args = parser.parse_args()
    missing = slicer.available()
    if missing:
        sys.exit(f"bench-print: {missing}")
    baseline = None
    if args.checkout:
        baseline = {"commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"],
                                             cwd=args.checkout, capture_output=True,
                                             text=True).stdout.strip(),
                    "rows": measure(os.path.abspath(args.checkout), args.only, args.timeout)}
        with open(os.path.join(args.out, "print-baseline.json"), "w") as f:
            json.dump(baseline, f, indent=1)
    commit = measured_commit()
    rows = measure(ROOT, args.only, args.timeout)
    with open(os.path.join(args.out, "print.json"), "w") as f:
        json.dump({"commit": commit, "rows": rows}, f, indent=1)
    if baseline is None and os.path.isfile(os.path.join(args.out, "print-baseline.json")):
        with open(os.path.join(args.out, "print-baseline.json")) as f:
            baseline = json.load(f)
    write_table(args.out, rows, commit, baseline)
    print(f"written to {args.out}/print.md and print.json")


if __name__ == "__main__":
    main()
