# ChopperWorkbench: registers the Chopper workbench when the FreeCAD GUI starts.
#
# FreeCAD exec()s this file from inside one of its own functions, which has two
# consequences: __file__ is undefined, and names defined here at top level are
# not visible inside the methods below. So every method imports what it needs.
# Heavy imports (the commands, numpy, trimesh ...) wait for Initialize(), which
# runs the first time the user switches to the workbench.

import FreeCAD
import FreeCADGui


def _chopper_icon_path():
    """Absolute path of the workbench icon, found without running the package."""
    import importlib.util
    import os

    import FreeCAD

    try:
        # FreeCAD puts the addon root on sys.path, so the package is findable;
        # find_spec locates it without executing its __init__.py.
        spec = importlib.util.find_spec("ChopperWorkbench")
        root = os.path.dirname(list(spec.submodule_search_locations)[0])
    except Exception:
        root = os.path.join(FreeCAD.getUserAppDataDir(), "Mod", "ChopperWorkbench")
    return os.path.join(root, "Resources", "icons", "ChopperWorkbench.svg")


class ChopperWorkbench(FreeCADGui.Workbench):
    """Split a model into printable parts with planar cuts and connectors."""

    def Initialize(self):
        import FreeCAD

        from ChopperWorkbench.gui import commands  # registers the commands
        from ChopperWorkbench.gui import install

        QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP  # the name lupdate looks for
        self.appendToolbar(QT_TRANSLATE_NOOP("Workbench", "Chopper"), commands.COMMANDS)
        self.appendMenu(QT_TRANSLATE_NOOP("Workbench", "&Chopper"), commands.COMMANDS)
        # The workbench must load even without its Python dependencies: say
        # once, in the Report view, what is missing and how to install it.
        missing = install.missing_python_packages()
        if missing:
            install.logger.warning(install.missing_message(missing))

    def GetClassName(self):
        return "Gui::PythonWorkbench"


# Set here rather than in the class body, which cannot see this file's names.
QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP
ChopperWorkbench.MenuText = QT_TRANSLATE_NOOP("Workbench", "Chopper")
ChopperWorkbench.ToolTip = QT_TRANSLATE_NOOP(
    "Workbench",
    "Split a model too big for your 3D printer into printable parts "
    "with planar cuts and connectors",
)
ChopperWorkbench.Icon = _chopper_icon_path()
FreeCADGui.addWorkbench(ChopperWorkbench())


def _add_preferences():
    """Edit → Preferences → Chopper, available before the workbench is first activated."""
    try:
        from ChopperWorkbench.gui import preferences
        preferences.register()
    except Exception as error:  # never keep FreeCAD from starting
        import FreeCAD
        FreeCAD.Console.PrintWarning("Chopper: no preferences page: %s\n" % error)


def _connect_to_the_gui():
    """From the start, not only once the workbench is activated (a document may be opened
    before): the package's log goes to the Report view, and the document layer, which imports
    nothing of the GUI, gives new and restored objects their view providers."""
    try:
        from ChopperWorkbench.gui import report_view, view_providers
        report_view.install()
        view_providers.register()
    except Exception as error:  # never keep FreeCAD from starting
        import FreeCAD
        FreeCAD.Console.PrintWarning("Chopper: not connected to the GUI: %s\n" % error)


_connect_to_the_gui()
_add_preferences()
