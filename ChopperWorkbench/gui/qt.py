"""What differs between the Qt bindings FreeCAD ships: PySide2 on FreeCAD 0.20 and 1.0 (Qt 5),
PySide6 on 1.1 (Qt 6), both behind FreeCAD's ``from PySide import QtCore, QtGui``."""


def flags_int(flags):
    """The integer value of a Qt enum member or flag combination.

    PySide2's flags convert with ``int()``; PySide6's are Python ``enum.Flag`` members, which
    ``int()`` refuses (TypeError) and whose integer is ``.value``. FreeCAD's C++ side reads
    e.g. a task panel's ``getStandardButtons`` as an int.
    """
    return int(getattr(flags, "value", flags))


def run_modal(dialog):
    """dialog.exec(): PySide6 names it exec (its exec_ is deprecated), PySide2 exec_ (exec was a
    keyword in Python 2)."""
    run = getattr(dialog, "exec", None) or dialog.exec_
    return run()
