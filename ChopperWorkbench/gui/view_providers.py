"""View providers (GUI only, no Qt): the Chop holds its planes, pieces and connectors in the
tree; each piece gets its own colour. Documents store these classes by module path: never rename them."""

import colorsys

# Evenly spread hues, so neighbouring pieces are told apart.
def piece_colour(index):
    return colorsys.hsv_to_rgb((index * 0.618034) % 1.0, 0.55, 0.95)


class ViewProvider:
    def __init__(self, vobj):
        vobj.Proxy = self

    def attach(self, vobj):
        self.Object = vobj.Object

    def dumps(self):
        return None

    def loads(self, state):
        return None

    __getstate__ = dumps
    __setstate__ = loads


class ViewProviderChop(ViewProvider):
    def claimChildren(self):
        from ..cad import document
        return (document.planes_of(self.Object) + document.pieces_of(self.Object)
                + document.connectors_of(self.Object))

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


def _serial(name):
    """0 for 'Piece', 1 for 'Piece001', ...: the order FreeCAD named the pieces in."""
    digits = name[len(name.rstrip("0123456789")):]
    return int(digits) if digits else 0
