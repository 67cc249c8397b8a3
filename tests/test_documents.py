"""Chopped documents over time: opened by a newer version that added properties, and opened by a
FreeCAD without the workbench at all."""

import json
import shutil
import subprocess
import textwrap

import pytest

from test_joints import chop_bar


def test_a_document_from_an_older_version_gains_the_new_properties(doc, App, tmp_path):
    from ChopperWorkbench.cad import document
    chop, _ = chop_bar(doc)
    piece, connector = document.pieces_of(chop)[0], document.connectors_of(chop)[0]
    # an older version knew none of these: drop them, as its files would lack them
    chop.removeProperty("Seed")
    piece.removeProperty("ConnectorIssues")
    connector.removeProperty("TipChamfer")
    source = chop.Source                      # and its Source was a local link
    chop.removeProperty("Source")
    chop.addProperty("App::PropertyLink", "Source", "Chop")
    chop.Source = source
    path = str(tmp_path / "old.FCStd")
    doc.saveAs(path)
    names = (chop.Name, piece.Name, connector.Name)
    source_name = source.Name
    App.closeDocument(doc.Name)
    reopened = App.openDocument(path)
    try:
        chop, piece, connector = (reopened.getObject(n) for n in names)
        assert chop.Seed == 0 and piece.ConnectorIssues == []
        assert chop.getTypeIdOfProperty("Source") == "App::PropertyLinkGlobal"
        assert chop.Source.Name == source_name
        assert connector.TipChamfer.Value == pytest.approx(0.4)
        for p in document.pieces_of(chop):
            p.touch()
        reopened.recompute()
        assert all(p.isValid() for p in document.pieces_of(chop))
        assert all(not p.ConnectorIssues for p in document.pieces_of(chop))
    finally:
        App.closeDocument(reopened.Name)


def test_a_chopped_document_opens_without_the_workbench(doc, App, tmp_path):
    """FreeCAD cannot load the proxies, says so, and still shows the pieces as last computed."""
    from ChopperWorkbench.cad import document
    chop, _ = chop_bar(doc)
    volumes = {p.Name: p.Shape.Volume for p in document.pieces_of(chop)}
    path = tmp_path / "chopped.FCStd"
    doc.saveAs(str(path))
    freecadcmd = shutil.which("freecadcmd") or shutil.which("freecadcmd-python3")
    assert freecadcmd, "freecadcmd is needed (apt-get install freecad-python3)"
    out = tmp_path / "seen.json"
    script = tmp_path / "open.py"
    script.write_text(textwrap.dedent(f"""
        import json, sys
        sys.path = [p for p in sys.path if "ChopperWorkbench" not in p and "/work/" not in p
                    and not p.endswith("main")]
        import FreeCAD
        doc = FreeCAD.openDocument({str(path)!r})
        seen = {{o.Name: o.Shape.Volume for o in doc.Objects
                 if o.Name.startswith("Piece") and hasattr(o, "Shape")}}
        json.dump({{"volumes": seen, "count": len(doc.Objects)}}, open({str(out)!r}, "w"))
        """))
    # an empty working folder and no PYTHONPATH: the addon is not importable
    run = subprocess.run([freecadcmd, str(script)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=120, env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    # the proxies really were not loaded (not found, or refused by Debian's restore guard)
    assert "ChopperWorkbench.cad.features" in run.stdout + run.stderr
    seen = json.loads(out.read_text())
    assert seen["volumes"] == pytest.approx(volumes, rel=1e-9)
    assert seen["count"] == len(doc.Objects)
