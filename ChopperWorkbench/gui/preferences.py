"""Chopper's user preferences: default printer (a preset or a custom size), connector and search
settings, and the user's own printer presets, kept in FreeCAD's parameters
(User parameter:BaseApp/Preferences/Mod/Chopper), with a page for Edit → Preferences.

Qt is imported only by the page, so that defaults() works wherever FreeCAD does."""

import json
import os

import FreeCAD

translate = FreeCAD.Qt.translate
QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP

PARAM_PATH = "User parameter:BaseApp/Preferences/Mod/Chopper"
# The preferences dialog looks for its group's icon as preferences-<group>.svg on the icon path.
ICON_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), "Resources", "icons")
CUSTOM = "Custom"

# Build volumes (mm), as the makers state them.
PRINTER_PRESETS = [
    ("Prusa MK4", (250.0, 210.0, 220.0)),
    ("Prusa MINI", (180.0, 180.0, 180.0)),
    ("Bambu Lab X1/P1", (256.0, 256.0, 256.0)),
    ("Bambu Lab A1 mini", (180.0, 180.0, 180.0)),
    ("Creality Ender-3", (220.0, 220.0, 250.0)),
    ("Voron 2.4", (350.0, 350.0, 340.0)),
    ("Formlabs Form 3", (145.0, 145.0, 185.0)),
]

# key: (parameter, kind, default); the defaults are the command line's.
FIELDS = {
    "clearance": ("Clearance", float, 0.2),
    "connector_radius": ("ConnectorRadius", float, 5.0),
    "min_connector_radius": ("MinConnectorRadius", float, 2.0),
    "beam_width": ("BeamWidth", int, 4),
    "plane_spacing": ("PlaneSpacing", float, 5.0),
}
DEFAULT_PRINTER = (200.0, 200.0, 200.0)      # what Chop used before there were preferences


def params():
    return FreeCAD.ParamGet(PARAM_PATH)


def user_presets():
    """[(name, (x, y, z) mm)] the user saved; a damaged parameter counts as none."""
    try:
        entries = json.loads(params().GetString("UserPresets", "[]") or "[]")
        return [(str(e["name"]), tuple(float(v) for v in e["size"][:3])) for e in entries]
    except (ValueError, TypeError, KeyError, IndexError):
        return []


def _store_user_presets(presets):
    params().SetString("UserPresets", json.dumps(
        [{"name": name, "size": list(size)} for name, size in presets]))


def save_user_preset(name, size):
    """Add (or replace) a user preset; built-in names stay as they are."""
    name = str(name).strip()
    size = _size(size)
    if not name or name == CUSTOM or name in dict(PRINTER_PRESETS):
        raise ValueError(f"'{name}' is not a free preset name")
    _store_user_presets([p for p in user_presets() if p[0] != name] + [(name, size)])


def all_presets():
    """Built-in presets, then the user's (a user preset cannot shadow a built-in one)."""
    builtin = dict(PRINTER_PRESETS)
    return list(PRINTER_PRESETS) + [p for p in user_presets() if p[0] not in builtin]


def _size(size):
    size = tuple(float(v) for v in size)
    if len(size) != 3 or not all(v > 0 for v in size):
        raise ValueError(f"a printer size is three positive lengths, not {size}")
    return size


def defaults():
    """The settings a new chop starts from: {printer: (x, y, z), printer_name, clearance,
    connector_radius, min_connector_radius, beam_width, plane_spacing}."""
    p = params()
    name = p.GetString("PrinterName", CUSTOM)
    presets = dict(all_presets())
    if name in presets:
        printer = presets[name]
    else:
        name = CUSTOM
        printer = tuple(p.GetFloat(f"Printer{axis}", value)
                        for axis, value in zip("XYZ", DEFAULT_PRINTER))
    values = {"printer": printer, "printer_name": name}
    for key, (param, kind, default) in FIELDS.items():
        values[key] = (p.GetInt(param, default) if kind is int else p.GetFloat(param, default))
    return values


def set_defaults(**values):
    """Store some of the settings defaults() returns. A preset name also stores its size; a size
    given without a name makes the printer custom."""
    unknown = set(values) - set(FIELDS) - {"printer", "printer_name"}
    if unknown:
        raise TypeError(f"unknown Chopper preferences: {', '.join(sorted(unknown))}")
    p = params()
    name = values.get("printer_name", CUSTOM if "printer" in values else None)
    if name is not None:
        presets = dict(all_presets())
        if name != CUSTOM and name not in presets:
            raise ValueError(f"no printer preset '{name}'")
        size = _size(values.get("printer") or presets.get(name) or defaults()["printer"])
        p.SetString("PrinterName", name)
        for axis, value in zip("XYZ", size):
            p.SetFloat(f"Printer{axis}", value)
    for key, (param, kind, _) in FIELDS.items():
        if key in values:
            value = kind(values[key])
            if not (value >= 0 if key == "clearance" else value > 0):
                raise ValueError(f"{key} cannot be {value}")
            (p.SetInt if kind is int else p.SetFloat)(param, value)


