"""The Python packages the workbench needs, read from pyproject.toml, the one place they are
declared (package.xml repeats them for FreeCAD's Addon Manager; a test keeps the two equal).

Inside FreeCAD the workbench is a clone of the repository, so pyproject.toml sits beside the
package. A requirement with an environment marker (embreex, fast ray casting on x86_64) is
optional: the workbench works without it, and the install hint names it where it applies."""

import os
import platform
import re

PYPROJECT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         "pyproject.toml")


class Requirement:
    def __init__(self, line):
        spec, _, marker = line.partition(";")
        self.name = re.match(r"[A-Za-z0-9._-]+", spec.strip()).group(0)
        self.marker = marker.strip()
        self.optional = bool(self.marker)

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
    lines = re.findall(r"^\s*\"([^\"]+)\"", block.group(1), re.M)
    return [Requirement(line) for line in lines]
