"""Commands of the Chopper workbench.

Importing this module registers the commands with FreeCAD (Gui.addCommand).
"""

import logging
import os

import FreeCAD
import FreeCADGui

from . import install
from .qt import run_modal
from .selection import chop_source, selected_chop

translate = FreeCAD.Qt.translate
logger = logging.getLogger(__name__)
QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP


# Command names, in toolbar and menu order.
COMMANDS = ["Chopper_Chop", "Chopper_PlaceConnectors", "Chopper_Explode", "Chopper_Export"]

ICON_DIR = os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
    "Resources",
    "icons",
)


def _message_box(title, text):
    # PySide here is FreeCAD's shim: on 0.20 it has no QtWidgets, and QtGui
    # re-exports the widget classes (also true on 1.x).
    from PySide import QtCore, QtGui

    box = QtGui.QMessageBox(
        QtGui.QMessageBox.Warning, title, text, QtGui.QMessageBox.Ok,
        FreeCADGui.getMainWindow(),
    )
    box.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)  # copy the command
    run_modal(box)


def _dependencies_present():
    """True, or say what is missing (Report view) and offer to install it: True when the
    install dialog made everything importable."""
    missing = install.missing_python_packages()
    if not missing:
        return True
    logger.warning(install.missing_message(missing))
    return install.InstallDialog(missing, install.missing_optional_packages()).exec()


class ChopCommand:
    """Open the Chop task panel for the selected solid or mesh."""

    def GetResources(self):
        return {
            "Pixmap": os.path.join(ICON_DIR, "Chopper_Chop.svg"),
            "MenuText": QT_TRANSLATE_NOOP("Chopper_Chop", "Chop"),
            "ToolTip": QT_TRANSLATE_NOOP(
                "Chopper_Chop",
                "Split the selected solid or mesh into parts that fit the "
                "printer, with planar cuts and connectors",
            ),
        }

    def IsActive(self):
        return chop_source(FreeCADGui.Selection.getSelection()) is not None

    def Activated(self):
        if not _dependencies_present():
            return
        obj = chop_source(FreeCADGui.Selection.getSelection())
        if obj is None:
            return
        open_task_panel(obj)


def open_task_panel(source, previous=None):
    """Show the Chop task panel for ``source`` (``previous``: a Chop whose settings it starts
    from, replaced by the new result)."""
    if FreeCADGui.Control.activeDialog():
        _message_box(translate("Chopper", "Chopper"),
                     translate("Chopper", "Close the open task panel first."))
        return None
    from .task_panel import ChopTaskPanel
    panel = ChopTaskPanel(source, previous)
    _show_document_view(source.Document)
    FreeCADGui.Control.showDialog(panel)
    # in view at once: FreeCAD 1.1 raises its Tasks view only later, if at all
    FreeCADGui.Control.showTaskView()
    return panel


def _show_document_view(doc):
    """Bring a view of ``doc`` to the front when another window (FreeCAD 1.1's Start page) is:
    1.1 shows the Tasks panel as an overlay of the 3D view, hidden over the Start page."""
    from PySide import QtGui
    area = FreeCADGui.getMainWindow().centralWidget()
    if not isinstance(area, QtGui.QMdiArea):
        return
    mine = [w for w in area.subWindowList() if w.windowTitle().startswith(doc.Label + " : ")]
    if mine and area.activeSubWindow() not in mine:
        area.setActiveSubWindow(mine[0])


class PlaceConnectorsCommand:
    """Place the connectors of the selected Chop again, for its cuts as they are now."""

    def GetResources(self):
        return {
            "Pixmap": os.path.join(ICON_DIR, "Chopper_PlaceConnectors.svg"),
            "MenuText": QT_TRANSLATE_NOOP("Chopper_PlaceConnectors", "Place connectors"),
            "ToolTip": QT_TRANSLATE_NOOP(
                "Chopper_PlaceConnectors",
                "Place the connectors of the selected chop again, after a cut plane "
                "was moved or the connector settings changed",
            ),
        }

    def IsActive(self):
        return selected_chop() is not None

    def Activated(self):
        chop = selected_chop()
        if chop is None or not _dependencies_present():
            return
        doc = chop.Document
        doc.openTransaction("Place connectors")
        try:
            FreeCADGui.addModule("ChopperWorkbench.cad.document")
            FreeCADGui.doCommand(
                "ChopperWorkbench.cad.document.place_connectors("
                "App.getDocument(%r).getObject(%r))" % (doc.Name, chop.Name))
        except Exception as exc:
            doc.abortTransaction()
            logger.exception("placing connectors failed")
            lines = str(exc).strip().splitlines()
            _message_box(translate("Chopper", "Placing connectors failed"),
                         type(exc).__name__ + (": " + lines[0] if lines else ""))
            return
        doc.commitTransaction()


def _register():
    from .explode import ExplodeCommand
    from .export_command import ExportCommand
    for name, command in (("Chopper_Chop", ChopCommand()),
                          ("Chopper_PlaceConnectors", PlaceConnectorsCommand()),
                          ("Chopper_Explode", ExplodeCommand()),
                          ("Chopper_Export", ExportCommand())):
        if name not in FreeCADGui.listCommands():
            FreeCADGui.addCommand(name, command)


_register()
