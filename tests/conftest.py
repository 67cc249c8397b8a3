"""Shared fixtures. Core tests need only numpy/trimesh; CAD and CLI tests import the real FreeCAD
(found by ChopperWorkbench.cad.freecad.ensure_freecad)."""

import json
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
DATA = os.path.join(ROOT, "tests", "data")     # the models the tests chop (LICENSES.md there)


@pytest.fixture(scope="session")
def App():
    from ChopperWorkbench.cad.freecad import ensure_freecad
    return ensure_freecad()


@pytest.fixture
def doc(App):
    document = App.newDocument("ChopperTest")
    name = document.Name
    yield document
    if name in App.listDocuments():   # a test may have closed it already
        App.closeDocument(name)


def model_case(name):
    """A model of tests/data with the scale and printer of its case (tests/data/cases.json) and
    its path."""
    with open(os.path.join(DATA, "cases.json")) as f:
        cases = json.load(f)["cases"]
    case = next(c for c in cases if c["file"] == name)
    return {**case, "path": os.path.join(DATA, name)}


def dependency_site_packages(python="%d.%d" % sys.version_info[:2]):
    """The site-packages folder that provides the dependencies to FreeCAD's GUI in the GUI
    tests: $CHOPPER_GUI_SITE_PACKAGES, else this test run's own (the venv `make test` made, at
    whatever path) when it is of FreeCAD's Python version ``python`` ("3.11"), else None."""
    import sysconfig
    from pathlib import Path
    if os.environ.get("CHOPPER_GUI_SITE_PACKAGES"):
        return Path(os.environ["CHOPPER_GUI_SITE_PACKAGES"])
    if python != "%d.%d" % sys.version_info[:2]:
        return None
    return Path(sysconfig.get_paths()["purelib"])


def flat_sheet(path):
    """Writes an OBJ of a flat sheet (a triangulated 12-point star in a tilted plane, no
    thickness, like corpus alligator.obj) and returns its path."""
    import numpy as np
    angles = np.arange(24) * np.pi / 12
    radii = np.where(np.arange(24) % 2, 40.0, 100.0)
    ring = np.column_stack([radii * np.cos(angles), radii * np.sin(angles), np.zeros(24)])
    points = np.vstack([[0.0, 0.0, 0.0], ring])
    tilt = np.array([[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]])
    lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in points @ tilt.T]
    lines += [f"f 1 {2 + k} {2 + (k + 1) % 24}" for k in range(24)]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return str(path)


def coil(turns=1.4, radius=30.0, wire=8.0, rise=5.0, spread=3.0, steps=120):
    """One closed tube swept along a spiral whose turns are closer than the wire is thick (a
    coil modelled without a boolean): a single surface passing through itself along the
    first 0.4 turn, the way a scan's fold or a limb pushed into a body does. The spiral also
    moves out by ``spread`` a turn, so no two faces of it lie in one plane."""
    import numpy as np
    import shapely
    import trimesh
    t = np.linspace(0.0, 2 * np.pi * turns, steps)
    r = radius + spread * t / (2 * np.pi)
    path = np.column_stack([r * np.cos(t), r * np.sin(t), rise * t / (2 * np.pi)])
    return trimesh.creation.sweep_polygon(shapely.Point(0, 0).buffer(wire / 2, 8), path)


def gui_packages():
    """(path in the user data folder, venv site-packages) where the install hint tells users to
    put the dependencies: AdditionalPythonPackages, in a pyXY subfolder from 0.21 on."""
    from ChopperWorkbench.cad.freecad import ensure_freecad
    from tools import freecad_gui
    site = dependency_site_packages()
    if not site.is_dir():
        pytest.fail("no site-packages with the dependencies at %s (make the venv, or set "
                    "CHOPPER_GUI_SITE_PACKAGES)" % site)
    return freecad_gui.dependency_packages(site, (int(v) for v in ensure_freecad().Version()[:2]))


def run_gui_script(script, tmp, timeout, env=None):
    """Run ``script`` in the real FreeCAD GUI under Xvfb with the addon (-M) and the
    dependencies where users put them; the script writes its result dict to $CHOPPER_GUI_OUT.
    Returns (result, FreeCAD's output); fails the test when FreeCAD or the result is missing or
    the script recorded errors."""
    from tools import freecad_gui
    xvfb, freecad = freecad_gui.find_binaries()
    if not (xvfb and freecad):
        pytest.fail("the GUI tests need xvfb-run and the FreeCAD GUI binary (found: xvfb-run=%s, "
                    "freecad=%s); install them (make test does: apt-get install xvfb "
                    "freecad-python3)" % (xvfb, freecad))
    out = tmp / "result.json"
    try:
        returncode, output, elapsed = freecad_gui.run(
            script, tmp, args=["-M", ROOT], packages=gui_packages(), timeout=timeout,
            env={"CHOPPER_GUI_OUT": str(out), **(env or {})})
    except TimeoutError as error:
        pytest.fail(str(error))
    print("FreeCAD GUI run: %.1f s, exit %s" % (elapsed, returncode))
    assert out.exists(), "no result from the GUI script; FreeCAD said:\n" + output[-3000:]
    result = json.loads(out.read_text())
    assert not result["errors"], "\n".join(result["errors"])
    return result, output
