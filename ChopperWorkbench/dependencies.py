"""The Python packages the workbench needs, read from pyproject.toml, the one place they are
declared (package.xml repeats them for FreeCAD's Addon Manager; a test keeps the two equal).

Inside FreeCAD the workbench is a clone of the repository, so pyproject.toml sits beside the
package. A requirement with an environment marker (embreex, fast ray casting on x86_64) is
optional: the workbench works without it, and the install hint names it where it applies."""

import os
import platform
import re
import sys

PYPROJECT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         "pyproject.toml")


class Requirement:
    def __init__(self, line, why=""):
        spec, _, marker = line.partition(";")
        self.name = re.match(r"[A-Za-z0-9._-]+", spec.strip()).group(0)
        self.marker = marker.strip()
        self.optional = bool(self.marker)
        self.why = why              # its comment in pyproject.toml: what it is for

    @property
    def module(self):
        """The name it is imported by (mapbox-earcut → mapbox_earcut)."""
        return self.name.replace("-", "_")

    def applies_here(self):
        """False where its marker excludes this machine (only platform_machine is used)."""
        machine = re.search(r"platform_machine\s*==\s*['\"]([^'\"]+)['\"]", self.marker)
        here = platform.machine().lower()
        return not machine or {"amd64": "x86_64"}.get(here, here) == machine.group(1).lower()

    def __repr__(self):
        return f"Requirement({self.name!r}, optional={self.optional})"


def requirements(path=PYPROJECT):
    """[Requirement] of [project] dependencies, in file order. A small reader of our own file
    (FreeCAD 0.20 on Python < 3.11 has no tomllib)."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    block = re.search(r"^dependencies\s*=\s*\[(.*?)^\]", text, re.S | re.M)
    if not block:
        raise ValueError(f"no dependencies list in {path}")
    lines = re.findall(r"^\s*\"([^\"]+)\",?[ \t]*(?:#[ \t]*(.*))?$", block.group(1), re.M)
    return [Requirement(line, why.strip()) for line, why in lines]


# Resolved against the running Python's own numpy and scipy: `pip install --target` alone
# ignores what is installed, so it would put numpy 2 (and a shapely needing numpy ≥ 1.26) beside
# a distribution's scipy built for numpy 1. This file runs as a script with FreeCAD's Python
# (the GUI's install hint names both), without FreeCAD and without the package on sys.path.
PINNED = ("numpy", "scipy")


def install(target, names, python=sys.executable):
    """pip-install ``names`` into ``target`` (FreeCAD's AdditionalPythonPackages) for
    ``python``: pip resolves them with this Python's numpy and scipy pinned (a dry run, whose
    report lists only what is missing), then installs exactly that list with --no-deps.
    Returns pip's exit status; raises RuntimeError with pip's own message when it fails."""
    import json
    import subprocess
    import tempfile
    from importlib import metadata
    pins = []
    for name in PINNED:
        try:
            pins.append(f"{name}=={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            pass                                    # resolved and installed like the others
    pip = [python, "-m", "pip", "install", "--disable-pip-version-check", "--progress-bar", "off"]
    with tempfile.TemporaryDirectory() as scratch:
        report = os.path.join(scratch, "report.json")
        run = subprocess.run(pip + ["--dry-run", "--quiet", "--report", report, *pins, *names],
                             capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError("pip could not resolve %s against %s: %s"
                               % (" ".join(names), " ".join(pins) or "nothing",
                                  (run.stderr or run.stdout).strip()[-2000:]))
        with open(report, encoding="utf-8") as f:
            chosen = [f"{item['metadata']['name']}=={item['metadata']['version']}"
                      for item in json.load(f)["install"]]
    if not chosen:
        print("Chopper: nothing to install, this Python has " + " ".join(names))
        return 0
    print("Chopper: installing " + " ".join(chosen) + " into " + target)
    return subprocess.run(pip + ["--no-deps", "--upgrade", "--target", target, *chosen]).returncode


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit("usage: python dependencies.py TARGET_FOLDER PACKAGE...")
    try:
        sys.exit(install(sys.argv[1], sys.argv[2:]))
    except RuntimeError as error:
        sys.exit(f"Chopper: {error}")
