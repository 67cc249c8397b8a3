"""What the commands act on: the selected object to chop, or the Chop of a selected object.
IsActive calls these on every GUI update, so they stay cheap, quiet and free of heavy imports."""

def chop_source(selection):
    """The one selected object Chop can work on, or None.

    A shape (solid, part, body ...) or a mesh feature, alone in the selection.
    IsActive calls this on every GUI update, so it stays cheap and quiet.
    """
    if len(selection) != 1:
        return None
    obj = selection[0]
    try:
        if obj.isDerivedFrom("Mesh::Feature"):
            return obj
        shape = getattr(obj, "Shape", None)
        if shape is not None and not shape.isNull():
            return obj
    except Exception:  # a broken link or a half-deleted object: not choppable
        pass
    return None


def chop_of(obj):
    """The Chop an object is or belongs to (a Chop, its piece, plane or connector), else None."""
    for candidate in (obj, getattr(obj, "Chop", None)):
        proxy = getattr(candidate, "Proxy", None)
        if getattr(proxy, "TYPE", None) == "Chopper::Chop":
            return candidate
    return None


def selected_chop():
    """The Chop of the one selected object, else None."""
    import FreeCADGui
    selection = FreeCADGui.Selection.getSelection()
    return chop_of(selection[0]) if len(selection) == 1 else None
