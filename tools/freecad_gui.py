"""Run a script in the real FreeCAD GUI under Xvfb, with a throw-away HOME.

Used by tests/test_gui.py and tools/render_images.py. The user's own configuration, Mod folder
and AdditionalPythonPackages are never read or written: HOME and every XDG folder point inside
the given work folder. The script should leave with os._exit (FreeCAD's own shutdown could stop
at a "save changes?" dialog).
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FREECAD_CANDIDATES = ("/usr/lib/freecad/bin/freecad-python3", "freecad")
SCRIPT_NAME = "freecad_gui_script.py"
LOG_NAME = "freecad.log"  # FreeCAD's --log-file, in the work folder
TAIL = 3000  # characters of output shown when something goes wrong


def find_binaries():
    """(xvfb-run, FreeCAD GUI binary) paths; either is None when not found."""
    freecad = next(filter(None, map(shutil.which, FREECAD_CANDIDATES)), None)
    return shutil.which("xvfb-run"), freecad


def user_data_dir(workdir):
    """FreeCAD's user data folder under the throw-away HOME of `workdir`."""
    return Path(workdir) / "home" / ".local" / "share" / "FreeCAD"


def dependency_packages(site, freecad_version):
    """(folder inside FreeCAD's user data, ``site``): where the install hint tells users to put
    the dependencies for FreeCAD ``freecad_version`` ((major, minor)) — AdditionalPythonPackages,
    in a pyXY subfolder (FreeCAD's Python, here this one's) from 0.21 on. For run(packages=)."""
    folder = "AdditionalPythonPackages"
    if tuple(freecad_version) >= (0, 21):
        folder += "/py%d%d" % sys.version_info[:2]
    return folder, site


def run(script_text, workdir, *, args=(), env=None, link_addon=False, packages=None,
        timeout=180):
    """Run `script_text` in FreeCAD's GUI; return (returncode, output, elapsed_s).

    workdir: an existing folder for HOME, the script and the log (workdir / LOG_NAME).
    args: FreeCAD options (-M, ...), given after the script file.
    env: extra environment variables for the script.
    link_addon: install the repo as <user data>/Mod/ChopperWorkbench, by link.
    packages: (path inside the user data dir, site-packages folder to link there).
    Raises FileNotFoundError when xvfb-run or FreeCAD is missing (see find_binaries), and
    TimeoutError, with .output and .timeout, after killing FreeCAD and its Xvfb.
    """
    xvfb, freecad = find_binaries()
    if not (xvfb and freecad):
        raise FileNotFoundError("needs xvfb-run and the FreeCAD GUI binary (found: xvfb-run=%s, "
                                "freecad=%s)" % (xvfb, freecad))
    workdir = Path(workdir)
    home = workdir / "home"
    data = home / ".local" / "share"
    user_data = user_data_dir(workdir)
    (user_data / "Mod").mkdir(parents=True)
    if link_addon:
        (user_data / "Mod" / "ChopperWorkbench").symlink_to(REPO, target_is_directory=True)
    if packages is not None:
        target, source = packages
        (user_data / target).parent.mkdir(parents=True, exist_ok=True)
        (user_data / target).symlink_to(source, target_is_directory=True)
    script = workdir / SCRIPT_NAME
    script.write_text(script_text)

    full_env = {k: v for k, v in os.environ.items()
                if k not in ("PYTHONPATH", "PYTHONHOME", "QT_QPA_PLATFORM", "DISPLAY")}
    full_env.update(
        HOME=str(home),
        # Pin every XDG folder inside HOME too, in case the runner sets them.
        XDG_DATA_HOME=str(data),
        XDG_CONFIG_HOME=str(home / ".config"),
        XDG_CACHE_HOME=str(home / ".cache"),
        # The Start page's web engine crashes when run as root without this.
        QTWEBENGINE_CHROMIUM_FLAGS="--no-sandbox",
    )
    full_env.update(env or {})
    # Debian's 0.20 GUI binary lets its embedded Python parse the command line
    # first: a FreeCAD option (-M, --log-file ...) placed before the script file
    # makes it die with "Unknown option: -M". After the file, Python treats them
    # as the script's arguments, and FreeCAD's own parser still reads them.
    # -n: the first display tried; the FreeCAD 1.0 lane's chroot has its own /tmp (and so its
    # own lock files) but shares the host's abstract X sockets, so it starts elsewhere.
    first_display = os.environ.get("CHOPPER_FIRST_DISPLAY", "99")
    cmd = [xvfb, "-n", first_display, "-a", "-s", "-screen 0 1280x1024x24", freecad, str(script),
           "--log-file", str(workdir / LOG_NAME), *args]
    start = time.monotonic()
    proc = subprocess.Popen(cmd, env=full_env, cwd=workdir, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        output, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # FreeCAD and its Xvfb
        output, _ = proc.communicate()
        error = TimeoutError("FreeCAD GUI did not finish in %d s:\n%s" % (timeout, output[-TAIL:]))
        error.output, error.timeout = output, timeout
        raise error from None
    return proc.returncode, output, time.monotonic() - start
