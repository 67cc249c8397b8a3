"""The workbench's Python packages inside FreeCAD: which are missing, where they go, and the
dialog that installs them.

FreeCAD's Addon Manager installs only the packages on its allow-list (trimesh yes, manifold3d and
rtree no), so the workbench checks its own list (pyproject.toml's, see dependencies.py) and
installs what is missing with pip, run by FreeCAD's own Python, into the folder FreeCAD adds to
sys.path for user packages.
"""

import importlib
import importlib.util
import logging
import os
import sys

import FreeCAD
import FreeCADGui

from .. import dependencies
from ..dependencies import requirements

translate = FreeCAD.Qt.translate
logger = logging.getLogger(__name__)


def _missing(optional):
    """The packages of the list (required, or optional ones that apply here) that cannot be
    imported, by their pip names, in the list's order. A real import, not just a lookup, so
    that a broken install (a wheel built for another Python) also counts as missing."""
    missing = []
    for requirement in requirements():
        if requirement.optional != optional or not requirement.applies_here():
            continue
        try:
            importlib.import_module(requirement.module)
        except Exception:
            missing.append(requirement.name)
    return missing


def missing_python_packages():
    """The required packages that cannot be imported (pip names, in pyproject.toml's order)."""
    return _missing(optional=False)


def missing_optional_packages():
    """The optional packages that apply to this machine and cannot be imported."""
    return _missing(optional=True)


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


