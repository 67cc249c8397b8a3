"""The long fuzz run (``make fuzz``): random CSG solids chopped, hundreds of them.

Uses the generator and the checks of tests/test_fuzz.py (make_case through random_case: the
same choices the hypothesis strategy makes, drawn from a seeded random.Random so that every
example is new; prepared; check_case), but keeps going after a failure: every example is
recorded as chopped, an explained refusal (a SearchError saying no connector fits), or a failure
with its recipe and error. Each finished example is appended to a log (--log, JSON lines, with
the commit it ran at), so a run can be spread over several processes (--jobs: example k goes to
process k mod jobs; each chop runs on one core) and resumed later: examples the log holds for the
same code (the git trees of CODE below) are not run again. At the end the counts and every
failure are printed and written to a Markdown report (--out, default fuzz-report.md in the folder
it is run from) made from the whole log.

    .venv/bin/python tools/fuzz.py [--examples 300] [--seed 0] [--jobs 2] [--minutes M]
                                   [--log fuzz-log.jsonl] [--out fuzz-report.md]
    .venv/bin/python tools/fuzz.py --replay RECIPE --printer 120x200x90 --connector pentagon

Ctrl-C or SIGTERM (a background job started by a script ignores SIGINT) ends the run at once,
--minutes after the examples in progress; either way with the report of the examples finished.
Exit status: 0 when nothing failed, 1 otherwise."""

import argparse
import fcntl
import json
import os
import signal
import subprocess
import sys
import time
import traceback

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))


class ExampleTimeout(Exception):
    pass


STOPPING = False    # Ctrl-C or SIGTERM came: what it broke in the example running is no failure


def _stop(signum, frame):
    global STOPPING
    STOPPING = True
    raise KeyboardInterrupt


def _timed_out(signum, frame):
    raise ExampleTimeout("the example took more than --timeout seconds of CPU time")


def run_one(App, case, shape, timeout):
    """(status, outcome, error text): status chopped | refused | failed. ``timeout``: seconds
    of this process's CPU time (the chop runs in it, on one core), not of the clock: a machine
    busy with other work must not fail an example."""
    import test_fuzz
    started = time.perf_counter()
    if timeout:
        signal.signal(signal.SIGPROF, _timed_out)
        signal.setitimer(signal.ITIMER_PROF, timeout)
    try:
        outcome = test_fuzz.check_case(App, case, shape)
        return outcome.status, outcome, ""
    except Exception as error:          # noqa: BLE001  (every failure is recorded)
        if STOPPING:                    # (FreeCAD's recompute turns the interrupt into an error)
            raise KeyboardInterrupt from None
        seconds = time.perf_counter() - started
        kind = "broken invariant" if isinstance(error, test_fuzz.InvariantError) else "exception"
        lines = traceback.format_exception(type(error), error, error.__traceback__)
        outcome = test_fuzz.Outcome("failed", seconds=seconds, detail=f"{kind}: "
                                    f"{type(error).__name__}: {error}")
        return "failed", outcome, "".join(lines[-12:])
    finally:
        if timeout:
            signal.setitimer(signal.ITIMER_PROF, 0)


# What a fuzz example runs (not gui/, cli.py: the chop goes through cad.document as a macro would).
CODE = ("ChopperWorkbench/core", "ChopperWorkbench/cad", "tests/test_fuzz.py", "tests/test_cad.py")


def _git(*args):
    return subprocess.run(["git", "-C", ROOT, *args], capture_output=True,
                          text=True).stdout.strip()


def versions():
    """(commit, code): the checkout's commit, and the git trees of CODE (with "+changes" when
    the files differ from them). A log's examples count for another commit with the same code:
    a run can be resumed after commits that changed only the report, tests or docs."""
    code = "/".join(_git("rev-parse", "--short", f"HEAD:{path}") for path in CODE)
    if _git("status", "--porcelain", "--untracked-files=no", "--", *CODE):
        code += "+changes"
    return _git("rev-parse", "--short", "HEAD") or "unknown", code


def read_log(path, seed, code):
    """{example number: entry} of the log's entries for ``seed`` run on ``code`` (the last one
    of a number)."""
    entries = {}
    if os.path.exists(path):
        with open(path) as log:
            for line in log:
                if line.strip():
                    entry = json.loads(line)
                    if entry["seed"] == seed and entry["code"] == code:
                        entries[entry["k"]] = entry
    return entries


def append_log(path, entry):
    with open(path, "a") as log:
        fcntl.flock(log, fcntl.LOCK_EX)      # the run's processes share the file
        log.write(json.dumps(entry) + "\n")


