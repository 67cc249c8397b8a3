"""`make bench-speed`: what a full chop costs, stage by stage, by the command line (default
settings, all cores). Each model is chopped ``--runs`` times; bench/speed.json keeps the median
seconds of each stage (report.json's timings_s), when the first complete plan was known
(search.first_plan_s) and the pieces and connectors made, stamped with the commit measured.
With --baseline JSON (the same run of another commit's checkout: --checkout DIR) also
bench/speed.md, the two side by side.

Usage: python bench/speed.py [--out DIR] [--models bracket,chair,ftc06] [--runs N]
                             [--checkout DIR] [--baseline JSON]"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, HERE)             # the checkout this file is in, before any installed copy
from bench.run import CORPUS, ROOT, measured_commit  # noqa: E402

MODELS = {
    "bracket": ("samples/shelf_bracket.step", "200x200x200"),
    "chair": (os.path.join(CORPUS, "step", "freecadlib_SimpleChair.step"), "200x200x200"),
    "ftc06": (os.path.join(CORPUS, "step", "nist_ftc_06_asme1_ap242.step"), "200x200x200"),
}
STAGES = ("search", "connectors", "cad", "export", "total")   # report.json's timings_s


def chop_once(checkout, name):
    """One chop of model ``name`` by ``checkout``'s command line (this Python, that code):
    {stage: s, first_plan_s, pieces, connectors}."""
    path, printer = MODELS[name]
    with tempfile.TemporaryDirectory(prefix="chopper-speed-") as out:
        env = dict(os.environ, PYTHONPATH=checkout)
        subprocess.run([sys.executable, "-m", "ChopperWorkbench.cli", "chop",
                        os.path.join(ROOT, path), "--printer", printer, "--out", out,
                        "--overwrite"], cwd=checkout, env=env, check=True,
                       stdout=subprocess.DEVNULL)
        with open(os.path.join(out, "report.json")) as f:
            report = json.load(f)
    timings = report["timings_s"]
    return {**{stage + "_s": timings[stage] for stage in STAGES},
            "first_plan_s": report["search"].get("first_plan_s"),
            "pieces": sum(p["name"].startswith("Piece") for p in report["pieces"]),
            "connectors": len(report["connectors"])}


def measure(checkout, name, runs):
    done = [chop_once(checkout, name) for _ in range(runs)]
    row = {"model": name, "runs": runs,
           "pieces": done[0]["pieces"], "connectors": done[0]["connectors"]}
    for key in [stage + "_s" for stage in STAGES] + ["first_plan_s"]:
        values = [d[key] for d in done if d[key] is not None]
        row[key] = statistics.median(values) if values else None
    return row


def table(rows, baseline):
    before = {r["model"]: r for r in (baseline or {}).get("rows", [])}
    keys = ["first_plan_s"] + [stage + "_s" for stage in STAGES]
    lines = ["| model | pieces | connectors | first plan s | search s | connectors s | cutting s "
             "| export s | total s |", "|---" * 9 + "|"]

    def cell(row, key, base):
        value = row[key]
        if value is None:
            return "–"
        old = None if base is None else base.get(key)
        if key == "first_plan_s" and base is not None and old is None:
            old = base["search_s"]      # a search without a quick plan: its plan at its end
        if old is None:
            return f"{value:.1f}"
        return f"{value:.1f} (was {old:.1f}, {old / value:.1f}×)"

    for row in rows:
        base = before.get(row["model"])
        counts = [f"{row[k]}" + ("" if base is None or base[k] == row[k] else f" (was {base[k]})")
                  for k in ("pieces", "connectors")]
        lines.append(f"| {row['model']} | " + " | ".join(counts) + " | "
                     + " | ".join(cell(row, k, base) for k in keys) + " |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--checkout", default=ROOT, help="the code measured (default: this one)")
    parser.add_argument("--baseline", help="speed.json of another commit, to compare with")
    args = parser.parse_args()
    checkout = os.path.abspath(args.checkout)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=checkout,
                            capture_output=True, text=True).stdout.strip()
    if checkout == os.path.abspath(ROOT):
        commit = measured_commit()
    rows = []
    for name in args.models.split(","):
        rows.append(measure(checkout, name, args.runs))
        print(json.dumps(rows[-1]), flush=True)
    result = {"commit": commit, "cores": os.cpu_count(), "rows": rows}
    name = "speed.json" if checkout == os.path.abspath(ROOT) else "speed-baseline.json"
    with open(os.path.join(args.out, name), "w") as f:
        json.dump(result, f, indent=1)
    if args.baseline:
        with open(args.baseline) as f:
            baseline = json.load(f)
        text = markdown(result, baseline)
        with open(os.path.join(args.out, "speed.md"), "w") as f:
            f.write(text)
        print(text)


def markdown(result, baseline):
    """bench/speed.md from speed.json's ``result`` and the baseline's."""
    runs = result["rows"][0]["runs"] if result["rows"] else 0
    return (f"# A full chop, stage by stage\n\nMeasured at {result['commit']} against "
            f"{baseline['commit']} (`make bench-speed BASELINE=…`), {result['cores']} cores, "
            f"default settings, by the command line; medians of {runs} runs (the machine is "
            "shared: compare ratios). 'first plan': when the search had its first complete "
            "plan (a search without the quick plan has it at its end); 'cutting': the B-rep "
            "pieces, their connectors and labels.\n\n" + table(result["rows"], baseline) + "\n")


if __name__ == "__main__":
    main()