def pip_python():
    """The path of the running FreeCAD's Python interpreter (compiled wheels must fit its ABI,
    and the install resolves against its numpy and scipy). Bundled builds (Windows, macOS,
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
            return path
    return "python" + version


def install_command(names):
    """[program, arguments...] that installs ``names`` where FreeCAD will find them:
    dependencies.py run by FreeCAD's own Python, which pins that Python's numpy and scipy while
    pip resolves and installs only what is missing (a bare `pip install --target` would add
    numpy 2)."""
    return [pip_python(), os.path.abspath(dependencies.__file__), user_packages_dir(), *names]


def install_hint(names):
    """install_command as one line to paste into a terminal."""
    program, script, target, *rest = install_command(names)
    program = '"%s"' % program if " " in program else program
    return '%s "%s" "%s" %s' % (program, script, target, " ".join(rest))


def pip_missing():
    """True when FreeCAD's Python has no pip (stock Debian's python3 until python3-pip)."""
    return importlib.util.find_spec("pip") is None


def missing_message(missing):
    """One line for the Report view (which says "Chopper: " first): what is missing and how to
    install it."""
    hint = install_hint(missing)
    if pip_missing():
        hint = translate(
            "Chopper", "pip for FreeCAD's Python (e.g. sudo apt-get install python3-pip), "
            "then: {0}").format(hint)
    return translate(
        "Chopper",
        "missing Python packages: {0}. Chop offers to install them; or install them "
        "with: {1} and restart FreeCAD.",
    ).format(", ".join(missing), hint)


class InstallDialog:
    """Installs the missing packages with pip, showing pip's output as it goes, then makes them
    importable in this session (their folder on sys.path) or, where an import still fails,
    offers to restart FreeCAD. ``dialog`` is the QDialog (objectName ChopperInstallDialog);
    ``exec()`` shows it modally and returns True when nothing required is missing any more."""

    def __init__(self, missing, optional=()):
        from PySide import QtCore, QtGui
        self.names = list(missing) + list(optional)
        installer = self

        class Dialog(QtGui.QDialog):
            def reject(self):           # Escape or the window's close button
                if installer.running():     # closing would kill pip mid-install
                    return
                super().reject()

        self.dialog = dialog = Dialog(FreeCADGui.getMainWindow())
        dialog.setObjectName("ChopperInstallDialog")
        dialog.setWindowTitle(translate("Chopper", "Chopper: install Python packages"))
        layout = QtGui.QVBoxLayout(dialog)
        lines = [translate("Chopper", "Chopper needs these Python packages, which FreeCAD's "
                           "Python does not have:")]
        why = {r.name: r.why for r in requirements()}   # each one's comment in pyproject.toml
        lines += ["  %s: %s" % (name, why.get(name, "")) for name in missing]
        if optional:
            lines.append(translate("Chopper", "and works faster with:"))
            lines += ["  %s: %s" % (name, why.get(name, "")) for name in optional]
        lines.append(translate("Chopper", "Install puts them in {0} (FreeCAD's folder for "
                               "user packages) with pip, for FreeCAD's Python {1}.")
                     .format(user_packages_dir(), "%d.%d" % sys.version_info[:2]))
        self.intro = QtGui.QLabel("\n".join(lines))
        self.intro.setWordWrap(True)
        self.intro.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)
        layout.addWidget(self.intro)
        self.log = QtGui.QPlainTextEdit()       # pip's own output, as it comes
        self.log.setReadOnly(True)
        self.log.setPlainText(translate("Chopper", "Or, in a terminal: {0}")
                              .format(install_hint(self.names)))
        self.log.setMinimumWidth(640)
        layout.addWidget(self.log)
        self.bar = QtGui.QProgressBar()
        self.bar.setRange(0, 0)                 # busy: pip gives no overall fraction
        self.bar.hide()
        layout.addWidget(self.bar)
        self.status = QtGui.QLabel()
        self.status.setWordWrap(True)
        layout.addWidget(self.status)
        buttons = QtGui.QHBoxLayout()
        self.install_button = QtGui.QPushButton(translate("Chopper", "Install"))
        self.restart_button = QtGui.QPushButton(translate("Chopper", "Restart FreeCAD"))
        self.close_button = QtGui.QPushButton(translate("Chopper", "Close"))
        self.restart_button.hide()
        for button in (self.install_button, self.restart_button, self.close_button):
            buttons.addWidget(button)
        for name in ("intro", "log", "status", "install_button", "restart_button",
                     "close_button"):      # names a script (and the GUI test) can find
            getattr(self, name).setObjectName(name.replace("_button", ""))
        layout.addLayout(buttons)
        self.install_button.clicked.connect(self.install)
        self.restart_button.clicked.connect(restart_freecad)
        self.close_button.clicked.connect(dialog.reject)
        self.process = None
        if pip_missing():
            self.install_button.setEnabled(False)
            self.status.setText(translate(
                "Chopper", "FreeCAD's Python has no pip: install it first (on Debian and "
                "Ubuntu: sudo apt-get install python3-pip), then restart FreeCAD."))

    def running(self):
        from PySide import QtCore
        return self.process is not None and self.process.state() != QtCore.QProcess.NotRunning

    def install(self):
        """Start pip (asynchronously: the dialog stays responsive and shows its output)."""
        from PySide import QtCore
        self.install_button.setEnabled(False)
        self.close_button.setEnabled(False)
        self.bar.show()
        self.status.setText(translate("Chopper", "Installing {0} …").format(", ".join(self.names)))
        self.log.setPlainText("")
        program, *arguments = install_command(self.names)
        self.process = process = QtCore.QProcess(self.dialog)
        process.setProcessChannelMode(QtCore.QProcess.MergedChannels)
        process.readyReadStandardOutput.connect(self._show_output)
        process.finished.connect(self._finished)
        process.errorOccurred.connect(self._failed_to_start)
        process.start(program, arguments)

    def _show_output(self):
        from PySide import QtGui
        text = bytes(self.process.readAllStandardOutput()).decode("utf-8", "replace")
        cursor = self.log.textCursor()
        cursor.movePosition(QtGui.QTextCursor.End)
        cursor.insertText(text)
        self.log.setTextCursor(cursor)
        self.log.ensureCursorVisible()

    def _failed_to_start(self, error):
        from PySide import QtCore
        if error == QtCore.QProcess.FailedToStart:
            self._done(translate("Chopper", "Could not start {0}: {1}")
                       .format(install_command(self.names)[0], self.process.errorString()))

    def _finished(self, code, *_):
        from PySide import QtCore
        self._show_output()
        if self.process.exitStatus() != QtCore.QProcess.NormalExit:
            code = "crashed"
        if code != 0:
            self._done(translate("Chopper", "pip failed (exit {0}); its output is above. Nothing "
                                 "of the workbench changed: fix what it says and try again.")
                       .format(code))
            return
        target = user_packages_dir()
        if target not in sys.path:          # a folder FreeCAD did not find at start-up
            sys.path.append(target)
        importlib.invalidate_caches()
        still = missing_python_packages()
        if still:
            self.restart_button.show()
            self._done(translate("Chopper", "Installed; {0} will import after FreeCAD restarts.")
                       .format(", ".join(still)))
        else:
            self._done(translate("Chopper", "Installed: Chopper is ready."))

    def _done(self, text):
        self.bar.hide()
        self.status.setText(text)
        self.install_button.setEnabled(bool(missing_python_packages()) and not pip_missing())
        self.close_button.setEnabled(True)
        logger.info(text)

    def exec(self):
        from .qt import run_modal
        run_modal(self.dialog)
        return not missing_python_packages()


def restart_freecad():
    """Close FreeCAD (it asks to save what is unsaved) and start it again with its arguments."""
    from PySide import QtCore, QtGui
    application = QtGui.QApplication.instance()
    arguments = list(application.arguments())[1:]
    if FreeCADGui.getMainWindow().close():
        QtCore.QProcess.startDetached(application.applicationFilePath(), arguments)
