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
