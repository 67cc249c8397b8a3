"""The Chop task panel: printer, search, connector and label settings, seams from faces picked
in the 3D view, and before OK what the printer means for the model (the fewest pieces it can
take, a rough time). OK runs the search in a worker process (cad.search_process, every core;
the GUI stays live, showing the best tree's cut planes as a temporary preview, with Cancel),
then adds the result as one undo step through Gui.doCommand, so that a macro records the chop
as a call of cad.document.chop. Cancel or a failure leaves the document as it was."""

import logging
import threading
import time
import traceback

import numpy as np

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from ..cad import document, features, shapes
from ..core import estimate, printpose
from ..core.objectives import default_weights
from . import preferences
from .qt import flags_int

translate = FreeCAD.Qt.translate
logger = logging.getLogger(__name__)
CUSTOM = "Custom"
# (connector kind, its name in the box: short, the box is COMBO_CHARACTERS wide on FreeCAD 1.1's
# narrow panel, and what it makes, shown as the entry's tip)
TYPES = [("auto", "Automatic", "Pentagonal pegs where they fit, keys on walls too thin for one"),
         ("pentagon", "Pegs", "Pentagonal peg and socket"),
         ("key", "Keys", "Key and groove, for thin walls"),
         ("dowel", "Dowel pins", "Dowel pin and holes: each pin is printed as a piece of its own"),
         ("none", "None (glue)", "No joints: glue the cut faces")]
