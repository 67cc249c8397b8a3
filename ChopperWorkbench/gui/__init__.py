"""FreeCAD GUI side of ChopperWorkbench: commands, panels, view providers.

Only this package imports Qt; ``cad`` and ``core`` must work without a screen.
"""
