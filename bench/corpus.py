"""`make corpus`: every case of ../shared/corpus/cases.json through `chopper chop` with default
settings (only the case's --scale and --printer), each output checked independently by
tools/verify.py (valid closed pieces, fit by print_rotation, no overlap, volumes add up).

A case with cross-sections too thin for the smallest connector is chopped all the same, glued
there, and exits 2 (issue 4: non-zero unless --allow-missing-connectors): its pieces are
checked like any others and the glued sections counted. `expect: reject` cases must exit 2
with one line and no traceback. Writes bench/corpus.md and corpus.json.

Usage: python bench/corpus.py [--out DIR] [--only SUBSTRING ...] [--timeout S]"""

import argparse
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from bench.run import CORPUS, ROOT, corpus_cases, measured_commit, run_case, solid_reports  # noqa: E402
from tools import verify  # noqa: E402

def run(case, timeout, workdir):
    """The row of one case, run with its --scale and --printer only."""
    row = run_case(case, [], timeout, workdir)
    row["estimate_s"] = search_estimate(case)
    out = row.pop("out")
    reports = solid_reports(out)
    if reports:     # exit 0, or exit 2 with pieces glued where no connector fits
        _, row["problems"] = verify.check_folder(out)
        row.update(pieces=sum(not p.get("pin") for r in reports for p in r["pieces"]),
                   pins=sum(bool(p.get("pin")) for r in reports for p in r["pieces"]),
                   connectors=sum(len(r["connectors"]) for r in reports),
                   glued=sum(len(r["sections_without_connector"]) for r in reports),
                   **print_ready(reports))
    row["verdict"] = verdict(case, row)
    return row


def search_estimate(case):
    """The search time the Chop panel states for the case at default settings before OK
    (core.estimate, from the model's points and volume), or None when it cannot be read."""
    from ChopperWorkbench.cad import inputs, shapes
    from ChopperWorkbench.core.estimate import ModelSize
    from ChopperWorkbench.core.search import SearchSettings
    try:
        model = inputs.load(os.path.join(CORPUS, case["file"]), case["scale"])
    except Exception:       # a case the CLI refuses: it has no search to compare with
        return None
    size = (shapes.model_size(model.shape) if model.mesh is None else
            ModelSize(model.mesh.vertices, model.mesh.volume, len(model.mesh.faces)))
    defaults = SearchSettings(printer=tuple(case["printer_mm"]))
    return size.search_seconds(tuple(case["printer_mm"]), defaults.beam_width,
                               defaults.plane_spacing)


def estimate_summary(rows):
    """One line: on how many chopped cases the estimate was within 2× of the search."""
    pairs = [(r["estimate_s"], r["search"]) for r in rows
             if r.get("estimate_s") and r.get("search")]
    if not pairs:
        return ""
    ratios = [e / s for e, s in pairs]
    within = sum(0.5 <= q <= 2.0 for q in ratios)
    return (f"The Chop panel's search estimate (stated before OK) against the search's own "
            f"seconds: within 2× on {within} of {len(pairs)} cases; estimate / search from "
            f"{min(ratios):.2f} to {max(ratios):.2f}, median {sorted(ratios)[len(ratios) // 2]:.2f}.\n\n")


def search_cell(row):
    """'search s (estimate s)', or – without a search."""
    if not row.get("search"):
        return "–"
    estimate = row.get("estimate_s")
    return f"{row['search']:.1f}" + (f" ({estimate:.0f})" if estimate else "")


def print_ready(reports):
    """Plates, the support area in the chosen print poses and in the plain fitting poses (on
    the same pieces), and the labels placed / skipped."""
    notes = [n for r in reports for p in r["pieces"] for n in p.get("labels", [])]
    return {"plates": sum(len(r["plates"]["plates"]) for r in reports if "plates" in r),
            "support_mm2": sum(r["print"]["support_area_mm2"] for r in reports if "print" in r),
            "plain_support_mm2": sum(r["print"]["plain_pose_support_area_mm2"]
                                     for r in reports if "print" in r),
            "labels": sum("skipped" not in n for n in notes),
            "labels_skipped": sum("skipped" in n for n in notes)}