def fuzz(App, examples, seed, timeout, log_path, shard=(0, 1), minutes=None, log=print,
         rerun_failed=False):
    """Run examples 1..``examples`` of ``seed`` — the cases that are input for the chop
    (test_fuzz.prepared: others are drawn again; case k of a seed is always the same) — whose
    number is ``shard[0]`` mod ``shard[1]`` and which the log does not hold yet (or holds as
    failed, with ``rerun_failed``), for at most ``minutes``, appending each to the log."""
    import test_fuzz
    here, code = versions()
    done = {k for k, entry in read_log(log_path, seed, code).items()
            if not (rerun_failed and entry["status"] == "failed")}
    k = number = 0
    end = time.monotonic() + 60 * minutes if minutes else float("inf")
    try:
        while k < examples and number < 50 * examples:
            case = test_fuzz.random_case(seed, number)
            number += 1
            if (k + 1) % shard[1] != shard[0] or k + 1 in done:
                if test_fuzz.prepared(case) is not None:     # counted, not run here
                    k += 1
                continue
            shape = test_fuzz.prepared(case)
            if shape is None:
                continue
            k += 1
            if time.monotonic() > end:
                log(f"--minutes {minutes:g} is up: reporting the examples run so far")
                break
            status, outcome, trace = run_one(App, case, shape, timeout)
            append_log(log_path, {
                "seed": seed, "k": k, "commit": here, "code": code, "status": status,
                "seconds": round(outcome.seconds, 2), "pieces": outcome.pieces,
                "connectors": outcome.connectors, "detail": outcome.detail, "trace": trace,
                "recipe": case.recipe, "printer": list(case.printer), "kind": case.kind,
                "features": list(case.features), "command": case.command()})
            extra = (f"{outcome.pieces} pieces, {outcome.connectors} connectors"
                     if status == "chopped" else outcome.detail[:200])
            log(f"[{k}/{examples}] {status:8s} {outcome.seconds:6.1f} s  "
                f"{case.kind:8s} printer {_size(case.printer)}  "
                f"{', '.join(case.features)}: {extra}")
            log(f"    recipe: {case.recipe}")
    except KeyboardInterrupt:
        log("interrupted: reporting the examples run so far")


def _size(printer):
    return "x".join(f"{p:g}" for p in printer)


def report(entries, seed, examples, max_theta):
    """The Markdown report of the log's entries (sorted by example number) and the counts."""
    rows = [entries[k] for k in sorted(entries) if k <= examples]
    counts = {s: sum(1 for e in rows if e["status"] == s)
              for s in ("chopped", "refused", "failed")}
    commits = sorted({e["commit"] for e in rows})
    partial = (f"**Partial: {len(rows)} of the {examples} examples.** " if len(rows) < examples
               else "")
    lines = ["# Chopper fuzz report", "",
             f"{partial}Written {time.strftime('%Y-%m-%d %H:%M')} UTC from the run's log; "
             f"seed {seed}, {examples} examples asked (solids needing at most {max_theta} "
             f"printer volumes), run at {', '.join(commits) or '–'} (code: "
             f"{rows[0]['code'] if rows else '–'}, the git trees of {', '.join(CODE)}). "
             "Seconds are each chop's own (search and build), not its checks'.", "",
             "| tried | chopped | explained refusals | failed |", "|---|---|---|---|",
             f"| {len(rows)} | {counts['chopped']} | {counts['refused']} | {counts['failed']} |",
             ""]
    chopped = [e for e in rows if e["status"] == "chopped"]
    if chopped:
        times = sorted(e["seconds"] for e in chopped)
        lines += [f"Chopped: {sum(e['pieces'] for e in chopped)} pieces, "
                  f"{sum(e['connectors'] for e in chopped)} connectors in all; "
                  f"seconds per chop median {times[len(times) // 2]:.1f}, max {times[-1]:.1f}.",
                  ""]
    refused = [e for e in rows if e["status"] == "refused"]
    if refused:
        lines += ["## Explained refusals", ""]
        lines += [f"- {e['k']}: {', '.join(e['features'])} (printer "
                  f"{_size(e['printer'])}): {e['detail'][:200]}"
                  for e in refused]
        lines.append("")
    if rows:
        lines += ["## Every example", "",
                  "| # | status | s | connectors | printer | what | pieces | recipe |",
                  "|---|---|---|---|---|---|---|---|"]
        lines += [f"| {e['k']} | {e['status']} | {e['seconds']:.1f} | {e['kind']} | "
                  f"{_size(e['printer'])} | {', '.join(e['features'])} | "
                  f"{e['pieces'] or ''} | `{e['recipe']}` |" for e in rows]
        lines.append("")
    failed = [e for e in rows if e["status"] == "failed"]
    if failed:
        lines += ["## Failures", ""]
        for e in failed:
            lines += [f"### {e['k']}. {', '.join(e['features'])}", "",
                      f"- printer {_size(e['printer'])} mm, connectors "
                      f"`{e['kind']}`, {e['seconds']:.1f} s, at {e['commit']}",
                      f"- recipe: `{e['recipe']}`",
                      f"- reproduce: `{e['command']}`",
                      f"- {e['detail']}", "", "```", e["trace"].rstrip(), "```", ""]
    return "\n".join(lines), counts


