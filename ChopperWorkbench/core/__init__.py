"""The Chopper search, on numpy, scipy and trimesh only: never imports FreeCAD."""
