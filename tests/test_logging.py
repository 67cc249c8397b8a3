"""The GUI's Report view handler, headless: FreeCAD's console is stood in for by a recorder."""

import logging
import sys
import types

from ChopperWorkbench.gui import report_view


def test_records_go_to_the_report_view_at_their_level_once(monkeypatch):
    said = []
    console = types.SimpleNamespace(**{
        name: (lambda text, name=name: said.append((name, text)))
        for name in ("PrintLog", "PrintMessage", "PrintWarning", "PrintError")})
    monkeypatch.setitem(sys.modules, "FreeCAD", types.SimpleNamespace(Console=console))
    package = logging.getLogger("ChopperWorkbench")
    monkeypatch.setattr(package, "handlers", list(package.handlers))
    monkeypatch.setattr(package, "level", package.level)
    report_view.install()
    report_view.install()                     # a second call adds no second handler
    log = logging.getLogger("ChopperWorkbench.cad.document")
    log.debug("detail %d", 1)
    log.info("3 pieces")
    log.warning("a section has no connector")
    log.error("failed")
    assert said == [("PrintLog", "Chopper: detail 1\n"), ("PrintMessage", "Chopper: 3 pieces\n"),
                    ("PrintWarning", "Chopper: a section has no connector\n"),
                    ("PrintError", "Chopper: failed\n")]