POLL_MS = 100
COMBO_CHARACTERS = 12   # a choice box is as wide as this many characters, at least
ACTIVE = []     # the panel on screen, for scripts and tests: ACTIVE[0]
# A printer on which the model needs more pieces than this by its volume alone is refused: the
# wrong units or a typo (a search that long would run for hours).
MAX_PIECES = 300
MAX_SIDE = 100000.0        # mm
CANCEL_WAIT_S = 0.5        # Cancel waits this long for the worker thread, then leaves it
# The weights the panel offers (structure goes with the up direction), and their labels.
WEIGHTS = [("part", "Number of parts"), ("util", "Printer utilization"),
           ("connector", "Room for connectors"), ("fragility", "No thin fins"),
           ("seam", "Hidden seams"), ("symmetry", "Symmetry"), ("support", "Little support")]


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
        self.progress = self._shown = None
        self.error = None
        self.chop = None              # the Chop made, shown in the panel until OK or Cancel
        self.undo_mark = None         # the document's UndoCount right after making it
        self.preview = None
        self.started = None
        self.timer = QtCore.QTimer()
        self.timer.timeout.connect(self._poll)
        self.geometry = _model_size(source)
        defaults = self._defaults(source, previous)
        self.avoid, self.prefer = list(defaults["avoid"]), list(defaults["prefer"])
        self.form = self._build_form(defaults)
        self._printer_changed()
        ACTIVE[:] = [self]

    # ----------------------------------------------------------------- the form

    @staticmethod
    def _defaults(source, previous):
        """The user's preferred settings, or every setting of the Chop being edited."""
        values = preferences.defaults()
        values.update(connector_type="auto", depth_clearance=0.3, connector_length=0.0,
                      time_limit=0.0, overhang=printpose.OVERHANG_DEG,
                      min_wall=1.2, seed=0, labels=True, upright=None, structure=1.0,
                      weights=default_weights(), avoid=[], prefer=[], result=None)
        if previous is None:
            return values
        printer = tuple(float(v) for v in features.Chop.printer(previous))
        named = [name for name, size in preferences.all_presets() if tuple(size) == printer]
        radius = previous.Circumradius.Value
        length = previous.ConnectorLength.Value
        up = tuple(previous.Upright)
        weights = {name: float(getattr(previous, prop))
                   for name, prop in features.Chop.WEIGHTS.items()}
        if previous.ConnectorType == "None":        # 0 there means glue, not the user's weight
            weights["connector"] = default_weights()["connector"]
        values.update(
            printer=printer, printer_name=named[0] if named else CUSTOM,
            beam_width=previous.BeamWidth, plane_spacing=previous.PlaneSpacing.Value,
            time_limit=previous.TimeLimit, overhang=features.Chop.overhang(previous),
            connector_radius=radius, min_connector_radius=previous.MinCircumradius.Value,
            clearance=previous.Clearance.Value, depth_clearance=previous.DepthClearance.Value,
            connector_type=previous.ConnectorType.lower(),
            connector_length=0.0 if abs(length - 2 * radius) < 1e-9 else length,
            min_wall=previous.MinWall.Value, seed=int(previous.Seed),
            labels=bool(previous.Labels), upright=up if any(up) else None,
            structure=weights["structure"] if any(up) else 1.0, weights=weights,
            avoid=_faces(previous.AvoidSeams, source), prefer=_faces(previous.PreferSeams, source),
            result=features.plan_of(previous).objective)
        return values

    def _build_form(self, defaults):
        form = QtGui.QWidget()
        form.setWindowTitle(translate("Chopper", "Chop"))
        outer = QtGui.QVBoxLayout(form)
        outer.setContentsMargins(0, 0, 0, 0)
        # What the panel says comes first, at the top of the task view.
        self.status = QtGui.QLabel(translate("Chopper", "Chop '{0}': press OK to search.")
                                   .format(self.source.Label))
        self.estimate = QtGui.QLabel()
        # The parts of the best tree that fit, of its parts. Not a busy bar: its animation
        # costs FreeCAD's process half a core (measured under Xvfb), taken from the search.
        self.bar = QtGui.QProgressBar()
        self.bar.setFormat(translate("Chopper", "%v of %m parts fit"))
        self.bar.hide()
        # During the search: take the best tree now, finished greedily
        self.hurry = QtGui.QPushButton(translate("Chopper", "Use the best plan so far"))
        self.hurry.setToolTip(translate(
            "Chopper", "Stop improving: the best tree of the search is finished one cut at a "
                       "time (every piece fits) and chopped"))
        self.hurry.clicked.connect(self._hurry)
        self.hurry.hide()
        for label in (self.status, self.estimate):
            label.setWordWrap(True)
            label.setSizePolicy(QtGui.QSizePolicy.Ignored, QtGui.QSizePolicy.Preferred)
            outer.addWidget(label)
        outer.addWidget(self.bar)
        outer.addWidget(self.hurry)
        self.result = QtGui.QLabel()          # the objective's terms of the chop just made
        self.result.setWordWrap(True)
        self.result.setSizePolicy(QtGui.QSizePolicy.Ignored, QtGui.QSizePolicy.Preferred)
        self.result.hide()
        outer.addWidget(self.result)
        if defaults["result"]:
            last = QtGui.QLabel(translate("Chopper", "Last result: {0}")
                                .format(_terms(defaults["result"])))
            last.setWordWrap(True)
            last.setSizePolicy(QtGui.QSizePolicy.Ignored, QtGui.QSizePolicy.Preferred)
            outer.addWidget(last)
        # The fields below, at their full height: FreeCAD's task view scrolls the panel as a
        # whole (a scroll area of our own inside it kept to ~400 px, and clipped the fields
        # on the right where its scroll bar took their room)
        self.fields = QtGui.QWidget()
        layout = QtGui.QVBoxLayout(self.fields)
        layout.setContentsMargins(0, 0, 0, 0)
        outer.addWidget(self.fields, 1)

        printer, grid = _group(translate("Chopper", "Printer"), layout)
        self.preset = QtGui.QComboBox()
        self.presets = preferences.all_presets()
        for name, size in self.presets:     # the name, and the size it stands for
            self.preset.addItem(f"{name} ({' x '.join(f'{v:g}' for v in size)} mm)")
        self.preset.addItem(translate("Chopper", CUSTOM))
        # From 0, so that a 0 typed is refused with a message rather than silently clamped.
        self.size = [_spin(v, 0.0, MAX_SIDE, 5.0, 1) for v in defaults["printer"]]
        grid.addRow(translate("Chopper", "Preset"), self.preset)
        for axis, box in zip("XYZ", self.size):
            grid.addRow(translate("Chopper", "Size {0}").format(axis), box)
        names = [n for n, _ in self.presets]
        name = defaults.get("printer_name")
        self.preset.setCurrentIndex(names.index(name) if name in names else len(names))
        self.preset.currentIndexChanged.connect(self._preset_chosen)
        self._preset_chosen(self.preset.currentIndex())
        for box in self.size:
            box.valueChanged.connect(self._size_edited)
        self.overhang = _spin(defaults["overhang"], 1.0, 89.0, 5.0, 0, "°")
        self.overhang.setToolTip(translate(
            "Chopper", "Faces leaning out more than this from vertical need support: the search "
                       "prefers pieces that need little, and each piece goes on the bed where "
                       "it needs least (PrusaSlicer's stock profiles: 40°)"))
        grid.addRow(translate("Chopper", "Overhang angle"), self.overhang)

        search, grid = _group(translate("Chopper", "Search"), layout)
        self.beam = QtGui.QSpinBox()
        self.beam.setRange(1, 64)
        self.beam.setValue(int(defaults["beam_width"]))
        self.spacing = _spin(defaults["plane_spacing"], 0.5, 100.0, 1.0, 1)
        self.beam.setToolTip(translate("Chopper", "Trees kept at each step: wider is slower and "
                                                  "may find better cuts"))
        self.spacing.setToolTip(translate("Chopper", "Distance between candidate cuts: smaller "
                                                     "is finer and slower"))
        for box in (self.beam, self.spacing):
            box.valueChanged.connect(self._printer_changed)
        self.time_limit = _spin(defaults["time_limit"], 0.0, 24 * 3600.0, 10.0, 0, " s")
        self.time_limit.setSpecialValueText(translate("Chopper", "No limit"))
        self.time_limit.setToolTip(translate(
            "Chopper", "Seconds of search; then the best plan so far is finished one cut at a "
                       "time, so every piece still fits"))
        grid.addRow(translate("Chopper", "Beam width"), self.beam)
        grid.addRow(translate("Chopper", "Plane spacing"), self.spacing)
        grid.addRow(translate("Chopper", "Time limit"), self.time_limit)

        joints, grid = _group(translate("Chopper", "Connectors"), layout)
        self.kind = QtGui.QComboBox()
        for index, (_, label, tip) in enumerate(TYPES):
            self.kind.addItem(translate("Chopper", label))
            self.kind.setItemData(index, translate("Chopper", tip), QtCore.Qt.ToolTipRole)
        self.radius = _spin(defaults["connector_radius"], 0.5, 50.0, 0.5)
        self.min_radius = _spin(defaults["min_connector_radius"], 0.5, 50.0, 0.5)
        self.length = _spin(defaults["connector_length"], 0.0, 200.0, 0.5)
        self.length.setSpecialValueText(translate("Chopper", "2 × circumradius"))
        self.clearance = _spin(defaults["clearance"], 0.0, 2.0, 0.05)
        self.depth_clearance = _spin(defaults["depth_clearance"], 0.0, 5.0, 0.05)
        self.min_wall = _spin(defaults["min_wall"], 0.1, 20.0, 0.1)
        self.seed = QtGui.QSpinBox()
        self.seed.setRange(0, 2 ** 31 - 1)
        self.seed.setValue(int(defaults["seed"]))
        self.seed.setToolTip(translate("Chopper", "The same seed places the same connectors"))
        kinds = [kind for kind, *_ in TYPES]
        self.kind.setCurrentIndex(kinds.index(defaults.get("connector_type", "auto")))
        for label, box in (("Type", self.kind), ("Circumradius", self.radius),
                           ("Smallest circumradius", self.min_radius),
                           ("Length", self.length), ("Clearance", self.clearance),
                           ("Depth clearance", self.depth_clearance),
                           ("Wall around sockets", self.min_wall), ("Seed", self.seed)):
            grid.addRow(translate("Chopper", label), box)

        more, grid = _group(translate("Chopper", "Structure and seams"), layout)
        self.upright = QtGui.QCheckBox(translate("Chopper", "Avoid stressed sections"))
        self.upright.setToolTip(translate("Chopper", "Cuts avoid the sections most stressed by "
                                                     "the model's own weight, standing on 'up'"))
        up = defaults["upright"]
        self.upright.setChecked(up is not None)
        self.up = [_spin(v, -1.0, 1.0, 0.1, 3, "") for v in (up or (0.0, 0.0, 1.0))]
        row = QtGui.QHBoxLayout()
        for box in self.up:
            row.addWidget(box)
        self.structure = _spin(defaults["structure"], 0.0, 100.0, 0.1, 2, "")
        grid.addRow(self.upright)
        grid.addRow(translate("Chopper", "Up"), row)
        grid.addRow(translate("Chopper", "Weight"), self.structure)
        self.upright.toggled.connect(self._upright_toggled)
        self._upright_toggled(self.upright.isChecked())
        self.avoid_button = QtGui.QPushButton(translate("Chopper", "Avoid seams here"))
        self.prefer_button = QtGui.QPushButton(translate("Chopper", "Prefer seams here"))
        self.avoid_label = QtGui.QLabel(", ".join(self.avoid) or "–")
        self.prefer_label = QtGui.QLabel(", ".join(self.prefer) or "–")
        for button in (self.avoid_button, self.prefer_button):
            button.setToolTip(translate("Chopper", "Takes the faces of the model selected in "
                                                   "the 3D view"))
        for label in (self.avoid_label, self.prefer_label):
            label.setWordWrap(True)
        self.avoid_button.clicked.connect(lambda: self._take_faces(self.avoid, self.avoid_label))
        self.prefer_button.clicked.connect(lambda: self._take_faces(self.prefer,
                                                                    self.prefer_label))
        grid.addRow(self.avoid_button, self.avoid_label)
        grid.addRow(self.prefer_button, self.prefer_label)
        if document.is_mesh_object(self.source):   # a mesh has no faces to mark
            for widget in (self.avoid_button, self.prefer_button):
                widget.setEnabled(False)

        weights, grid = _group(translate("Chopper", "Objective weights"), layout)
        self.weights = {}
        for name, label in WEIGHTS:
            box = self.weights[name] = _spin(defaults["weights"][name], 0.0, 100.0, 0.05, 2, "")
            grid.addRow(translate("Chopper", label), box)
        weights.setToolTip(translate("Chopper", "α of each objective of the search (0 switches "
                                                "it off); the defaults are the paper's, and 2 for "
                                                "ours, Little support (20: no support wherever a "
                                                "few more cuts allow)"))

        labels, grid = _group(translate("Chopper", "Labels"), layout)
        self.labels = QtGui.QCheckBox(translate("Chopper", "Number the pieces"))
        self.labels.setToolTip(translate("Chopper", "Deboss each piece's number, and the number "
                                                    "of the piece it joins, into its cut faces"))
        self.labels.setChecked(bool(defaults["labels"]))
        grid.addRow(self.labels)
        layout.addStretch(1)
        for combo in form.findChildren(QtGui.QComboBox):
            # a long entry ("Bambu Lab A1 mini (180 x 180 x 180 mm)") must not widen the panel
            # past FreeCAD's combo view: the box shows what fits, its list shows it all
            combo.setSizeAdjustPolicy(QtGui.QComboBox.AdjustToMinimumContentsLengthWithIcon)
            combo.setMinimumContentsLength(COMBO_CHARACTERS)
        self.built = True
        return form

    def _upright_toggled(self, on):
        for box in self.up + [self.structure]:
            box.setEnabled(on)

    def _preset_chosen(self, index):
        if index < len(self.presets):
            for box, value in zip(self.size, self.presets[index][1]):
                box.blockSignals(True)
                box.setValue(value)
                box.blockSignals(False)
        if getattr(self, "built", False):
            self._printer_changed()

    def _size_edited(self, _):
        self.preset.blockSignals(True)
        self.preset.setCurrentIndex(len(self.presets))      # Custom
        self.preset.blockSignals(False)
        self._printer_changed()

    def _printer_changed(self, *_):
        """Say, as the sizes are typed, what the printer means for the model, or why it is
        refused."""
        problem = self._printer_problem()
        if problem:
            self.estimate.setText(problem)
            self.estimate.setStyleSheet("color: #c00000")
            return
        self.estimate.setStyleSheet("")
        g = self.geometry
        if g is None:
            self.estimate.setText("")
            return
        printer = self.printer()
        least, theta0 = g.least(printer), g.theta0(printer)
        pieces = (translate("Chopper", "At least 1 piece") if least == 1 else
                  translate("Chopper", "At least {0} pieces").format(least))
        boxes = (translate("Chopper", "its bounding box fits in 1 printer volume") if theta0 == 1
                 else translate("Chopper", "its bounding box spans {0} printer volumes")
                 .format(theta0))
        self.estimate.setText(translate("Chopper", "{0} (by volume); {1}. Search: roughly {2}.")
                              .format(pieces, boxes, _duration(g.search_seconds(
                                  printer, self.beam.value(), self.spacing.value()))))

    def printer(self):
        return tuple(box.value() for box in self.size)

    def _remember_printer(self):
        """The printer of a chop kept is the next new chop's: a preset by its name, else the
        custom size (Edit → Preferences → Chopper shows it)."""
        index = self.preset.currentIndex()
        name = self.presets[index][0] if index < len(self.presets) else CUSTOM
        preferences.set_defaults(printer_name=name, printer=self.printer())

    def _printer_problem(self):
        """Why the printer size is refused (one line), or ""."""
        printer = self.printer()
        if min(printer) <= 0:
            return translate("Chopper", "Every printer side must be more than 0 mm.")
        if self.geometry is not None and self.geometry.least(printer) > MAX_PIECES:
            return translate(
                "Chopper", "On a {0} mm printer '{1}' needs at least {2} pieces by its volume "
                           "alone, more than {3}: check the printer size and the model's units.")\
                .format(" x ".join(f"{v:g}" for v in printer), self.source.Label,
                        self.geometry.least(printer), MAX_PIECES)
        return ""

    def _take_faces(self, names, label):
        names[:] = [name for sel in FreeCADGui.Selection.getSelectionEx()
                    if sel.Object == self.source for name in sel.SubElementNames
                    if name.startswith("Face")]
        label.setText(", ".join(names) or "–")

    # ------------------------------------------------------------- the settings

    def options(self):
        """The chop's settings from the form, as document.chop_job takes them."""
        kind = TYPES[self.kind.currentIndex()][0]
        weights = {name: box.value() for name, box in self.weights.items()}
        upright = None
        if self.upright.isChecked():
            upright = tuple(box.value() for box in self.up)
            weights["structure"] = self.structure.value()
        if kind == "none":
            weights["connector"] = 0.0
        return dict(printer=self.printer(), beam_width=self.beam.value(),
                    plane_spacing=self.spacing.value(), time_limit=self.time_limit.value(),
                    overhang=self.overhang.value(),
                    weights=weights, upright=upright,
                    avoid=list(self.avoid), prefer=list(self.prefer), connector=kind,
                    connector_radius=self.radius.value(),
                    min_connector_radius=self.min_radius.value(),
                    connector_length=self.length.value() or None,
                    clearance=self.clearance.value(),
                    depth_clearance=self.depth_clearance.value(),
                    min_wall=self.min_wall.value(), seed=self.seed.value(),
                    labels=self.labels.isChecked())

    # ---------------------------------------------------------------- the work

    @property
    def running(self):
        return self.worker is not None and self.worker.is_alive()

    def accept(self):
        """OK: start the search; once the result is in the document (shown in the panel with
        its objective's terms), OK keeps it and closes."""
        if self.chop is not None:
            self._remember_printer()
            self._close()
            return True
        if self.running:
            return False
        problem = self._printer_problem()
        if problem:
            self._show_error(problem)
            return False
        try:
            self.chosen = self.options()
            self.job = document.chop_job(self.source, **self.chosen)
        except Exception as error:
            self._show_error(error)
            return False
        self.cancel.clear()
        self.error = self.progress = self._shown = None
        self.worker = threading.Thread(target=self._work, name="Chopper search", daemon=True)
        self.fields.setEnabled(False)
        self.bar.setRange(0, 1)
        self.bar.setValue(0)
        self.bar.show()
        self.hurry.setEnabled(True)
        self.hurry.show()
        self.status.setText(translate("Chopper", "Searching…"))
        self.started = time.perf_counter()
        self.worker.start()
        self.timer.start(POLL_MS)
        return False            # stay open until the worker is done

    def reject(self):
        """Cancel: end a running search at once (its worker processes are killed; nothing is
        added), or remove the chop just made (undo its step), then close."""
        if self.chop is not None:
            self._discard()
        elif self.running:
            self.cancel.set()
            self.job.stop()
            self.status.setText(translate("Chopper", "Cancelling…"))
            # The thread ends as soon as it sees the worker gone; one still reading the source
            # works on copies, and is left to finish unheard.
            end = time.perf_counter() + CANCEL_WAIT_S
            while self.worker.is_alive() and time.perf_counter() < end:
                QtGui.QApplication.processEvents()
                self.worker.join(0.02)
        self.timer.stop()
        self._remove_preview()
        self._close()
        return True

    def _close(self):
        ACTIVE[:] = []
        FreeCADGui.Control.closeDialog()

    def _work(self):
        try:
            self.job.search(self._progress, self.cancel.is_set)
        except BaseException as error:       # shown by _poll, in the GUI thread
            self.error = error
            self.error_text = traceback.format_exc()

    def _progress(self, progress):
        self.progress = progress

    def _hurry(self):
        """"Use the best plan so far": the search finishes its best tree now."""
        if self.running:
            self.job.hurry()
            self.hurry.setEnabled(False)
            self.status.setText(translate("Chopper", "Finishing the best plan so far…"))

    def _poll(self):
        """GUI thread: show the worker's progress and the best tree's cuts; build the result
        when it is done."""
        p = self.progress
        if p is not None and p is not self._shown:
            self._shown = p
            best = min(p.beam)
            if p.step == 0:         # the quick plan: complete, shown while the beam searches
                self.status.setText(translate(
                    "Chopper", "A first plan: {0} pieces (objective {1:.3f}, lower is better) "
                               "after {2:.0f} s; searching for a better one…")
                    .format(best[1], best[0], p.elapsed_s))
            else:
                self.status.setText(translate(
                    "Chopper", "Step {0}: the best plan so far has {1} parts, {2} of them fit "
                               "(objective {3:.3f}, lower is better); {4} cuts evaluated, "
                               "{5:.0f} s")
                    .format(p.step, best[1], best[2], best[0], p.candidates, p.elapsed_s))
            self.bar.setRange(0, best[1])
            self.bar.setValue(best[2])
            self._show_preview(p.cuts)
        if self.running:
            return
        self.timer.stop()
        self.bar.hide()
        self.hurry.hide()
        if self.cancel.is_set():
            self._remove_preview()
            self.status.setText(translate("Chopper", "Cancelled: nothing was changed."))
            self.fields.setEnabled(True)
            return
        if self.error is not None:
            self._remove_preview()
            self.fields.setEnabled(True)
            logger.error("the search failed:\n%s", self.error_text.rstrip())
            self._show_error(self.error)
            return
        self.status.setText(translate("Chopper", "Found {0} pieces ({1}); placing connectors "
                                                 "and cutting the pieces…")
                            .format(len(self.job.plan.leaves), _terms(self.job.plan.objective)))
        QtGui.QApplication.processEvents()
        self._remove_preview()
        self._build()

    def _build(self):
        """Add the result as one undo step, through Gui.doCommand: a macro records it as a
        call of document.chop with these settings and the plan found (which it builds without
        searching again; without the plan it searches, to the same result)."""
        doc = f"App.getDocument({self.doc.Name!r})"
        # (the new Chop may take the name of the one it replaces)
        before = {o.Name for o in self.doc.Objects} - {getattr(self.previous, "Name", None)}
        self.doc.openTransaction("Chop")
        try:
            FreeCADGui.addModule("ChopperWorkbench.cad.document")
            if self.previous is not None:       # editing a chop: the new one replaces it
                FreeCADGui.doCommand("ChopperWorkbench.cad.document.remove_chop("
                                     f"{doc}.getObject({self.previous.Name!r}))")
            FreeCADGui.doCommand(
                f"ChopperWorkbench.cad.document.chop({doc}.getObject({self.source.Name!r}), "
                f"plan={self.job.plan.to_dict()!r}, **{self.chosen!r})")
            made = [o for o in self.doc.Objects if o.Name not in before
                    and isinstance(getattr(o, "Proxy", None), features.Chop)]
            if not made:
                raise document.ChopError("the chop added no Chop object")
            self.chop = made[0]
        except Exception as error:
            self.doc.abortTransaction()
            logger.exception("building the chop failed")
            self.fields.setEnabled(True)
            self._show_error(error)
            return
        self.doc.commitTransaction()
        self.undo_mark = self.doc.UndoCount
        seconds = self.job_seconds()
        for warning in document.separate_bodies_warnings(self.chop):
            logger.warning(warning)
        logger.info("search %.1f s%s; objective %s", self.job.stages["search"],
                    document.search_note(self.job.plan), _terms(self.job.plan.objective))
        self.status.setText(translate(
            "Chopper", "Chopped into {0} pieces with {1} connectors in {2}. OK keeps them, "
                       "Cancel removes them.")
            .format(len(document.pieces_of(self.chop)), len(document.connectors_of(self.chop)),
                    _duration(seconds)))
        self.result.setText(translate("Chopper", "Objective {0}")
                            .format(_terms(self.job.plan.objective)))
        self.result.show()

    def _discard(self):
        """Undo the step that made the chop, if it is still the last one (else say how)."""
        if self.doc.UndoCount == self.undo_mark and self.doc.UndoNames[:1] == ["Chop"]:
            self.doc.undo()
            self.doc.recompute()
        else:
            logger.warning("the document changed after the chop, so it was kept; remove it "
                           "with Edit > Undo or by deleting the Chop")
        self.chop = None

    def job_seconds(self):
        return time.perf_counter() - self.started if self.started else 0.0

    # ------------------------------------------------------------ the preview

    def _show_preview(self, cuts):
        """The cut planes of the search's best tree, drawn in the 3D view only: never in the
        document, so never in the undo stack."""
        if not cuts or self.geometry is None:
            return
        key = [tuple(c) for c in cuts]
        if self.preview is not None and self.preview.cuts == key:
            return
        self._remove_preview()
        try:
            self.preview = _Preview(self.doc, self.geometry, key)
        except Exception as error:       # a view without a scene graph: no preview, no harm
            logger.warning("no preview of the cuts: %s", error)
            self.preview = None

    def _remove_preview(self):
        if self.preview is not None:
            self.preview.remove()
            self.preview = None

    def _show_error(self, error):
        lines = str(error).strip().splitlines()
        text = lines[0] if lines else type(error).__name__
        self.status.setText(translate("Chopper", "Not chopped: {0}").format(text))
        logger.warning(text)

    def getStandardButtons(self):
        return flags_int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)


