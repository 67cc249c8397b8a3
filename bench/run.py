"""`make bench`: run `chopper chop` on the corpus cases (../shared/corpus/cases.json) and write a
table: case, triangles searched, parts, objective, search/cad/export seconds, peak memory.

Each case runs in its own process (so peak memory is that run's own, from wait4's rusage) with a
time limit. Usage: python bench/run.py [--out FILE] [--only SUBSTRING ...] [--timeout S]"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORPUS = os.path.join(ROOT, "..", "shared", "corpus")


def run_case(case, timeout, workdir):
    out = os.path.join(workdir, os.path.basename(case["file"]))
    printer = "x".join(f"{v:g}" for v in case["printer_mm"])
    command = [sys.executable, "-m", "ChopperWorkbench.cli", "chop",
               os.path.join(CORPUS, case["file"]), "--scale", str(case["scale"]),
               "--printer", printer, "--out", out, "--quiet"]
    started = time.perf_counter()
    with tempfile.TemporaryFile("w+") as errors:
        process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=errors,
                                   text=True)
        timed_out = False
        while True:  # wait4, not wait: it returns this child's own peak memory
            pid, status, usage = os.wait4(process.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() - started > timeout and not timed_out:
                process.kill()
                timed_out = True
            time.sleep(0.2)
        process.returncode = os.waitstatus_to_exitcode(status)
        errors.seek(0)
        stderr = errors.read()
    wall = time.perf_counter() - started
    row = {"case": case["file"], "expect": case.get("expect", ""), "wall_s": wall,
           "exit": process.returncode, "peak_mb": usage.ru_maxrss / 1024}
    report_path = os.path.join(out, "report.json")
    if os.path.isfile(report_path):
        with open(report_path) as f:
            report = json.load(f)
        row.update(parts=len(report["pieces"]), objective=report["objective"]["total"],
                   triangles=report["search"]["triangles"], **{
                       k: report["timings_s"][k] for k in ("search", "cad", "export")})
        row["result"] = "chopped"
    else:
        lines = stderr.strip().splitlines()
        row["result"] = "timeout" if timed_out else (lines[-1] if lines else f"exit {process.returncode}")
    return row


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=os.path.join(ROOT, "bench", "results.md"))
    parser.add_argument("--only", nargs="*", default=[])
    parser.add_argument("--timeout", type=float, default=900)
    args = parser.parse_args()
    with open(os.path.join(CORPUS, "cases.json")) as f:
        cases = json.load(f)["cases"]
    if args.only:
        cases = [c for c in cases if any(s in c["file"] for s in args.only)]
    rows = []
    with tempfile.TemporaryDirectory() as workdir:
        for case in cases:
            row = run_case(case, args.timeout, workdir)
            rows.append(row)
            print(_line(row), flush=True)
    with open(args.out, "w") as f:
        f.write(_table(rows))
    print(f"table written to {args.out}")


def _line(row):
    return " | ".join(str(v) if not isinstance(v, float) else f"{v:.2f}" for v in row.values())


def _table(rows):
    header = ("| case | expect | triangles | parts | objective | search s | cad s | export s | "
              "wall s | peak MB | result |\n|---|---|---|---|---|---|---|---|---|---|---|\n")

    def cell(row, key, fmt="{:.1f}"):
        value = row.get(key)
        return "" if value is None else (fmt.format(value) if isinstance(value, float) else str(value))

    body = "".join(
        f"| {r['case']} | {r['expect']} | {cell(r, 'triangles')} | {cell(r, 'parts')} | "
        f"{cell(r, 'objective', '{:.4f}')} | {cell(r, 'search')} | {cell(r, 'cad')} | "
        f"{cell(r, 'export')} | {cell(r, 'wall_s')} | {cell(r, 'peak_mb', '{:.0f}')} | "
        f"{r['result'][:90]} |\n" for r in rows)
    return header + body


if __name__ == "__main__":
    main()
