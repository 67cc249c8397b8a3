"""How the document layer gives its objects their look in the GUI without importing the GUI:
cad/ works without a screen and imports nothing of gui/ (the package's imports form no cycle).
The GUI registers its view-provider function here when FreeCAD's GUI starts (InitGui.py)."""

_attach = None       # gui.view_providers.attach, once registered


def register(attach):
    """Have ``attach(obj)`` give each new or restored Chopper object its view provider."""
    global _attach
    _attach = attach


def attach(obj):
    """Give ``obj`` its view provider and look, if the GUI registered how (headless: nothing)."""
    if _attach is not None:
        _attach(obj)