def _group(title, layout):
    """A titled group in ``layout`` and its form layout, whose long rows wrap (label above
    field) before they widen the panel."""
    box = QtGui.QGroupBox(title)
    grid = QtGui.QFormLayout(box)
    grid.setRowWrapPolicy(QtGui.QFormLayout.WrapLongRows)
    grid.setFieldGrowthPolicy(QtGui.QFormLayout.AllNonFixedFieldsGrow)
    layout.addWidget(box)
    return box, grid


def _faces(links, source):
    """The face names of a Chop's AvoidSeams/PreferSeams on ``source``."""
    return [name for obj, names in links if obj == source for name in names]


def _terms(objective):
    """'f = 1.23: part 1.00, util 0.02, …' of a plan's objective."""
    total = objective.get("total")
    terms = ", ".join(f"{k} {v:.3g}" for k, v in objective.items() if k != "total")
    return (f"f = {total:.3g}" if total is not None else "") + (f": {terms}" if terms else "")


def _duration(seconds):
    if seconds < 60:
        return translate("Chopper", "{0:.0f} s").format(max(seconds, 1))
    if seconds < 3600:
        return translate("Chopper", "{0:.0f} min").format(seconds / 60)
    return translate("Chopper", "{0:.1f} h").format(seconds / 3600)


