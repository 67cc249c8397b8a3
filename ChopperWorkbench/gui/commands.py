"""Commands of the Chopper workbench, and the check of its Python dependencies.

Importing this module registers the commands with FreeCAD (Gui.addCommand).
"""

import importlib
import importlib.util
import os
import sys
import traceback

import FreeCAD
import FreeCADGui

from .. import dependencies
from ..dependencies import requirements
from .selection import chop_source, selected_chop

translate = FreeCAD.Qt.translate
QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP


# Command names, in toolbar and menu order.
COMMANDS = ["Chopper_Chop", "Chopper_PlaceConnectors", "Chopper_Explode", "Chopper_Export"]

ICON_DIR = os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
    "Resources",
    "icons",
)


def missing_python_packages():
    """The required packages (pyproject.toml's, see dependencies.py) that cannot be imported,
    by their pip names, in that order. The 0.20 Addon Manager does not install them (trimesh is
    not on its pip allow-list), so we check them ourselves.

    A real import, not just a lookup, so that a broken install (for example a
    wheel built for another Python) also counts as missing.
    """
    missing = []
    for requirement in requirements():
        if requirement.optional:
            continue
        try:
            importlib.import_module(requirement.module)
        except Exception:
            missing.append(requirement.name)
    return missing


def user_packages_dir():
    """The folder FreeCAD adds to sys.path for user-installed Python packages.

    0.20 reads only <user data>/AdditionalPythonPackages; 0.21 and 1.x also
    read (and their Addon Manager installs into) a per-Python subfolder pyXY.
    """
    base = os.path.join(FreeCAD.getUserAppDataDir(), "AdditionalPythonPackages")
    versioned = os.path.join(base, "py%d%d" % sys.version_info[:2])
    major, minor = (int(v) for v in FreeCAD.Version()[:2])
    if (major, minor) >= (0, 21) or os.path.isdir(versioned):
        return versioned
    return base


def _pip_python():
    """The interpreter of the running FreeCAD's Python (compiled wheels must fit its ABI, and
    the install resolves against its numpy and scipy). Bundled builds (Windows, macOS,
    AppImage) ship one in FreeCAD's bin folder; distribution builds link the system Python,
    whose prefix sys.base_prefix gives (sys.executable is FreeCAD itself)."""
    exe = ".exe" if sys.platform == "win32" else ""
    version = "%d.%d" % sys.version_info[:2]
    candidates = [os.path.join(FreeCAD.getHomePath(), "bin", name + exe)
                  for name in ("python3", "python")]
    candidates.append(os.path.join(sys.base_prefix, "python.exe") if sys.platform == "win32"
                      else os.path.join(sys.base_prefix, "bin", "python" + version))
    for path in candidates:
        if os.path.isfile(path):
            return '"%s"' % path if " " in path else path
    return "python" + version


def install_hint(missing):
    """The command line that installs `missing` where FreeCAD will find them: dependencies.py
    run by FreeCAD's own Python, which pins that Python's numpy and scipy while pip resolves
    and installs only what is missing (a bare `pip install --target` would add numpy 2)."""
    script = os.path.abspath(dependencies.__file__)
    return '%s "%s" "%s" %s' % (_pip_python(), script, user_packages_dir(), " ".join(missing))


def missing_message(missing):
    """One line for the Report view: what is missing and how to install it."""
    hint = install_hint(missing)
    if importlib.util.find_spec("pip") is None:
        # stock Debian 13's python3.13, for one, has no pip until python3-pip is installed
        hint = translate(
            "Chopper", "pip for FreeCAD's Python (e.g. sudo apt-get install python3-pip), "
            "then: {0}").format(hint)
    return translate(
        "Chopper",
        "Chopper: missing Python packages: {0}. Install them with: {1} "
        "and restart FreeCAD.",
    ).format(", ".join(missing), hint)


def _message_box(title, text):
    # PySide here is FreeCAD's shim: on 0.20 it has no QtWidgets, and QtGui
    # re-exports the widget classes (also true on 1.x).
    from PySide import QtCore, QtGui

    box = QtGui.QMessageBox(
        QtGui.QMessageBox.Warning, title, text, QtGui.QMessageBox.Ok,
        FreeCADGui.getMainWindow(),
    )
    box.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)  # copy the command
    box.exec_()


def _dependencies_present():
    """True, or say what is missing (Report view and a message box) and return False."""
    missing = missing_python_packages()
    if not missing:
        return True
    FreeCAD.Console.PrintWarning(missing_message(missing) + "\n")
    _message_box(
        translate("Chopper", "Chopper: missing Python packages"),
        translate(
            "Chopper",
            "Chop needs these Python packages: {0}\n\n"
            "Install them with:\n{1}\n\nthen restart FreeCAD.",
        ).format(", ".join(missing), install_hint(missing)),
    )
    return False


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
    FreeCADGui.Control.showDialog(panel)
    # in view at once: FreeCAD 1.1 raises its Tasks view only later, if at all
    FreeCADGui.Control.showTaskView()
    return panel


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
            FreeCAD.Console.PrintError(traceback.format_exc())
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
