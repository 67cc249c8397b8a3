"""`make bench-connectors`: chop the corpus's CAD cases (and the sample bracket) with the default
pentagonal connectors, then measure every connector on the B-rep pieces the run wrote: the gap
between peg and socket walls, the gap at the socket's bottom, the thinnest socket wall. Writes
bench/connectors.md and connectors.json with the placement timings from each report.

Usage: python bench/connectors.py [--out DIR] [--only SUBSTRING ...] [--timeout S]"""

import argparse
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from bench.run import ROOT, corpus_cases, measured_commit, run_case, solid_folders  # noqa: E402


def cases():
    corpus = [c for c in corpus_cases() if c["file"].startswith("step/")]
    sample = {"file": os.path.join(ROOT, "samples", "shelf_bracket.step"), "scale": 1,
              "printer_mm": [200, 200, 200], "expect": "chop"}
    return corpus + [sample]


def measure(out, report):
    """Gaps and walls of every connector in the run's document, mm."""
    from ChopperWorkbench.cad.freecad import ensure_freecad
    App = ensure_freecad()
    from ChopperWorkbench.cad import document, features, joints
    doc = App.openDocument(os.path.join(out, report["document"]))
    try:
        chop = next(o for o in doc.Objects if isinstance(getattr(o, "Proxy", None),
                                                         features.Chop))
        side, bottom, wall = [], [], []
        for c in document.connectors_of(chop):
            inner = c.Shape if c.Type == "Dowel" else c.Male.Shape
            gaps = joints.measure(inner, c.Female.Shape, features.Connector.placement(c),
                                  features.Connector.size(c))
            side += gaps["side"]
            bottom.append(gaps["bottom"])
            wall.append(gaps["wall"])
        return side, bottom, wall
    finally:
        App.closeDocument(doc.Name)


def write(rows, folder):
    """connectors.json and the connectors.md table of the rows (each row names the commit it
    measured)."""
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, "connectors.json"), "w") as f:
        json.dump(rows, f, indent=1)
    commits = sorted({r.get("commit", "unknown") for r in rows})
    with open(os.path.join(folder, "connectors.md"), "w") as f:
        f.write(f"Measured at commit {', '.join(commits)} by `make bench-connectors` (one run "
                "each).\n\n"
                "| case | flags | result | parts | pins | cuts | sections | connectors | unjoined | "
                "radii mm | side gap mm | bottom gap mm | min wall mm | sites s | anneal s | "
                "cad s | wall s |\n" + "|---" * 17 + "|\n")
        for r in rows:
            f.write(f"| {r['case']} | {r['flags']} | {r['result']} | {r.get('parts', '–')} | "
                    f"{r.get('pins', '–')} | "
                    f"{r.get('cuts', '–')} | {r.get('sections', '–')} | "
                    f"{r.get('connectors', '–')} | {r.get('unjoined', '–')} | "
                    f"{', '.join(f'{v:g}' for v in r.get('radii', [])) or '–'} | "
                    f"{span(r.get('side_gap'))} | {span(r.get('bottom_gap'))} | "
                    + (f"{r['min_wall']:.2f}" if r.get("min_wall") is not None else "–")
                    + f" | {r.get('sites_s', 0):.2f} | {r.get('anneal_s', 0):.2f} | "
                    f"{r.get('cad_s', 0):.1f} | {r['wall_s']:.1f} |\n")


def span(values):
    return "–" if values is None else f"{values[0]:.3f}–{values[1]:.3f}"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--only", nargs="*", default=[])
    parser.add_argument("--timeout", type=float, default=1200)
    parser.add_argument("--table-from", metavar="JSON",
                        help="only write the table again from a connectors.json")
    args = parser.parse_args()
    if args.table_from:
        with open(args.table_from) as f:
            write(json.load(f), args.out)
        return
    rows = []
    commit = measured_commit()      # before the tables it writes change the working tree
    with tempfile.TemporaryDirectory() as workdir:
        for case in cases():
            if args.only and not any(s in case["file"] for s in args.only):
                continue
            row = run_case(case, [], args.timeout, workdir)
            row["flags"] = ""
            if row["exit"] == 2 and "--allow-missing-connectors" in row["result"]:
                # a section too thin for any connector: chop anyway, glued there, as the
                # message offers, and count those sections
                row = run_case(case, ["--allow-missing-connectors"], args.timeout, workdir)
                row["flags"] = "--allow-missing-connectors"
            row["case"] = os.path.basename(case["file"])
            solids = solid_folders(row["out"])      # one, or a folder per solid of the input
            if solids:
                side, bottom, wall = [], [], []
                for folder, report in solids:
                    gaps = measure(folder, report)
                    side, bottom, wall = side + gaps[0], bottom + gaps[1], wall + gaps[2]
                reports = [report for _, report in solids]
                joined = [c for r in reports for c in r["connectors"]]
                sizes = sorted({round(c["circumradius_mm"], 2) for c in joined})
                row.update(parts=sum(not p.get("pin") for r in reports for p in r["pieces"]),
                           pins=sum(bool(p.get("pin")) for r in reports for p in r["pieces"]),
                           cuts=sum(len(r["cuts"]) for r in reports), connectors=len(joined),
                           sections=sum(len(r["sections"]) for r in reports),
                           unjoined=sum(len(r["sections_without_connector"]) for r in reports),
                           radii=sizes, side_gap=[min(side), max(side)] if side else None,
                           bottom_gap=[min(bottom), max(bottom)] if bottom else None,
                           min_wall=min(wall) if wall else None,
                           **{key: sum(r["timings_s"][name] for r in reports) for key, name in
                              (("sites_s", "connector_sites"), ("anneal_s", "connector_annealing"),
                               ("cad_s", "cad"))})
            row.pop("out")
            row["commit"] = commit
            rows.append(row)
            print(json.dumps(row), flush=True)
    write(rows, args.out)
    print(f"written to {args.out}/connectors.md, connectors.json")


if __name__ == "__main__":
    main()
