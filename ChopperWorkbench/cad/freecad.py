"""Find FreeCAD's Python modules when we run outside FreeCAD (command line, pytest)."""

import os
import sys

# Where distributions put FreeCAD.so: Debian/Ubuntu's freecad-python3, then other common layouts.
_CANDIDATE_LIBS = ("/usr/lib/freecad-python3/lib", "/usr/lib/freecad/lib", "/usr/local/lib/freecad/lib",
                   "/usr/share/freecad/lib", "/opt/freecad/lib")


class FreeCADMissing(ImportError):
    pass


def ensure_freecad():
    """Import FreeCAD (and Part), adding its library folder to sys.path if needed.
    $FREECAD_LIB names the folder explicitly. Returns the FreeCAD module."""
    try:
        import FreeCAD
        return FreeCAD
    except ImportError:
        pass
    candidates = [os.environ["FREECAD_LIB"]] if os.environ.get("FREECAD_LIB") else []
    for folder in candidates + list(_CANDIDATE_LIBS):
        if os.path.isfile(os.path.join(folder, "FreeCAD.so")):
            sys.path.append(folder)
            break
    try:
        import FreeCAD
        import Part  # noqa: F401  (loads OCC; fails early if the install is broken)
    except ImportError as error:
        raise FreeCADMissing(
            "FreeCAD's Python modules were not found; install FreeCAD (Debian/Ubuntu: "
            "apt-get install freecad-python3) or set FREECAD_LIB to the folder holding "
            f"FreeCAD.so ({error})") from None
    return FreeCAD
