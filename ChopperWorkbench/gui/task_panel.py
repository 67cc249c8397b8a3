"""The Chop task panel: printer, search and connector settings, seams from faces picked in the
3D view; OK runs the search in a worker thread (the GUI stays live, with progress and Cancel)
and adds the result as one undo step. Cancel or a failure leaves the document as it was."""

import threading
import traceback

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from ..cad import document, features
from ..core.connectors import ConnectorSettings
from . import preferences

translate = FreeCAD.Qt.translate
CUSTOM = "Custom"
TYPES = [("auto", "Pegs, keys on thin walls"), ("pentagon", "Pentagonal peg and socket"),
         ("key", "Key and groove (thin walls)"), ("dowel", "Dowel pin and holes"),
         ("none", "None (glue)")]
POLL_MS = 100
ACTIVE = []     # the panel on screen, for scripts and tests: ACTIVE[0]


def _spin(value, low, high, step=1.0, decimals=2, suffix=" mm"):
    box = QtGui.QDoubleSpinBox()
    box.setRange(low, high)
    box.setDecimals(decimals)
    box.setSingleStep(step)
    box.setSuffix(suffix)
    box.setValue(value)
    return box


class ChopTaskPanel:
    """Task panel of Chopper_Chop for one source object (solid or mesh)."""

    def __init__(self, source, previous=None):
        self.source = source
        self.previous = previous      # a Chop to start from and replace
        self.doc = source.Document
        self.job = self.worker = None
        self.cancel = threading.Event()
        self.progress = None
        self.error = None
        self.chop = None
        self.avoid, self.prefer = [], []
        self.timer = QtCore.QTimer()
        self.timer.timeout.connect(self._poll)
        self.form = self._build_form(self._defaults(previous))
        ACTIVE[:] = [self]

    # ----------------------------------------------------------------- the form

    @staticmethod
    def _defaults(previous):
        """The user's preferred settings, or those of the Chop being edited."""
        values = preferences.defaults()
        if previous is not None:
            values.update(printer=tuple(float(v) for v in features.Chop.printer(previous)),
                          printer_name=None, beam_width=previous.BeamWidth,
                          plane_spacing=previous.PlaneSpacing.Value,
                          connector_radius=previous.Circumradius.Value,
                          min_connector_radius=previous.MinCircumradius.Value,
                          clearance=previous.Clearance.Value,
                          depth_clearance=previous.DepthClearance.Value,
                          connector_type=previous.ConnectorType.lower())
        return values

    def _build_form(self, defaults):
        form = QtGui.QWidget()
        form.setWindowTitle(translate("Chopper", "Chop"))
        layout = QtGui.QVBoxLayout(form)

        printer = QtGui.QGroupBox(translate("Chopper", "Printer"))
        grid = QtGui.QFormLayout(printer)
        self.preset = QtGui.QComboBox()
        self.presets = preferences.all_presets()
        for name, _ in self.presets:
            self.preset.addItem(name)
        self.preset.addItem(translate("Chopper", CUSTOM))
        self.size = [_spin(v, 1.0, 10000.0, 5.0, 1) for v in defaults["printer"]]
        grid.addRow(translate("Chopper", "Preset"), self.preset)
        for axis, box in zip("XYZ", self.size):
            grid.addRow(translate("Chopper", "Build volume {0}").format(axis), box)
        names = [n for n, _ in self.presets]
        name = defaults.get("printer_name")
        self.preset.setCurrentIndex(names.index(name) if name in names else len(names))
        self.preset.currentIndexChanged.connect(self._preset_chosen)
        self._preset_chosen(self.preset.currentIndex())
        for box in self.size:
            box.valueChanged.connect(self._size_edited)
        layout.addWidget(printer)

        search = QtGui.QGroupBox(translate("Chopper", "Search"))
        grid = QtGui.QFormLayout(search)
        self.beam = QtGui.QSpinBox()
        self.beam.setRange(1, 64)
        self.beam.setValue(int(defaults["beam_width"]))
        self.spacing = _spin(defaults["plane_spacing"], 0.5, 100.0, 1.0, 1)
        self.beam.setToolTip(translate("Chopper", "Trees kept at each step: wider is slower and "
                                                  "may find better cuts"))
        self.spacing.setToolTip(translate("Chopper", "Distance between candidate cuts: smaller "
                                                     "is finer and slower"))
        grid.addRow(translate("Chopper", "Beam width"), self.beam)
        grid.addRow(translate("Chopper", "Plane spacing"), self.spacing)
        layout.addWidget(search)

        joints = QtGui.QGroupBox(translate("Chopper", "Connectors"))
        grid = QtGui.QFormLayout(joints)
        self.kind = QtGui.QComboBox()
        for _, label in TYPES:
            self.kind.addItem(translate("Chopper", label))
        self.radius = _spin(defaults["connector_radius"], 0.5, 50.0, 0.5)
        self.min_radius = _spin(defaults["min_connector_radius"], 0.5, 50.0, 0.5)
        self.clearance = _spin(defaults["clearance"], 0.0, 2.0, 0.05)
        self.depth_clearance = _spin(defaults.get("depth_clearance", 0.3), 0.0, 5.0, 0.05)
        kinds = [k for k, _ in TYPES]
        self.kind.setCurrentIndex(kinds.index(defaults.get("connector_type", "auto")))
        grid.addRow(translate("Chopper", "Type"), self.kind)
        grid.addRow(translate("Chopper", "Circumradius"), self.radius)
        grid.addRow(translate("Chopper", "Smallest circumradius"), self.min_radius)
        grid.addRow(translate("Chopper", "Clearance"), self.clearance)
        grid.addRow(translate("Chopper", "Depth clearance"), self.depth_clearance)
        layout.addWidget(joints)

        more = QtGui.QGroupBox(translate("Chopper", "Structure and seams"))
        grid = QtGui.QFormLayout(more)
        self.upright = QtGui.QCheckBox(translate("Chopper", "Avoid stressed sections, with up ="))
        self.up = [_spin(v, -1.0, 1.0, 0.1, 3, "") for v in (0.0, 0.0, 1.0)]
        row = QtGui.QHBoxLayout()
        for box in self.up:
            row.addWidget(box)
        grid.addRow(self.upright, row)
        self.avoid_button = QtGui.QPushButton(translate("Chopper", "Avoid seams here"))
        self.prefer_button = QtGui.QPushButton(translate("Chopper", "Prefer seams here"))
        self.avoid_label, self.prefer_label = QtGui.QLabel("–"), QtGui.QLabel("–")
        for button in (self.avoid_button, self.prefer_button):
            button.setToolTip(translate("Chopper", "Takes the faces of the model selected in "
                                                   "the 3D view"))
        self.avoid_button.clicked.connect(lambda: self._take_faces(self.avoid, self.avoid_label))
        self.prefer_button.clicked.connect(lambda: self._take_faces(self.prefer,
                                                                    self.prefer_label))
        grid.addRow(self.avoid_button, self.avoid_label)
        grid.addRow(self.prefer_button, self.prefer_label)
        if document.is_mesh_object(self.source):   # a mesh has no faces to mark
            for widget in (self.avoid_button, self.prefer_button):
                widget.setEnabled(False)
        layout.addWidget(more)

        self.bar = QtGui.QProgressBar()
        self.bar.setRange(0, 0)
        self.bar.hide()
        self.status = QtGui.QLabel(translate("Chopper", "Chop '{0}': press OK to search.")
                                   .format(self.source.Label))
        self.status.setWordWrap(True)
        layout.addWidget(self.bar)
        layout.addWidget(self.status)
        return form

    def _preset_chosen(self, index):
        if index < len(self.presets):
            for box, value in zip(self.size, self.presets[index][1]):
                box.blockSignals(True)
                box.setValue(value)
                box.blockSignals(False)

    def _size_edited(self, _):
        self.preset.blockSignals(True)
        self.preset.setCurrentIndex(len(self.presets))      # Custom
        self.preset.blockSignals(False)

    def _take_faces(self, names, label):
        names[:] = [name for sel in FreeCADGui.Selection.getSelectionEx()
                    if sel.Object == self.source for name in sel.SubElementNames
                    if name.startswith("Face")]
        label.setText(", ".join(names) or "–")

    # ------------------------------------------------------------- the settings

    def settings(self):
        """(SearchSettings, ConnectorSettings, avoid, prefer) from the form."""
        joints = ConnectorSettings(TYPES[self.kind.currentIndex()][0], self.radius.value(),
                                   min(self.min_radius.value(), self.radius.value()), None,
                                   self.clearance.value(), self.depth_clearance.value())
        joints.validate()
        settings = document.default_settings(joints, [box.value() for box in self.size])
        settings.beam_width = self.beam.value()
        # One process: forking worker processes from this thread, beside Qt's, can deadlock
        # the children on locks other threads held at the fork (seen: the search never ended).
        settings.workers = 1
        settings.plane_spacing = self.spacing.value()
        if self.upright.isChecked():
            up = tuple(box.value() for box in self.up)
            if not any(up):
                raise ValueError(translate("Chopper", "the up direction cannot be zero"))
            settings.upright = up
            settings.weights["structure"] = 1.0
        return settings, joints, list(self.avoid), list(self.prefer)

    # ---------------------------------------------------------------- the work

    @property
    def running(self):
        return self.worker is not None and self.worker.is_alive()

    def accept(self):
        """OK: start the search; the panel closes when the result is in the document."""
        if self.running:
            return False
        try:
            settings, joints, avoid, prefer = self.settings()
            self.job = document.ChopJob(self.source, settings, joints, avoid, prefer)
        except Exception as error:
            self._show_error(error)
            return False
        self.cancel.clear()
        self.error = self.progress = None
        self.worker = threading.Thread(target=self._work, name="Chopper search", daemon=True)
        self.bar.show()
        self.status.setText(translate("Chopper", "Searching…"))
        self.worker.start()
        self.timer.start(POLL_MS)
        return False            # stay open until the worker is done

    def reject(self):
        """Cancel: stop a running search (nothing is added), then close."""
        if self.running:
            self.cancel.set()
            self.status.setText(translate("Chopper", "Cancelling…"))
            while self.worker.is_alive():
                QtGui.QApplication.processEvents()
                self.worker.join(0.05)
        self.timer.stop()
        self._close()
        return True

    def _close(self):
        ACTIVE[:] = []
        FreeCADGui.Control.closeDialog()

    def _work(self):
        try:
            self.job.run(self._progress, self.cancel.is_set)
        except BaseException as error:       # shown by _poll, in the GUI thread
            self.error = error
            self.error_text = traceback.format_exc()

    def _progress(self, progress):
        self.progress = progress

    def _poll(self):
        """GUI thread: show the worker's progress; build the result when it is done."""
        p = self.progress
        if p is not None:
            best = min(p.beam)
            self.status.setText(translate(
                "Chopper", "Step {0}: {1} cuts evaluated, best {2} parts ({3} fit), {4:.0f} s")
                .format(p.step, p.candidates, best[1], best[2], p.elapsed_s))
        if self.running:
            return
        self.timer.stop()
        self.bar.hide()
        if self.cancel.is_set():
            self.status.setText(translate("Chopper", "Cancelled: nothing was changed."))
            return
        if self.error is not None:
            FreeCAD.Console.PrintError(self.error_text)
            self._show_error(self.error)
            return
        self.doc.openTransaction("Chop")
        try:
            if self.previous is not None:       # editing a chop: the new one replaces it
                document.remove_chop(self.previous)
            self.chop = self.job.build(self.doc)
        except Exception as error:
            self.doc.abortTransaction()
            FreeCAD.Console.PrintError(traceback.format_exc())
            self._show_error(error)
            return
        self.doc.commitTransaction()
        self._close()

    def _show_error(self, error):
        lines = str(error).strip().splitlines()
        text = lines[0] if lines else type(error).__name__
        self.status.setText(translate("Chopper", "Not chopped: {0}").format(text))
        FreeCAD.Console.PrintWarning("Chopper: " + text + "\n")

    def getStandardButtons(self):
        return int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)
