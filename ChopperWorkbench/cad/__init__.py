"""FreeCAD App side (never Qt): real OpenCASCADE cutting, the parametric features, import, export.

Outside FreeCAD (the command line, tests) call ``ChopperWorkbench.cad.freecad.ensure_freecad()``
before importing the submodules that need FreeCAD."""
