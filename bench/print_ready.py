"""`make bench-print`: what the print-ready output does on the sample bracket and three corpus
cases (a CAD chair, a scanned mesh, a thin-walled housing), each through `chopper chop` at the
defaults: plates, bed use, the support area in the chosen print poses against the plain fitting
poses of the same pieces, pieces on a flat / on a cut face, labels debossed and skipped. Writes
bench/print_ready.md and .json, and docs/images/assembly_bracket.png (the bracket's assembly
sheet, drawn by rsvg-convert from its assembly.svg).

Usage: python bench/print_ready.py [--out DIR] [--timeout S]"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from bench.run import ROOT, corpus_cases, measured_commit, run_case, solid_reports  # noqa: E402

SAMPLE = {"file": os.path.join(ROOT, "samples", "shelf_bracket.step"), "scale": 1.0,
          "printer_mm": [200, 200, 200], "expect": "chop"}
CORPUS_CASES = ("freecadlib_SimpleChair.step", "stanford-bunny.obj", "electronics_housing.stl")
IMAGE = os.path.join(ROOT, "docs", "images", "assembly_bracket.png")


def row_of(case, timeout, workdir):
    row = run_case(case, [], timeout, workdir)
    reports = solid_reports(row["out"])
    row["case"] = os.path.basename(case["file"])
    if not reports:
        return row, None
    summaries = [r["print"] for r in reports]
    plates = [p for r in reports for p in r["plates"]["plates"]]
    notes = [n for r in reports for p in r["pieces"] for n in p.get("labels", [])]
    row.update(pieces=sum(s["pieces"] for s in summaries),
               pins=sum(bool(p.get("pin")) for r in reports for p in r["pieces"]),
               plates=len(plates),
               bed_fraction=sum(p["bed_fraction"] for p in plates) / max(1, len(plates)),
               support_mm2=sum(s["support_area_mm2"] for s in summaries),
               plain_support_mm2=sum(s["plain_pose_support_area_mm2"] for s in summaries),
               flat=sum(s["pieces_on_a_flat_face"] for s in summaries),
               on_cut=sum(s["pieces_on_a_cut_face"] for s in summaries),
               labels=sum("skipped" not in n for n in notes),
               labels_skipped=sum("skipped" in n for n in notes))
    return row, row["out"]


def write(rows, folder, commit):
    with open(os.path.join(folder, "print_ready.json"), "w") as f:
        json.dump(rows, f, indent=1)
    with open(os.path.join(folder, "print_ready.md"), "w") as f:
        f.write(f"Measured at commit {commit} by `make bench-print` (one run each, defaults).\n\n"
                "Support: area (cm²) of the faces steeper than 45° from vertical that face down "
                "and are not on the bed, in the chosen print poses and in the plain fitting "
                "poses (PrintRotation) of the same pieces. Bed use: the pieces' footprints over "
                "the bed's area, mean over the plates.\n\n"
                "| model | exit | pieces | pins | plates | bed use | support cm² chosen | "
                "support cm² plain | on a flat face | on a cut face | labels | labels skipped "
                "| wall s |\n" + "|---" * 13 + "|\n")
        for r in rows:
            if "pieces" not in r:
                f.write(f"| {r['case']} | {r['exit']} |" + " – |" * 11 + "\n")
                continue
            f.write(f"| {r['case']} | {r['exit']} | {r['pieces']} | {r['pins']} | "
                    f"{r['plates']} | {100 * r['bed_fraction']:.0f} % | "
                    f"{r['support_mm2'] / 100:.0f} | {r['plain_support_mm2'] / 100:.0f} | "
                    f"{r['flat']} | {r['on_cut']} | {r['labels']} | {r['labels_skipped']} | "
                    f"{r['wall_s']:.1f} |\n")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--timeout", type=float, default=1500)
    args = parser.parse_args()
    commit = measured_commit()
    cases = [SAMPLE] + [c for c in corpus_cases() if os.path.basename(c["file"]) in CORPUS_CASES]
    rows = []
    with tempfile.TemporaryDirectory() as workdir:
        for case in cases:
            row, out = row_of(case, args.timeout, workdir)
            rows.append({k: v for k, v in row.items() if k not in ("out", "terms")})
            print(json.dumps(rows[-1]), flush=True)
            if case is SAMPLE and out:
                if not shutil.which("rsvg-convert"):
                    sys.exit("rsvg-convert not found: apt-get install librsvg2-bin")
                subprocess.run(["rsvg-convert", "-w", "1000", "-b", "white", "-o", IMAGE,
                                os.path.join(out, "assembly.svg")], check=True)
            write(rows, args.out, commit)
    print(f"written to {args.out}/print_ready.md, print_ready.json and {IMAGE}")


if __name__ == "__main__":
    main()
