<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>ChopperWorkbench</name>
  <description>Split a model too big for your 3D printer into printable parts with planar cuts and connectors, after Chopper (Luo et al. 2012)</description>
  <version>0.1.0</version>
  <date>2026-12-12</date>
  <maintainer email="chopper@example.org">ChopperWorkbench developers</maintainer>
  <license file="LICENSE">LGPL-2.1-or-later</license>
  <url type="repository" branch="main">https://github.com/chopperworkbench/ChopperWorkbench</url>
  <icon>Resources/icons/ChopperWorkbench.svg</icon>
  <pythonmin>3.8</pythonmin>

  <content>
    <workbench>
      <name>ChopperWorkbench</name>
      <classname>ChopperWorkbench</classname>
      <subdirectory>./</subdirectory>
      <icon>Resources/icons/ChopperWorkbench.svg</icon>
      <freecadmin>0.20.0</freecadmin>
    </workbench>
  </content>

  <depend type="internal">Part</depend>
  <depend type="internal">Mesh</depend>
  <depend type="internal">MeshPart</depend>
  <!-- The same list as pyproject.toml's dependencies, in its order (tests/test_dependencies.py
       compares them; optional = a requirement with an environment marker there). The Addon
       Manager pip-installs only allow-listed names (not manifold3d or rtree), so the
       workbench itself says what is missing and Chop offers to install it (gui/install.py). -->
  <depend type="python">numpy</depend>
  <depend type="python">scipy</depend>
  <depend type="python">trimesh</depend>
  <depend type="python">shapely</depend>
  <depend type="python">mapbox-earcut</depend>
  <depend type="python">networkx</depend>
  <depend type="python">rtree</depend>
  <depend type="python">manifold3d</depend>
  <depend type="python">edt</depend>
  <depend type="python" optional="true">embreex</depend>
</package>