def support(row):
    """'ours / plain' support area in cm², or – without a result."""
    if "support_mm2" not in row:
        return "–"
    return f"{row['support_mm2'] / 100:.0f} / {row['plain_support_mm2'] / 100:.0f}"


def verdict(case, row):
    expect = case.get("expect", "chop")
    one_line = row["exit"] == 2 and not row["traceback"]
    if "problems" in row:
        checked = "checks pass" if not row["problems"] else f"{len(row['problems'])} checks fail"
        if row.get("glued"):
            checked += f", {row['glued']} glued"
        if expect == "reject":
            return f"chopped, but expected a refusal ({checked})"
        return checked
    if expect in ("reject", "either") and one_line:
        return "refused with one line, as expected"
    return "FAILED: " + ("refused" if one_line else row["result"])[:60]


def write(rows, folder, commit):
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, "corpus.json"), "w") as f:
        json.dump(rows, f, indent=1)
    with open(os.path.join(folder, "corpus.md"), "w") as f:
        f.write(f"Measured at commit {commit} by `make corpus`.\n\n")
        f.write("Support: the area (cm²) of faces steeper than 45° from vertical facing down, in "
                "the print poses chosen / in the plain fitting poses of the same pieces. "
                "Labels: debossed / skipped (no room). Search s: the search's own seconds "
                "(in brackets the estimate the Chop panel states before OK).\n\n")
        f.write(estimate_summary(rows))
        f.write("| case | expect | scale | printer mm | exit | pieces (solids) | pins | "
                "connectors | glued sections | plates | support cm² | labels | verdict | "
                "search s (estimate) | wall s | peak MB |\n" + "|---" * 16 + "|\n")
        for r in rows:
            solids = f" ({r['solids']})" if r.get("solids", 1) > 1 else ""
            result = "" if "problems" in r else f": {r['result'][:90]}"
            f.write(f"| {r['case']} | {r['expect']} | {r['scale']:g} | {r['printer']} | "
                    f"{r['exit']}{result} | {r.get('pieces', '–')}{solids} | "
                    f"{r.get('pins', '–')} | {r.get('connectors', '–')} | "
                    f"{r.get('glued', '–')} | {r.get('plates', '–')} | {support(r)} | "
                    + (f"{r['labels']} / {r['labels_skipped']}" if "labels" in r else "–")
                    + f" | {r['verdict']} | {search_cell(r)} | {r['wall_s']:.1f} | "
                    f"{r.get('tree_peak_mb', r['peak_mb']):.0f} |\n")
        problems = [(r["case"], p) for r in rows for p in r.get("problems", [])]
        if problems:
            f.write("\nProblems found by tools/verify.py:\n\n"
                    + "".join(f"- {case}: {p}\n" for case, p in problems))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--only", nargs="*", default=[])
    parser.add_argument("--timeout", type=float, default=1500)
    args = parser.parse_args()
    from ChopperWorkbench.cad.freecad import ensure_freecad
    ensure_freecad()
    cases = [c for c in corpus_cases() if not args.only or any(s in c["file"] for s in args.only)]
    commit = measured_commit()      # before the tables it writes change the working tree
    rows = []
    with tempfile.TemporaryDirectory() as workdir:
        for case in cases:
            row = run(case, args.timeout, workdir)
            row.update(case=os.path.basename(case["file"]), scale=case["scale"],
                       printer="x".join(f"{v:g}" for v in case["printer_mm"]))
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "terms"}), flush=True)
            write(rows, args.out, commit)
    print(f"written to {args.out}/corpus.md, corpus.json")


if __name__ == "__main__":
    main()
