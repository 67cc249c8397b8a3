"""Ctrl-C on the command line, mid-search: exit 130, nothing written, nothing left behind."""

import os
import signal
import subprocess
import sys
import time

from conftest import ROOT, model_case


def test_ctrl_c_mid_search_leaves_nothing(tmp_path):
    case = model_case("Bunny-LowPoly.stl")     # 60 beam steps for this printer
    out = tmp_path / "out"
    before = open(case["path"], "rb").read()
    process = subprocess.Popen(
        [sys.executable, "-m", "ChopperWorkbench.cli", "chop", case["path"], "--scale",
         str(case["scale"]), "--printer", "50x50x50", "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,                 # its own process group, like a terminal's job
        # and, like a foreground job, Ctrl-C not ignored: a test run started in the background
        # (`make test &`, a CI runner) ignores SIGINT, and a child inherits that
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # wait until the beam search is under way (its first step's line), then press Ctrl-C
    lines = [process.stdout.readline() for _ in range(2)]
    assert lines[1].startswith("step 1:"), lines
    time.sleep(0.5)
    os.killpg(process.pid, signal.SIGINT)       # the terminal sends it to the whole group
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines[-1] == "chopper: interrupted; nothing was written", stderr
    assert "Traceback" not in stderr
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []     # no hidden staging folder either
    assert open(case["path"], "rb").read() == before
