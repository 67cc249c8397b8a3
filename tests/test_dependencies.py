"""One dependency list: pyproject.toml's, which package.xml (FreeCAD's Addon Manager) and the
GUI's missing-package check follow."""

import os
import re
import xml.etree.ElementTree as ET

from conftest import ROOT
from ChopperWorkbench.dependencies import Requirement, requirements


def test_package_xml_names_the_dependencies_of_pyproject():
    ns = {"p": "https://wiki.freecad.org/Package_Metadata"}
    root = ET.parse(os.path.join(ROOT, "package.xml")).getroot()
    listed = [(d.text.strip(), d.get("optional") == "true")
              for d in root.findall("p:depend", ns) if d.get("type") == "python"]
    declared = [(r.name, r.optional) for r in requirements()]
    assert listed == declared
    assert ("edt", False) in declared and ("embreex", True) in declared
    # the Python FreeCAD must have: pyproject's requires-python
    with open(os.path.join(ROOT, "pyproject.toml"), encoding="utf-8") as f:
        requires = re.search(r'^requires-python\s*=\s*">=([0-9.]+)"', f.read(), re.M).group(1)
    assert root.find("p:pythonmin", ns).text.strip() == requires


def test_every_requirement_says_what_it_is_for():
    # the install dialog shows each one's comment in pyproject.toml
    for requirement in requirements():
        assert len(requirement.why) > 10, requirement


def test_every_required_package_imports_by_its_module_name():
    # the name the GUI's check imports must be the module the package installs
    import importlib
    for requirement in requirements():
        if requirement.applies_here():
            importlib.import_module(requirement.module)


def test_requirement_lines():
    r = Requirement("embreex>=4.4; platform_machine == 'x86_64'")
    assert (r.name, r.optional, r.module) == ("embreex", True, "embreex")
    r = Requirement("mapbox-earcut>=1.0")
    assert (r.name, r.optional, r.module) == ("mapbox-earcut", False, "mapbox_earcut")
