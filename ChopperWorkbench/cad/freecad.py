"""Find FreeCAD's Python modules when we run outside FreeCAD (command line, pytest).

Two things are needed: the folder holding the compiled module (FreeCAD.so; FreeCAD.pyd on
Windows) on sys.path, and the Python halves of the modules we use (Mod/Part: PartEnums,
BOPTools; Mod/Mesh, …). FreeCAD adds the latter itself only when it is started as FreeCAD, and
from 1.0 on `Part.makeCompound` imports PartEnums, crashing the process where Mod/Part is
missing. $FREECAD_LIB names the library folder of an install found nowhere else."""

import glob
import os
import shutil
import sys

# The Mod folders whose Python files our code (and the C++ modules it calls) import; the
# others of the install follow them on sys.path, so that a document's objects of any workbench
# (a PartDesign Body, a Sketcher sketch, a Draft array) load their module when it is opened.
_MODULES = ("Part", "Mesh", "MeshPart", "Import")


class FreeCADMissing(ImportError):
    pass


def _library_candidates():
    """Folders that may hold FreeCAD's compiled module, in the order they are tried: Debian and
    Ubuntu (0.20 and 1.x), other Linux layouts, a FreeCAD AppImage run or extracted ($APPDIR),
    conda, macOS' app bundle and Windows' installer."""
    found = [os.environ.get("FREECAD_LIB", "")]
    found += ["/usr/lib/freecad-python3/lib", "/usr/lib/freecad/lib", "/usr/local/lib/freecad/lib",
              "/usr/share/freecad/lib", "/opt/freecad/lib"]
    if os.environ.get("APPDIR"):
        found += [os.path.join(os.environ["APPDIR"], "usr", "lib")]
    for prefix in (os.environ.get("CONDA_PREFIX"), sys.prefix):
        if prefix:
            found += [os.path.join(prefix, "lib"), os.path.join(prefix, "Library", "bin")]
    for apps in ("/Applications", os.path.expanduser("~/Applications")):
        found += sorted(glob.glob(os.path.join(apps, "FreeCAD*.app", "Contents", "Resources",
                                               "lib")), reverse=True)
    for key in ("ProgramFiles", "ProgramW6432", "LOCALAPPDATA"):
        if os.environ.get(key):
            base = os.environ[key]
            found += sorted(glob.glob(os.path.join(base, "FreeCAD*", "bin")) +
                            glob.glob(os.path.join(base, "Programs", "FreeCAD*", "bin")),
                            reverse=True)     # the newest version first
    return [folder for folder in found if folder]


def _holds_freecad(folder):
    return any(os.path.isfile(os.path.join(folder, name))
               for name in ("FreeCAD.so", "FreeCAD.pyd"))


def _mod_folders(FreeCAD):
    """Where this install keeps its Mod folder: beside its home or resource folder (AppImage,
    conda, macOS, Windows), or in the distribution's share folder (Debian and Ubuntu put the
    library in /usr/lib/freecad-python3/lib and Mod in /usr/share/freecad)."""
    homes = [FreeCAD.getHomePath()]
    if hasattr(FreeCAD, "getResourceDir"):
        homes.append(FreeCAD.getResourceDir())
    library = os.path.dirname(os.path.abspath(FreeCAD.__file__))
    homes += [os.path.dirname(library), os.path.join(library, "..", "..", "..", "share", "freecad"),
              os.path.join(library, "..", "share", "freecad"), "/usr/share/freecad"]
    folders = []
    for home in homes:
        mod = os.path.realpath(os.path.join(home, "Mod"))
        if os.path.isdir(mod) and mod not in folders:
            folders.append(mod)
    return folders


def _add_modules(FreeCAD):
    """Put the install's Mod folders on sys.path, those of _MODULES first, then Mod itself (the
    parent of the packages among them: PartDesign's types load by `import PartDesign`). At the
    end of sys.path: nothing of ours is shadowed, nor FreeCAD's compiled modules."""
    present = {os.path.realpath(p) for p in sys.path if p}
    for mod in _mod_folders(FreeCAD):
        others = sorted(set(os.listdir(mod)) - set(_MODULES))
        for folder in [os.path.join(mod, name) for name in _MODULES + tuple(others)] + [mod]:
            if os.path.isdir(folder) and folder not in present:
                sys.path.append(folder)
                present.add(folder)
        if os.path.isdir(os.path.join(mod, "Part")):
            return      # one install's Mod is enough; others may be of another version


def ensure_freecad():
    """Import FreeCAD (and Part), adding its library and Mod folders to sys.path if needed.
    Returns the FreeCAD module."""
    try:
        import FreeCAD  # noqa: F401  (already importable: only the Mod folders are added)
    except ImportError:
        for folder in _library_candidates():
            if _holds_freecad(folder):
                sys.path.append(folder)
                if hasattr(os, "add_dll_directory"):    # Windows: the DLLs beside FreeCAD.pyd
                    os.add_dll_directory(folder)
                break
    try:
        import FreeCAD
        if hasattr(FreeCAD, "__file__"):    # not in FreeCAD's own interpreter (GUI, freecadcmd),
            _add_modules(FreeCAD)           # which has put its modules on the path itself
        import Part  # noqa: F401  (loads OCC; fails early if the install is broken)
    except ImportError as error:
        raise FreeCADMissing(
            "FreeCAD's Python modules were not found; install FreeCAD (Debian/Ubuntu: "
            "apt-get install freecad-python3) or set FREECAD_LIB to the folder holding "
            f"FreeCAD.so, or FreeCAD.pyd on Windows ({error})") from None
    return FreeCAD


def command_line_binary(FreeCAD):
    """FreeCAD's own interpreter (freecadcmd, FreeCADCmd) of the install ``FreeCAD`` was imported
    from, else one on PATH, else None. It runs code that needs FreeCAD's whole environment."""
    library = os.path.dirname(os.path.abspath(FreeCAD.__file__))
    beside = [os.path.join(folder, name)
              for folder in (library, os.path.join(library, "..", "bin"),
                             os.path.join(library, "..", "MacOS"), "/usr/lib/freecad/bin")
              for name in ("freecadcmd", "FreeCADCmd", "FreeCADCmd.exe", "freecadcmd-python3")]
    for path in beside:
        if os.path.isfile(path) and os.access(path, os.X_OK):
            return os.path.realpath(path)
    for name in ("freecadcmd", "FreeCADCmd"):
        if shutil.which(name):
            return shutil.which(name)
    return None