def _model_size(source):
    """The source's core.estimate.ModelSize, or None (no estimate: OK still says what is
    wrong)."""
    try:
        if document.is_mesh_object(source):
            mesh = source.Mesh
            points = np.array([(p.x, p.y, p.z) for p in mesh.Points], float)
            return estimate.ModelSize(points, mesh.Volume, mesh.CountFacets)
        return shapes.model_size(source.Shape)
    except Exception as error:
        logger.debug("no estimate for '%s': %s", source.Label, error)
        return None


class _Preview:
    """Cut planes drawn in the 3D view of ``doc`` (a Coin node of the view's scene graph, not
    a document object): squares across the model, transparent red, as the CutPlanes look."""

    def __init__(self, doc, geometry, cuts):
        from pivy import coin
        from ..core.candidates import plane_axes
        self.cuts = cuts
        self.view = FreeCADGui.getDocument(doc.Name).ActiveView
        self.node = coin.SoSeparator()
        self.node.setName("ChopperPreview")
        material = coin.SoMaterial()
        material.diffuseColor.setValue(0.9, 0.2, 0.2)
        material.transparency.setValue(0.6)
        hints = coin.SoShapeHints()
        hints.vertexOrdering = coin.SoShapeHints.UNKNOWN_ORDERING    # both sides lit
        corners = []
        half = 0.6 * geometry.diagonal
        for normal, offset in cuts:
            n = np.asarray(normal, float)
            centre = geometry.centre - (geometry.centre @ n - offset) * n
            u, v = plane_axes(n)
            corners += [centre + half * (a * u + b * v) for a, b in
                        ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        coords = coin.SoCoordinate3()
        coords.point.setValues(0, len(corners), [list(map(float, c)) for c in corners])
        faces = coin.SoFaceSet()
        faces.numVertices.setValues(0, len(cuts), [4] * len(cuts))
        for child in (hints, material, coords, faces):
            self.node.addChild(child)
        self.graph = self.view.getSceneGraph()
        self.graph.addChild(self.node)

    @property
    def planes(self):
        return len(self.cuts)

    def remove(self):
        if self.graph.findChild(self.node) >= 0:
            self.graph.removeChild(self.node)
