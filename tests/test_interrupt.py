"""Ctrl-C on the command line, mid-search: once, the best plan so far is finished and written
(exit 3); twice, exit 130, nothing written, nothing left behind."""

import json
import os
import signal
import subprocess
import sys
import time

from conftest import ROOT, model_case


def _chop_and_press_ctrl_c(tmp_path, presses, printer="50x50x50"):
    """Start a chop of the bunny (60 beam steps on the 50 mm printer), press Ctrl-C ``presses``
    times once its search is under way; returns (exit status, stderr, output folder)."""
    case = model_case("Bunny-LowPoly.stl")
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "ChopperWorkbench.cli", "chop", case["path"], "--scale",
         str(case["scale"]), "--printer", printer, "--out", str(out), "--connector", "none",
         "--no-labels"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,                 # its own process group, like a terminal's job
        # and, like a foreground job, Ctrl-C not ignored: a test run started in the background
        # (`make test &`, a CI runner) ignores SIGINT, and a child inherits that
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # wait until the beam search is under way (its first step's line, after the quick plan's),
    # then press Ctrl-C
    lines = [process.stdout.readline() for _ in range(3)]
    assert lines[1].startswith("first plan:") and lines[2].startswith("step 1:"), lines
    for _ in range(presses):
        time.sleep(0.5)
        os.killpg(process.pid, signal.SIGINT)   # the terminal sends it to the whole group
    stdout, stderr = process.communicate(timeout=600)
    return process.returncode, stdout, stderr, out


def test_ctrl_c_once_mid_search_writes_the_best_plan_so_far(tmp_path):
    code, stdout, stderr, out = _chop_and_press_ctrl_c(tmp_path, 1)
    assert code == 3, stderr
    assert "finishing the best plan so far" in stderr and "Traceback" not in stderr
    assert "stopped by Ctrl-C" in stdout
    with open(out / "report.json") as f:
        report = json.load(f)
    assert report["search"]["stopped"] == "asked"
    assert len(report["pieces"]) > 1
    assert all(piece["fits"] for piece in report["pieces"])


def test_ctrl_c_twice_mid_search_leaves_nothing(tmp_path):
    case = model_case("Bunny-LowPoly.stl")
    before = open(case["path"], "rb").read()
    code, _, stderr, out = _chop_and_press_ctrl_c(tmp_path, 2)
    assert code == 130, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines[-1] == "chopper: interrupted; nothing was written", stderr
    assert "Traceback" not in stderr
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []     # no hidden staging folder either
    assert open(case["path"], "rb").read() == before
