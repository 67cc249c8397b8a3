"""View providers (GUI only; Qt only for the question on deleting a Chop): the Chop holds its
planes, pieces and connectors in the tree, and takes them along when deleted; each piece gets its
own colour. Documents store these classes by module path: never rename them."""

import colorsys

from ..cad import views
from .qt import run_modal


# Evenly spread hues, so neighbouring pieces are told apart.
def piece_colour(index):
    return colorsys.hsv_to_rgb((index * 0.618034) % 1.0, 0.55, 0.95)


class ViewProvider:
    def __init__(self, vobj):
        vobj.Proxy = self

    def attach(self, vobj):
        self.Object = vobj.Object

    def canDelete(self, obj):
        """Std_Delete asks this of an object's dependents before deleting it: deleting the
        Chop removes its planes, pieces and connectors too (ViewProviderChop.onDelete), so
        they do not break. Anything else they depend on would."""
        return obj is not None and obj == getattr(self.Object, "Chop", None)

    def dumps(self):
        return None

    def loads(self, state):
        return None

    __getstate__ = dumps
    __setstate__ = loads


class ViewProviderChop(ViewProvider):
    def claimChildren(self):
        # The tree asks on every refresh: read the Chop's in-list only (features is loaded
        # already, it holds the Chop's proxy class; cad.document would load the search).
        from ..cad import features
        return [o for kind in (features.CutPlane, features.Piece, features.Connector)
                for o in features.members(self.Object, kind)]

    def onDelete(self, vobj, subelements):
        """Std_Delete of the Chop (inside its "Delete" transaction: one undo step): ask whether
        to keep the pieces as plain solids, then remove the planes, pieces and connectors; the
        Chop itself, and anything else selected, Std_Delete removes after this returns True."""
        choice = ask_delete(self.Object)
        if choice is None:
            return False
        import FreeCADGui
        from ..cad import document
        selected = [o for o in self.Object.InList if FreeCADGui.Selection.isSelected(o)]
        document.remove_chop(self.Object, keep_pieces=choice == KEEP,
                             leave=[self.Object] + selected)
        return True

    def doubleClicked(self, vobj):
        """Reopen the Chop task panel with this chop's settings, to change them and re-run."""
        from .commands import open_task_panel
        open_task_panel(self.Object.Source, self.Object)
        return True

    def getIcon(self):
        import os
        import ChopperWorkbench
        return os.path.join(os.path.dirname(os.path.dirname(ChopperWorkbench.__file__)),
                            "Resources", "icons", "Chopper_Chop.svg")


DELETE, KEEP = "delete", "keep"


def ask_delete(chop):
    """DELETE (the pieces go with the Chop), KEEP (they stay as plain solids) or None (Cancel)."""
    from PySide import QtGui
    import FreeCAD
    import FreeCADGui
    from ..cad import features
    translate = FreeCAD.Qt.translate
    counts = [len(features.members(chop, kind))
              for kind in (features.Piece, features.CutPlane, features.Connector)]
    box = QtGui.QMessageBox(FreeCADGui.getMainWindow())
    box.setIcon(QtGui.QMessageBox.Question)
    box.setWindowTitle(translate("Chopper", "Delete chop"))
    box.setText(translate("Chopper", "Delete '{0}' with its {1} pieces, {2} cut planes and {3} "
                          "connectors, and show its source again? Or keep the pieces (and dowel "
                          "pins) as plain solids?").format(chop.Label, *counts))
    delete = box.addButton(translate("Chopper", "Delete all"), QtGui.QMessageBox.AcceptRole)
    keep = box.addButton(translate("Chopper", "Keep the pieces as solids"),
                         QtGui.QMessageBox.AcceptRole)
    cancel = box.addButton(QtGui.QMessageBox.Cancel)
    box.setDefaultButton(delete)
    box.setEscapeButton(cancel)
    run_modal(box)
    clicked = box.clickedButton()
    return DELETE if clicked == delete else KEEP if clicked == keep else None


def attach(obj):
    """Give a new Chopper object its view provider and look."""
    from ..cad import features
    proxy = obj.Proxy
    # A Python feature's view is drawn only once its view provider has a proxy.
    if isinstance(proxy, features.Chop):
        ViewProviderChop(obj.ViewObject)
    else:
        ViewProvider(obj.ViewObject)
    if isinstance(proxy, features.CutPlane):
        obj.ViewObject.Transparency = 80
        obj.ViewObject.ShapeColor = (0.9, 0.2, 0.2)
        obj.ViewObject.Visibility = False
    elif isinstance(proxy, features.Piece):
        obj.ViewObject.ShapeColor = piece_colour(_serial(obj.Name))
    elif isinstance(proxy, features.Connector):
        # A peg is already part of its piece: its own shape is shown only when asked for.
        # (A dowel's pin is a piece to print: document.py shows it.)
        obj.ViewObject.ShapeColor = (0.35, 0.35, 0.4)
        obj.ViewObject.Visibility = False


def register():
    """Have the document layer (cad.views) give new and restored objects their view providers:
    called once when FreeCAD's GUI starts (InitGui.py)."""
    views.register(attach)


def _serial(name):
    """0 for 'Piece', 1 for 'Piece001', ...: the order FreeCAD named the pieces in."""
    digits = name[len(name.rstrip("0123456789")):]
    return int(digits) if digits else 0