class PreferencesPage:
    """Edit → Preferences → Chopper (FreeCADGui.addPreferencePage takes this class)."""

    def __init__(self, parent=None):
        from PySide import QtGui
        self._filling = False          # True while the code, not the user, sets the fields
        self.form = QtGui.QWidget(parent)
        self.form.setObjectName("ChopperPreferences")
        self.form.setWindowTitle(translate("Chopper", "Chopper"))   # the page's name
        layout = QtGui.QVBoxLayout(self.form)

        printer = QtGui.QGroupBox(translate("Chopper", "Default printer"))
        form = QtGui.QFormLayout(printer)
        self.preset = QtGui.QComboBox()
        self.preset.currentIndexChanged.connect(self._preset_chosen)
        form.addRow(translate("Chopper", "Printer"), self.preset)
        self.size = []
        for axis in "XYZ":
            box = self._length(1.0, 5000.0, 1, 10.0)
            box.valueChanged.connect(self._size_edited)
            self.size.append(box)
            form.addRow(translate("Chopper", "Build volume {0}").format(axis), box)
        save = QtGui.QPushButton(translate("Chopper", "Save as preset…"))
        save.clicked.connect(self._save_preset)
        form.addRow("", save)
        layout.addWidget(printer)

        joints = QtGui.QGroupBox(translate("Chopper", "Connectors"))
        form = QtGui.QFormLayout(joints)
        self.clearance = self._length(0.0, 5.0, 2, 0.05)
        self.connector_radius = self._length(0.5, 100.0, 2, 0.5)
        self.min_connector_radius = self._length(0.5, 100.0, 2, 0.5)
        form.addRow(translate("Chopper", "Clearance (per side)"), self.clearance)
        form.addRow(translate("Chopper", "Connector circumradius"), self.connector_radius)
        form.addRow(translate("Chopper", "Minimum circumradius"), self.min_connector_radius)
        layout.addWidget(joints)

        search = QtGui.QGroupBox(translate("Chopper", "Search"))
        form = QtGui.QFormLayout(search)
        self.beam_width = QtGui.QSpinBox()
        self.beam_width.setRange(1, 64)
        self.plane_spacing = self._length(0.5, 100.0, 2, 0.5)
        form.addRow(translate("Chopper", "Beam width"), self.beam_width)
        form.addRow(translate("Chopper", "Plane spacing"), self.plane_spacing)
        layout.addWidget(search)
        layout.addStretch(1)

    @staticmethod
    def _length(low, high, decimals, step):
        from PySide import QtGui
        box = QtGui.QDoubleSpinBox()
        box.setRange(low, high)
        box.setDecimals(decimals)
        box.setSingleStep(step)
        box.setSuffix(" mm")
        return box

    def _fill_presets(self, current):
        self._filling = True
        self.preset.clear()
        for name, size in all_presets():
            self.preset.addItem("%s (%g × %g × %g)" % ((name,) + tuple(size)), name)
        self.preset.addItem(translate("Chopper", "Custom"), CUSTOM)
        self.preset.setCurrentIndex(max(0, self.preset.findData(current)))
        self._filling = False

    def _preset_chosen(self, index):
        """A preset puts its size in the X/Y/Z fields."""
        size = dict(all_presets()).get(self.preset.itemData(index))
        if size is not None and not self._filling:
            self._filling = True
            for box, value in zip(self.size, size):
                box.setValue(value)
            self._filling = False

    def _size_edited(self, _):
        """A size typed by hand is a custom printer, unless it is the chosen preset's."""
        if self._filling:
            return
        size = dict(all_presets()).get(self.preset.itemData(self.preset.currentIndex()))
        if size is None or tuple(b.value() for b in self.size) != tuple(size):
            self._filling = True
            self.preset.setCurrentIndex(self.preset.findData(CUSTOM))
            self._filling = False

    def _save_preset(self):
        from PySide import QtGui
        name, ok = QtGui.QInputDialog.getText(self.form, translate("Chopper", "Save preset"),
                                              translate("Chopper", "Name of this printer"))
        if not ok or not name.strip():
            return
        try:
            save_user_preset(name, [b.value() for b in self.size])
        except ValueError as error:
            QtGui.QMessageBox.warning(self.form, translate("Chopper", "Save preset"), str(error))
            return
        self._fill_presets(name.strip())

    def loadSettings(self):
        values = defaults()
        self._fill_presets(values["printer_name"])
        self._filling = True
        for box, value in zip(self.size, values["printer"]):
            box.setValue(value)
        self._filling = False
        for key in FIELDS:
            getattr(self, key).setValue(values[key])

    def saveSettings(self):
        set_defaults(printer=tuple(b.value() for b in self.size),
                     printer_name=self.preset.itemData(self.preset.currentIndex()) or CUSTOM,
                     **{key: getattr(self, key).value() for key in FIELDS})


_registered = False


def register():
    """Add the page to Edit → Preferences, once per session."""
    global _registered
    if not _registered:
        import FreeCADGui
        FreeCADGui.addIconPath(ICON_DIR)          # preferences-chopper.svg
        FreeCADGui.addPreferencePage(PreferencesPage, QT_TRANSLATE_NOOP("QObject", "Chopper"))
        _registered = True
