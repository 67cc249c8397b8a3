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


def test_the_search_inside_freecad_runs_in_one_process(tmp_path):
    """In FreeCAD's own Python (freecadcmd here; the GUI's console alike) sys.executable is
    FreeCAD: spawned workers would start FreeCAD and forked ones die where sys.stdin has no
    close(). The search asked for two workers runs in one process there, and finishes."""
    import shutil
    import sysconfig
    freecadcmd = shutil.which("freecadcmd") or shutil.which("FreeCADCmd")
    assert freecadcmd, "FreeCAD's command line (freecadcmd) is missing: make test installs it"
    script = tmp_path / "search.py"
    out = tmp_path / "out.txt"
    script.write_text(
        "import sys\n"
        f"sys.path[:0] = [{ROOT!r}, {sysconfig.get_paths()['purelib']!r}]\n"
        "import trimesh\n"
        "from ChopperWorkbench.core.part import prepare_mesh\n"
        "from ChopperWorkbench.core.search import SearchSettings, _plain_python, search\n"
        "m = trimesh.creation.box((300, 100, 60))\n"
        "plan = search(prepare_mesh(m.vertices, m.faces), SearchSettings(\n"
        "    printer=(200, 200, 200), beam_width=1, plane_spacing=20, normal_count=25,\n"
        "    workers=2, connectors_required=False))\n"
        f"open({str(out)!r}, 'w').write(f'{{_plain_python()}} {{len(plan.leaves)}}')\n")
    subprocess.run([freecadcmd, str(script)], cwd=tmp_path, timeout=300, capture_output=True)
    assert out.read_text() == "False 2"
