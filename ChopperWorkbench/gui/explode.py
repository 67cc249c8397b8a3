"""Chopper_Explode: pull the pieces of a chop apart along their cut normals, in the 3D view only.

Each piece (and connector) gets a Coin SoTranslation at the top of its view provider's RootNode;
the document is never touched (no Placement edit, nothing to undo, nothing to recompute). Which
chops are exploded is kept here, per session, not in the document."""

import os

import FreeCAD

from .selection import selected_chop

translate = FreeCAD.Qt.translate
QT_TRANSLATE_NOOP = FreeCAD.Qt.QT_TRANSLATE_NOOP

NODE_NAME = "ChopperExplode"     # the Coin node's name, to find it again
ICON = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                    "Resources", "icons", "Chopper_Explode.svg")

_exploded = {}                   # (document name, chop name) -> factor


def _key(chop):
    return (chop.Document.Name, chop.Name)


def is_exploded(chop):
    """The chop is drawn exploded (recorded here, and its pieces still carry the node: a
    document closed and opened again under the same name is not)."""
    from ..cad import document
    return _key(chop) in _exploded and any(
        p.ViewObject is not None and _node(p.ViewObject) is not None
        for p in document.pieces_of(chop))


def _node(vobj):
    """Our SoTranslation at the top of a view provider's RootNode, or None."""
    root = vobj.RootNode
    if root.getNumChildren() and root.getChild(0).getName().getString() == NODE_NAME:
        return root.getChild(0)
    return None


def view_offset(obj):
    """(x, y, z) mm the object is drawn away from where it is; (0, 0, 0) when not exploded."""
    node = _node(obj.ViewObject) if obj.ViewObject is not None else None
    return tuple(node.translation.getValue()) if node is not None else (0.0, 0.0, 0.0)


def set_exploded(chop, exploded, factor=1.0):
    """Draw the chop's pieces and connectors pulled apart (or back together); view only."""
    from pivy import coin
    from ..cad import document, printing
    doc = chop.Document
    moved = printing.explode_offsets(chop, factor) if exploded else {}
    for obj in document.pieces_of(chop) + document.connectors_of(chop):
        vobj = obj.ViewObject
        if vobj is None:
            continue
        node = _node(vobj)
        if obj.Name in moved:
            if node is None:
                node = coin.SoTranslation()
                node.setName(NODE_NAME)
                vobj.RootNode.insertChild(node, 0)
            node.translation.setValue(*moved[obj.Name])
        elif node is not None:
            vobj.RootNode.removeChild(node)
    if exploded:
        _exploded[_key(chop)] = factor
    else:
        _exploded.pop(_key(chop), None)
    if FreeCAD.GuiUp:
        import FreeCADGui
        gui_doc = FreeCADGui.getDocument(doc.Name)
        if gui_doc is not None and gui_doc.ActiveView is not None:
            gui_doc.ActiveView.redraw()


class ExplodeCommand:
    """Toggle the exploded view of the selected chop."""

    def GetResources(self):
        return {
            "Pixmap": ICON,
            "MenuText": QT_TRANSLATE_NOOP("Chopper_Explode", "Explode"),
            "ToolTip": QT_TRANSLATE_NOOP(
                "Chopper_Explode",
                "Show the pieces of the selected chop pulled apart along their cuts, or put "
                "them back (the view only: the document does not change)"),
        }

    def IsActive(self):
        chop = selected_chop()
        return chop is not None and chop.ViewObject is not None

    def Activated(self):
        import FreeCADGui
        chop = selected_chop()
        if chop is None:
            return
        # Echoed to the Python console (and macros); no transaction: nothing to undo.
        FreeCADGui.addModule("ChopperWorkbench.gui.explode")
        FreeCADGui.doCommand(
            "ChopperWorkbench.gui.explode.set_exploded(App.getDocument(%r).getObject(%r), %r)"
            % (chop.Document.Name, chop.Name, not is_exploded(chop)))
