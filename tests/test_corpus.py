"""Corpus cases through `chopper chop` with default settings (only the case's --scale and
--printer), each output checked by tools/verify.py: the quick ones, whose models are kept in
tests/data; `make corpus` runs all of them from the corpus beside the repository
(bench/corpus.md)."""

import pytest

from conftest import flat_sheet, model_case
from test_cli import chopper, read_back

# Default-settings wall time on this 2-core machine (bench/corpus.md), seconds.
QUICK = {"Bunny-LowPoly.stl": 5, "bent_arm.stl": 3, "bracket.stl": 12, "loop_hinge.stl": 7,
         "maya_marker.stl": 3, "moon_wrench.stl": 4, "planetary_gears.stl": 10,
         "tadpole.stl": 3, "trimesh_featuretype.step": 18}


@pytest.mark.parametrize("name", sorted(QUICK))
def test_model_case_chops_with_default_settings(name, tmp_path, App):
    case = model_case(name)
    printer = tuple(float(v) for v in case["printer_mm"])
    out = tmp_path / "out"
    code, stdout, stderr = chopper(case["path"], "--scale", case["scale"], "--printer",
                                   "x".join(f"{v:g}" for v in printer), "--out", out)
    assert "Traceback" not in stderr
    report = read_back(out, App, printer)       # valid, fitting, no overlap, volumes add up
    folders = [out / s["folder"] for s in report["solids"]] if "solids" in report else [out]
    # a solid's own folder: verify reads a CAD input's solid again, not a mesh's body
    reports = [read_back(folder, App, printer, reread=None) for folder in folders]
    glued = [s for r in reports for s in r["sections_without_connector"]]
    # exit 0; or 2 with the pieces written, when some section is too thin for any connector
    assert code == (2 if glued else 0), stderr
    if glued:
        assert len(stderr.strip().splitlines()) == 1 and "must be glued" in stderr
    assert sum(len(r["pieces"]) for r in reports) >= 2
    for folder, r in zip(folders, reports):
        # every cross-section component has a connector, or is named with the reason it has none
        joined = {c["component"] for c in r["connectors"]}
        assert all(k in joined or s["reason"] for k, s in enumerate(r["sections"]))
        reopened(App, folder / r["document"], r)


def reopened(App, path, report):
    """The saved document reopens with working proxies and recomputes to fitting pieces."""
    doc = App.openDocument(str(path))
    try:
        pieces = [o for o in doc.Objects if type(getattr(o, "Proxy", None)).__name__
                  in ("Piece", "MeshPiece")]
        assert len(pieces) == sum(not p.get("pin") for p in report["pieces"])
        for piece in pieces:
            piece.touch()
        doc.recompute()
        assert all(p.FitsPrinter and "Invalid" not in p.State for p in pieces)
    finally:
        App.closeDocument(doc.Name)


def test_a_flat_sheet_is_refused_in_one_line(tmp_path):
    out = tmp_path / "out"
    code, _, stderr = chopper(flat_sheet(tmp_path / "sheet.obj"), "--printer", "200x200x200",
                              "--out", out)
    assert code == 2 and len(stderr.strip().splitlines()) == 1
    assert "flat sheet" in stderr and not out.exists()
