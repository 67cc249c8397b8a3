# ChopperWorkbench: FreeCAD runs this file at start-up, with or without the GUI.
# Nothing happens here on purpose, so that starting FreeCAD stays fast: the
# package is imported on demand (ChopperWorkbench.cad, ChopperWorkbench.cli)
# and the workbench is registered in InitGui.py.
