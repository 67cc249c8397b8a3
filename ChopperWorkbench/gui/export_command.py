"""Chopper_Export: write the pieces (and dowel pins) of the selected chop and report.json to a
folder, as assembled or laid on the printer's bed. The work is cad.export.export_chop; this is
its dialog."""

import logging
import os

import FreeCAD
from PySide import QtCore, QtGui

from .qt import run_modal
from .selection import selected_chop

translate = FreeCAD.Qt.translate
logger = logging.getLogger(__name__)
QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP

ICON = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                    "Resources", "icons", "Chopper_Export.svg")
FORMAT_LABELS = (("step", "STEP"), ("stl", "STL"), ("3mf", "3MF"))


def is_mesh_chop(chop):
    return chop.Source is not None and chop.Source.isDerivedFrom("Mesh::Feature")


def default_formats(chop):
    """What a user most likely wants: B-rep solids as STEP and STL, meshes as STL and 3MF."""
    return ("stl", "3mf") if is_mesh_chop(chop) else ("step", "stl")


def default_folder(chop):
    """A new folder named after the chop, beside the saved document (else in the home folder)."""
    from ..cad.export import file_stem
    doc_file = chop.Document.FileName
    parent = os.path.dirname(doc_file) if doc_file else os.path.expanduser("~")
    return os.path.join(parent, file_stem(chop.Label))


class ExportDialog(QtGui.QDialog):
    """Folder, formats and pose for an export."""

    def __init__(self, chop, parent=None):
        super().__init__(parent)
        self.setWindowTitle(translate("Chopper", "Export pieces of {0}").format(chop.Label))
        layout = QtGui.QFormLayout(self)
        self.folder = QtGui.QLineEdit(default_folder(chop))
        browse = QtGui.QPushButton(translate("Chopper", "Browse…"))
        browse.clicked.connect(self.browse)
        row = QtGui.QHBoxLayout()
        row.addWidget(self.folder)
        row.addWidget(browse)
        layout.addRow(translate("Chopper", "Output folder"), row)
        formats = QtGui.QHBoxLayout()
        self.formats = {}
        for key, label in FORMAT_LABELS:
            box = self.formats[key] = QtGui.QCheckBox(label)
            box.setChecked(key in default_formats(chop))
            box.toggled.connect(self.update_ok)
            formats.addWidget(box)
        if is_mesh_chop(chop):
            self.formats["step"].setToolTip(translate(
                "Chopper", "From a mesh: a solid with one planar face per triangle"))
        layout.addRow(translate("Chopper", "Formats"), formats)
        self.scad = QtGui.QCheckBox(translate("Chopper", "chop.scad: an OpenSCAD program that "
                                                         "rebuilds the pieces"))
        self.scad.setToolTip(translate(
            "Chopper", "With the source as chop-source.stl beside it; render a piece with a new "
                       "fit: openscad -D part=3 -D clearance=0.25 -o part3.stl chop.scad"))
        layout.addRow(translate("Chopper", "OpenSCAD"), self.scad)
        self.print_ready = QtGui.QCheckBox(translate(
            "Chopper", "Plates and assembly sheet: the pieces packed on the printer's bed in "
                       "their print poses, and how they go together"))
        self.print_ready.setChecked(True)
        self.print_ready.setToolTip(translate(
            "Chopper", "plates/plate_N.3mf (and .stl) and assembly.svg / assembly.html"))
        layout.addRow(translate("Chopper", "Print"), self.print_ready)
        self.pose = QtGui.QComboBox()
        self.pose.addItem(translate("Chopper", "Assembly pose: as the pieces sit in the model"),
                          "assembly")
        self.pose.addItem(translate("Chopper", "Print pose: each piece laid on the printer's "
                                               "bed"), "print")
        layout.addRow(translate("Chopper", "Pose"), self.pose)
        self.buttons = QtGui.QDialogButtonBox(QtGui.QDialogButtonBox.Ok
                                              | QtGui.QDialogButtonBox.Cancel)
        self.buttons.accepted.connect(self.accept)
        self.buttons.rejected.connect(self.reject)
        layout.addRow(self.buttons)
        self.folder.textChanged.connect(self.update_ok)
        self.update_ok()

    def browse(self):
        folder = QtGui.QFileDialog.getExistingDirectory(
            self, translate("Chopper", "Output folder"), self.folder.text())
        if folder:
            self.folder.setText(folder)

    def update_ok(self, *_):
        ok = bool(self.folder.text().strip()) and any(b.isChecked()
                                                      for b in self.formats.values())
        self.buttons.button(QtGui.QDialogButtonBox.Ok).setEnabled(ok)

    def options(self):
        """(folder, formats, pose, chop.scad too, plates and sheet too) as chosen."""
        return (os.path.expanduser(self.folder.text().strip()),
                tuple(k for k, _ in FORMAT_LABELS if self.formats[k].isChecked()),
                self.pose.itemData(self.pose.currentIndex()), self.scad.isChecked(),
                self.print_ready.isChecked())


def _message(kind, title, text):
    import FreeCADGui
    run_modal(QtGui.QMessageBox(kind, title, text, QtGui.QMessageBox.Ok,
                                FreeCADGui.getMainWindow()))


class ExportCommand:
    """Export the selected chop's pieces, pins and report.json."""

    def GetResources(self):
        return {
            "Pixmap": ICON,
            "MenuText": QT_TRANSLATE_NOOP("Chopper_Export", "Export pieces…"),
            "ToolTip": QT_TRANSLATE_NOOP(
                "Chopper_Export",
                "Write every piece and dowel pin of the selected chop (STEP, STL, 3MF), as "
                "assembled or laid on the printer's bed, with plates, an assembly sheet and "
                "report.json"),
        }

    def IsActive(self):
        return selected_chop() is not None

    def Activated(self):
        import FreeCADGui
        chop = selected_chop()
        if chop is None:
            return
        dialog = ExportDialog(chop, FreeCADGui.getMainWindow())
        if run_modal(dialog) != QtGui.QDialog.Accepted:
            return
        folder, formats, pose, scad, print_ready = dialog.options()
        overwrite = False
        if os.path.isdir(folder) and os.listdir(folder):
            answer = QtGui.QMessageBox.question(
                FreeCADGui.getMainWindow(), translate("Chopper", "Replace folder?"),
                translate("Chopper", "{0} already holds files. Replace the whole folder with "
                                     "the exported pieces?").format(folder),
                QtGui.QMessageBox.Yes | QtGui.QMessageBox.No, QtGui.QMessageBox.No)
            if answer != QtGui.QMessageBox.Yes:
                return
            overwrite = True
        from ..cad import export
        QtGui.QApplication.setOverrideCursor(QtCore.Qt.WaitCursor)
        try:
            paths = export.export_chop(chop, folder, formats, pose, overwrite, scad, print_ready)
        except Exception as exc:
            logger.exception("export failed")
            QtGui.QApplication.restoreOverrideCursor()
            lines = str(exc).strip().splitlines()
            _message(QtGui.QMessageBox.Warning, translate("Chopper", "Export failed"),
                     type(exc).__name__ + (": " + lines[0] if lines else ""))
            return
        QtGui.QApplication.restoreOverrideCursor()
        written = sum(len(files) for _, _, files in os.walk(folder))   # the plates' too
        logger.info(translate("Chopper", "{0} files written to {1}").format(written, folder))

