"""`make bench`: run `chopper chop` on the corpus cases (../shared/corpus/cases.json) and write a
table per settings: case, triangles searched, parts, sections left for glue, objective,
load/search/connectors/cad/export seconds, peak memory, and the peer's (pychop3d) parts and
wall time beside ours.

- `paper`: the paper's settings and all its objectives (129 + 3 normals, 5 mm, b = 4, connector
  feasibility at the peer's connector size for the case);
- `peer`: each case at the settings pychop3d was run with (its beam width, plane spacing,
  connector size and 25 normals), for the speed comparison; each run --repeat times (3),
  the run of median wall time kept.
Each case runs in its own process (peak memory is that run's own, from wait4's rusage) with a
time limit. Also plots search time against triangles and against beam width (log-log PNG).

Usage: python bench/run.py [--out DIR] [--only SUBSTRING ...] [--settings paper peer]
       [--timeout S] [--beam-widths 1 2 4 8] [--beam-case NAME]"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORPUS = os.environ.get("CHOPPER_CORPUS") or os.path.join(ROOT, "..", "shared", "corpus")


def measured_commit():
    """The commit the benchmark measures, for the tables' first line ("+ changes" when the
    working tree differs from it: run benchmarks from a clean clone). The tables the benchmarks
    write (bench/*.md, *.json, the README's pictures in docs/images) are not what they measure:
    one bench run after another in the same clone measures the same commit."""
    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True,
                              text=True).stdout.strip()
    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    changed = [line.split(None, 1)[1] for line in git("status", "--porcelain",
                                        "--untracked-files=no").splitlines()]
    tables = [path for path in changed if path.startswith("bench/")
              and path.endswith((".md", ".json", ".png")) or path.startswith("docs/images/")]
    return commit + (" + changes" if len(changed) > len(tables) else "")


def corpus_cases():
    """The cases of the corpus's cases.json; exits in one line when the corpus is not there."""
    path = os.path.join(CORPUS, "cases.json")
    if not os.path.isfile(path):
        sys.exit(f"bench: no corpus at {os.path.abspath(CORPUS)} (cases.json and its models, "
                 "beside the repository as ../shared/corpus); put it there or set CHOPPER_CORPUS")
    with open(path) as f:
        return json.load(f)["cases"]


def settings_args(case, settings):
    """Both with connector feasibility on, at the connector size the peer used on the case (its
    connector_mm read as a diameter; 10 mm where it has none), as the only size allowed: a
    5 mm radius fits no cross-section of the thin models."""
    peer = case.get("pychop3d", {}).get("settings", {})
    radius = str(peer.get("connector_mm", 10) / 2)
    size = ["--connector-radius", radius, "--min-connector-radius", radius]
    if settings == "paper":
        return size
    return ["--beam-width", str(peer.get("beam_width", 2)),
            "--plane-spacing", str(peer.get("plane_spacing_mm", 20)), "--normals", "25", *size]


def run_case(case, extra, timeout, workdir):
    out = os.path.join(workdir, os.path.basename(case["file"]) + "-" + str(time.monotonic_ns()))
    printer = "x".join(f"{v:g}" for v in case["printer_mm"])
    command = [sys.executable, "-m", "ChopperWorkbench.cli", "chop",
               os.path.join(CORPUS, case["file"]), "--scale", str(case["scale"]),
               "--printer", printer, "--out", out, "--quiet", *extra]
    started = time.perf_counter()
    with tempfile.TemporaryFile("w+") as errors:
        process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=errors,
                                   text=True)
        timed_out = False
        tree_mb = 0.0
        while True:  # wait4, not wait: it returns this child's own peak memory
            pid, status, usage = os.wait4(process.pid, os.WNOHANG)
            if pid:
                break
            tree_mb = max(tree_mb, tree_pss_mb(process.pid))
            if time.perf_counter() - started > timeout and not timed_out:
                process.kill()
                timed_out = True
            time.sleep(0.2)
        errors.seek(0)
        stderr = errors.read()
    wall = time.perf_counter() - started
    peer = case.get("pychop3d", {})
    row = {"case": case["file"], "expect": case.get("expect", ""), "wall_s": wall, "out": out,
           "exit": os.waitstatus_to_exitcode(status), "peak_mb": usage.ru_maxrss / 1024,
           "tree_peak_mb": tree_mb,
           "peer_parts": peer.get("parts"), "peer_wall_s": peer.get("wall_s"),
           "peer_result": peer.get("result"), "peer_peak_mb": peer.get("peak_mb"),
           "traceback": "Traceback" in stderr}
    reports = solid_reports(out)
    if reports:
        row.update(parts=sum(not p.get("pin") for r in reports for p in r["pieces"]),
                   objective=sum(r["objective"]["total"] for r in reports),
                   triangles=sum(r["search"]["triangles"] for r in reports),
                   terms=reports[0]["objective"] if len(reports) == 1 else None,
                   solids=len(reports),
                   glued=sum(len(r["sections_without_connector"]) for r in reports),
                   **{k: sum(r["timings_s"].get(k, 0.0) for r in reports)
                      for k in ("load", "search", "connectors", "cad", "export")})
        row["result"] = "chopped"
    else:
        lines = [l for l in stderr.strip().splitlines() if l.startswith("chopper:")]
        row["result"] = "timeout" if timed_out else (lines[-1] if lines else
                                                     f"exit {row['exit']}")
    return row


def tree_pss_mb(pid):
    """Memory of a process and all its descendants (the search's worker processes), MB: the sum
    of their proportional set sizes, so pages shared since the fork count once. Sampled by
    run_case every 0.2 s; wait4's ru_maxrss is the largest single process only."""
    total, stack = 0, [pid]
    while stack:
        current = stack.pop()
        try:
            with open(f"/proc/{current}/smaps_rollup") as f:
                total += next(int(line.split()[1]) for line in f if line.startswith("Pss:"))
            for task in os.listdir(f"/proc/{current}/task"):
                with open(f"/proc/{current}/task/{task}/children") as f:
                    stack += [int(c) for c in f.read().split()]
        except (OSError, StopIteration, ValueError):
            continue            # the process ended meanwhile
    return total / 1024


def solid_reports(out):
    """The report of each solid chopped into ``out`` (one, or one per folder of an input with
    several solids); [] when nothing was written."""
    return [report for _, report in solid_folders(out)]


def solid_folders(out):
    """[(folder, its report)] of each solid chopped into ``out`` (see solid_reports)."""
    path = os.path.join(out, "report.json")
    if not os.path.isfile(path):
        return []
    with open(path) as f:
        report = json.load(f)
    if "solids" not in report:
        return [(out, report)]
    return [found for s in report["solids"]
            for found in solid_folders(os.path.join(out, s["folder"]))]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--only", nargs="*", default=[])
    parser.add_argument("--settings", nargs="*", default=["paper", "peer"])
    parser.add_argument("--timeout", type=float, default=900)
    parser.add_argument("--beam-widths", nargs="*", type=int, default=[1, 2, 4, 8])
    parser.add_argument("--beam-case", default="cow.obj")   # several beam steps
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs of each peer-settings case (seconds each): the median is kept")
    args = parser.parse_args()
    cases = corpus_cases()
    commit = measured_commit()      # before the tables it writes change the working tree
    if args.only:
        cases = [c for c in cases if any(s in c["file"] for s in args.only)]
    tables = {}
    with tempfile.TemporaryDirectory() as workdir:
        for settings in args.settings:
            rows = []
            for case in cases:
                if settings == "peer" and case.get("pychop3d", {}).get("parts") is None:
                    continue  # no peer figure to compare with
                runs = args.repeat if settings == "peer" else 1
                row = _median_run([run_case(case, settings_args(case, settings), args.timeout,
                                            workdir) for _ in range(runs)])
                rows.append(row)
                print(settings, _line(row), flush=True)
            tables[settings] = rows
        beam = []
        chosen = [c for c in cases if c["file"].endswith(args.beam_case)]
        for width in args.beam_widths if chosen else []:
            row = run_case(chosen[0], settings_args(chosen[0], "paper")
                           + ["--beam-width", str(width)], args.timeout, workdir)
            row["beam_width"] = width
            beam.append(row)
            print("beam", width, _line(row), flush=True)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "results.md"), "w") as f:
        f.write(f"Measured at commit {commit} by `make bench` (peer-settings cases: the median "
                f"of {args.repeat} runs).\n\n")
        for settings, rows in tables.items():
            f.write(f"## {settings} settings\n\n{_table(rows, settings == 'peer')}\n")
        if beam:
            f.write("## search time against beam width (" + args.beam_case + ")\n\n"
                    "| beam width | search s | parts | objective |\n|---|---|---|---|\n")
            for r in beam:
                f.write(f"| {r['beam_width']} | {_cell(r, 'search')} | {_cell(r, 'parts')} | "
                        f"{_cell(r, 'objective', '{:.4f}')} |\n")
    with open(os.path.join(args.out, "results.json"), "w") as f:
        json.dump({"tables": tables, "beam": beam}, f, indent=1)
    _plot(tables.get("paper", []), beam, os.path.join(args.out, "scaling.png"))
    print(f"written to {args.out}/results.md, results.json, scaling.png")


def _median_run(rows):
    """The run of median wall time (the machine is shared: one run can be slow), with every
    run's wall time kept in ``wall_runs_s``."""
    ordered = sorted(rows, key=lambda r: r["wall_s"])
    return dict(ordered[(len(ordered) - 1) // 2], wall_runs_s=[r["wall_s"] for r in rows])


def _line(row):
    return " | ".join(f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}"
                      for k, v in row.items() if k != "terms")


def _cell(row, key, fmt="{:.1f}"):
    value = row.get(key)
    return "" if value is None else (fmt.format(value) if isinstance(value, float) else str(value))


def peer_outcome(row):
    """What the peer's run of the case gave: (its parts, its wall s) when it finished, else
    (None, a phrase: 'no result in N s', 'killed at N GB', 'crashed after N s')."""
    result, wall = row.get("peer_result") or "", row.get("peer_wall_s")
    if result == "finished" and row.get("peer_parts"):
        return row["peer_parts"], wall
    if wall is None:
        return None, ""
    if "killed" in result or "memory" in result:
        return None, f"killed at {row['peer_peak_mb'] / 1000:.1f} GB after {wall:.0f} s"
    if "crashed" in result:
        return None, f"crashed after {wall:.0f} s, no pieces"
    return None, f"no result in {wall:.0f} s"


def _table(rows, compare):
    """The results table; with ``compare`` (the runs at the peer's own settings) each case the
    peer finished gets its time and the speed-up. A peer run without a result, or one at other
    settings, is never a ratio."""
    header = ("| case | triangles | parts | glued | objective | load s | search s | "
              "connectors s | cad s | export s | wall s | peak MB | result | peer "
              + ("(same settings): parts, wall s, speed-up |" if compare else
                 "(its own settings, for reference) |")
              + "\n" + "|---" * 14 + "|\n")
    body = ""
    for r in rows:
        parts, wall = peer_outcome(r)
        if parts is None:
            peer = wall
        elif compare and r.get("result") == "chopped":
            peer = f"{parts}, {wall:.0f}, {wall / r['wall_s']:.0f}×"
        else:
            peer = f"{parts} parts in {wall:.0f} s"
        body += (f"| {r['case']} | {_cell(r, 'triangles')} | {_cell(r, 'parts')} | "
                 f"{_cell(r, 'glued')} | {_cell(r, 'objective', '{:.4f}')} | {_cell(r, 'load')} | "
                 f"{_cell(r, 'search')} | {_cell(r, 'connectors')} | {_cell(r, 'cad')} | "
                 f"{_cell(r, 'export')} | {_cell(r, 'wall_s')} | "
                 f"{_cell(r, 'peak_mb', '{:.0f}')} | {r['result'][:80]} | {peer} |\n")
    return header + body


def _plot(rows, beam, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing: no plot (pip install matplotlib)")
        return
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    done = [r for r in rows if r.get("search")]
    left.loglog([r["triangles"] for r in done], [r["search"] for r in done], "o")
    left.set(xlabel="triangles searched", ylabel="search time (s)",
             title="search time against model size")
    done = [r for r in beam if r.get("search")]
    right.loglog([r["beam_width"] for r in done], [r["search"] for r in done], "o-")
    right.set(xlabel="beam width b", ylabel="search time (s)",
              title="search time against beam width")
    figure.tight_layout()
    figure.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
