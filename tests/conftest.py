"""Shared fixtures. Core tests need only numpy/trimesh; CAD and CLI tests import the real FreeCAD
(found by ChopperWorkbench.cad.freecad.ensure_freecad)."""

import json
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
CORPUS = os.path.join(ROOT, "..", "shared", "corpus")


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


def corpus_cases():
    """The corpus cases (cases.json), or [] when ../shared/corpus is absent."""
    path = os.path.join(CORPUS, "cases.json")
    if not os.path.isfile(path):
        return []
    with open(path) as f:
        return json.load(f)["cases"]


def corpus_case(name):
    for case in corpus_cases():
        if case["file"].endswith(name):
            return {**case, "path": os.path.join(CORPUS, case["file"])}
    pytest.fail(f"corpus case {name} missing: ../shared/corpus must sit beside the repository")
