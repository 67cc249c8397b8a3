"""The long fuzz run (``make fuzz``): random CSG solids chopped, hundreds of them.

Uses the generator and the checks of tests/test_fuzz.py (make_case through random_case: the
same choices the hypothesis strategy makes, drawn from a seeded random.Random so that every
example is new; prepared; check_case), but keeps going after a failure: every example is recorded as chopped, an explained refusal (a SearchError
saying no connector fits), or a failure with its recipe and error. At the end the counts and every
failure are printed and written to a Markdown report (--out, default fuzz-report.md in the folder
it is run from).

    .venv/bin/python tools/fuzz.py [--examples 300] [--seed 0] [--minutes M] [--out fuzz-report.md]
    .venv/bin/python tools/fuzz.py --replay RECIPE --printer 120x200x90 --connector pentagon

Ctrl-C or SIGTERM (a background job started by a script ignores SIGINT) ends the run at once,
--minutes after the example in progress; either way with the report of the examples finished.
Exit status: 0 when nothing failed, 1 otherwise."""

import argparse
import os
import signal
import sys
import time
import traceback

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))


class ExampleTimeout(Exception):
    pass


def _alarm(signum, frame):
    raise ExampleTimeout("the example took longer than --timeout")


def run_one(App, case, shape, timeout):
    """(status, outcome or None, error text): status chopped | refused | failed."""
    import test_fuzz
    started = time.perf_counter()
    if timeout:
        signal.signal(signal.SIGALRM, _alarm)
        signal.alarm(int(timeout))
    try:
        outcome = test_fuzz.check_case(App, case, shape)
        return outcome.status, outcome, ""
    except Exception as error:          # noqa: BLE001  (every failure is recorded)
        seconds = time.perf_counter() - started
        kind = "broken invariant" if isinstance(error, test_fuzz.InvariantError) else "exception"
        lines = traceback.format_exception(type(error), error, error.__traceback__)
        outcome = test_fuzz.Outcome("failed", seconds=seconds, detail=f"{kind}: "
                                    f"{type(error).__name__}: {error}")
        return "failed", outcome, "".join(lines[-12:])
    finally:
        if timeout:
            signal.alarm(0)


def fuzz(App, examples, seed, timeout, log=print, minutes=None):
    """Run ``examples`` cases that are input for the chop (test_fuzz.prepared: others are drawn
    again), for at most ``minutes``; case k of a seed is always the same. Returns [(case, status,
    outcome, traceback)]."""
    import test_fuzz
    results = []
    number = 0
    end = time.monotonic() + 60 * minutes if minutes else float("inf")
    try:
        while len(results) < examples and number < 50 * examples:
            if time.monotonic() > end:
                log(f"--minutes {minutes:g} is up: reporting the examples run so far")
                break
            case = test_fuzz.random_case(seed, number)
            number += 1
            shape = test_fuzz.prepared(case)
            if shape is None:
                continue
            status, outcome, trace = run_one(App, case, shape, timeout)
            results.append((case, status, outcome, trace))
            extra = (f"{outcome.pieces} pieces, {outcome.connectors} connectors"
                     if status == "chopped" else outcome.detail[:200])
            log(f"[{len(results)}/{examples}] {status:8s} {outcome.seconds:6.1f} s  "
                f"{case.kind:8s} printer {'x'.join(f'{p:g}' for p in case.printer)}  "
                f"{', '.join(case.features)}: {extra}")
            log(f"    recipe: {case.recipe}")
    except KeyboardInterrupt:
        log("interrupted: reporting the examples run so far")
    return results


def report(results, seed, seconds, examples, max_theta):
    counts = {s: sum(1 for _, status, _, _ in results if status == s)
              for s in ("chopped", "refused", "failed")}
    lines = ["# Chopper fuzz report", "",
             f"{time.strftime('%Y-%m-%d %H:%M:%S')}, seed {seed}, "
             f"{examples} examples asked (solids needing at most {max_theta} printer volumes), "
             f"{seconds:.0f} s", "",
             "| tried | chopped | explained refusals | failed |", "|---|---|---|---|",
             f"| {len(results)} | {counts['chopped']} | {counts['refused']} | {counts['failed']} |",
             ""]
    chopped = [o for _, s, o, _ in results if s == "chopped"]
    if chopped:
        times = sorted(o.seconds for o in chopped)
        lines += [f"Chopped: {sum(o.pieces for o in chopped)} pieces, "
                  f"{sum(o.connectors for o in chopped)} connectors in all; "
                  f"seconds per chop median {times[len(times) // 2]:.1f}, max {times[-1]:.1f}.",
                  ""]
    refused = [(c, o) for c, s, o, _ in results if s == "refused"]
    if refused:
        lines += ["## Explained refusals", ""]
        lines += [f"- {', '.join(c.features)} (printer {c.printer}): {o.detail[:200]}"
                  for c, o in refused]
        lines.append("")
    if results:
        lines += ["## Every example", "",
                  "| # | status | s | connectors | printer | what | pieces | recipe |",
                  "|---|---|---|---|---|---|---|---|"]
        for k, (case, status, outcome, _) in enumerate(results, 1):
            lines.append(f"| {k} | {status} | {outcome.seconds:.1f} | {case.kind} | "
                         f"{'x'.join(f'{p:g}' for p in case.printer)} | "
                         f"{', '.join(case.features)} | {outcome.pieces or ''} | "
                         f"`{case.recipe}` |")
        lines.append("")
    failed = [(c, o, t) for c, s, o, t in results if s == "failed"]
    if failed:
        lines += ["## Failures", ""]
        for k, (case, outcome, trace) in enumerate(failed, 1):
            lines += [f"### {k}. {', '.join(case.features)}", "",
                      f"- printer {case.printer} mm, connectors `{case.kind}`, "
                      f"{outcome.seconds:.1f} s",
                      f"- recipe: `{case.recipe}`",
                      f"- reproduce: `{case.command()}`",
                      f"- {outcome.detail}", "", "```", trace.rstrip(), "```", ""]
    return "\n".join(lines), counts


def parse_printer(text):
    parts = [float(v) for v in text.lower().split("x")]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError("printer must be XxYxZ in mm")
    return tuple(parts)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--examples", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="fuzz-report.md")
    parser.add_argument("--timeout", type=float, default=600,
                        help="seconds one example may take before it counts as a failure (0: none)")
    parser.add_argument("--minutes", type=float,
                        help="start no example after this long; report what was run")
    parser.add_argument("--max-theta", type=int, default=12,
                        help="skip solids whose box needs more printer volumes (the test: 8)")
    parser.add_argument("--replay", metavar="RECIPE", help="run one recipe (from a report)")
    parser.add_argument("--printer", type=parse_printer, default=(200.0, 200.0, 200.0))
    parser.add_argument("--connector", default="pentagon", choices=("none", "pentagon"))
    args = parser.parse_args(argv)

    signal.signal(signal.SIGTERM, signal.default_int_handler)   # ends the run as Ctrl-C does
    from ChopperWorkbench.cad.freecad import ensure_freecad
    App = ensure_freecad()
    import test_fuzz
    test_fuzz.MAX_THETA = args.max_theta

    if args.replay:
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

    started = time.perf_counter()
    results = fuzz(App, args.examples, args.seed, args.timeout, minutes=args.minutes)
    text, counts = report(results, args.seed, time.perf_counter() - started, args.examples,
                          args.max_theta)
    with open(args.out, "w") as out:
        out.write(text + "\n")
    print()
    print(text)
    print(f"\nreport written to {os.path.abspath(args.out)}")
    return 1 if counts["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