def parse_printer(text):
    parts = [float(v) for v in text.lower().split("x")]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError("printer must be XxYxZ in mm")
    return tuple(parts)


def parse_shard(text):
    index, count = (int(v) for v in text.split("/"))
    return index, count


def run_shards(args, argv):
    """Start one process per shard, wait for them (passing SIGTERM and Ctrl-C on)."""
    own = list(argv if argv is not None else sys.argv[1:])
    workers = [subprocess.Popen([sys.executable, os.path.abspath(__file__), *own,
                                 "--shard", f"{i}/{args.jobs}"]) for i in range(args.jobs)]
    try:
        for worker in workers:
            worker.wait()
    except KeyboardInterrupt:
        for worker in workers:
            worker.terminate()
        for worker in workers:
            worker.wait()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--examples", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="fuzz-report.md")
    parser.add_argument("--log", default="fuzz-log.jsonl",
                        help="JSON lines of finished examples: appended to, resumed from")
    parser.add_argument("--jobs", type=int, default=1, help="processes, one chop each at a time")
    parser.add_argument("--shard", type=parse_shard, help=argparse.SUPPRESS)
    parser.add_argument("--timeout", type=float, default=600,
                        help="seconds of CPU time one example may take before it counts as a "
                        "failure (0: none)")
    parser.add_argument("--rerun-failed", action="store_true",
                        help="run again the examples the log holds as failed (the last entry "
                        "of an example counts)")
    parser.add_argument("--minutes", type=float,
                        help="start no example after this long; report what was run")
    parser.add_argument("--max-theta", type=int, default=12,
                        help="skip solids whose box needs more printer volumes (the test: 8)")
    parser.add_argument("--replay", metavar="RECIPE", help="run one recipe (from a report)")
    parser.add_argument("--printer", type=parse_printer, default=(200.0, 200.0, 200.0))
    parser.add_argument("--connector", default="pentagon", choices=("none", "pentagon"))
    args = parser.parse_args(argv)

    for stop in (signal.SIGINT, signal.SIGTERM):     # SIGTERM ends the run as Ctrl-C does
        signal.signal(stop, _stop)
    code = versions()[1]      # the code this run tests, as it was when the run started
    if args.jobs > 1 and not args.shard and not args.replay:
        run_shards(args, argv)
    else:
        from ChopperWorkbench.cad.freecad import ensure_freecad
        App = ensure_freecad()
        import test_fuzz
        test_fuzz.MAX_THETA = args.max_theta
        if args.replay:
            return replay(App, args)
        fuzz(App, args.examples, args.seed, args.timeout, args.log,
             shard=args.shard or (0, 1), minutes=args.minutes, rerun_failed=args.rerun_failed)
        if args.shard:
            return 0
    text, counts = report(read_log(args.log, args.seed, code), args.seed,
                          args.examples, args.max_theta)
    with open(args.out, "w") as out:
        out.write(text + "\n")
    print()
    print(text)
    print(f"\nreport written to {os.path.abspath(args.out)}")
    return 1 if counts["failed"] else 0


def replay(App, args):
    import test_fuzz
    case = test_fuzz.Case(args.replay, args.printer, args.connector, ["replay"])
    shape = test_fuzz.prepared(case)
    if shape is None:
        print("the recipe gives no input for the chop (invalid, no volume, or more than "
              f"{test_fuzz.MAX_THETA} printer volumes)")
        return 2
    status, outcome, trace = run_one(App, case, shape, args.timeout)
    print(f"{status}: {outcome.seconds:.1f} s, {outcome.pieces} pieces, "
          f"{outcome.connectors} connectors {outcome.detail}")
    if trace:
        print(trace)
    return 1 if status == "failed" else 0


if __name__ == "__main__":
    sys.exit(main())
