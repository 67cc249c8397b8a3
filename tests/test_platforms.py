"""Where FreeCAD users are: FreeCAD imported from plain Python finds the Python halves of its
modules (Mod/Part), and nothing POSIX-only stands in the way at import time (Windows has no
`resource` module and no os.statvfs)."""

import subprocess
import sys

from conftest import ROOT


def python(code):
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_a_compound_of_two_solids_from_plain_python():
    # FreeCAD 1.0's makeCompound imports PartEnums from Mod/Part: without it on sys.path the
    # process died (segfault), and with it the CLI on any STEP file with two solids
    out = python("from ChopperWorkbench.cad.freecad import ensure_freecad\n"
                 "App = ensure_freecad()\n"
                 "import Part, PartEnums, BOPTools\n"
                 "c = Part.makeCompound([Part.makeBox(1, 1, 1),\n"
                 "                       Part.makeBox(1, 1, 1, App.Vector(5, 0, 0))])\n"
                 "print(len(c.Solids), round(c.Volume, 9))")
    assert out.split() == ["2", "2.0"]


def test_cli_and_export_work_without_resource(tmp_path):
    out = python("import sys\n"
                 "sys.modules['resource'] = None       # import resource raises ImportError\n"
                 "from ChopperWorkbench.cad.freecad import ensure_freecad\n"
                 "ensure_freecad()\n"
                 "import ChopperWorkbench.cli\n"
                 "from ChopperWorkbench.cad import export\n"
                 "import errno\n"
                 f"folder = {str(tmp_path)!r}\n"
                 "full = OSError(errno.ENOSPC, 'No space left on device')\n"
                 "print(export._file_size_limit())\n"
                 "print(export._write_problem(full, folder, folder))")
    limit, problem = out.strip().splitlines()
    assert limit == "None"
    assert problem.startswith("no space left on the device of") and "free" in problem


def test_free_space_is_asked_of_shutil_not_statvfs():
    # os.statvfs is POSIX only; shutil.disk_usage has a means on every platform
    import pathlib
    sources = pathlib.Path(ROOT, "ChopperWorkbench").rglob("*.py")
    assert not [str(p) for p in sources if "statvfs" in p.read_text(encoding="utf-8")]
