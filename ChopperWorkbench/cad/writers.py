"""The export layer's writers of what core/ makes as data: 3MF and STL meshes, the printer beds
(core.plates), the assembly sheet (core.assembly_sheet). core/ writes no files; these do. No
FreeCAD here: numpy and trimesh."""

import os

import trimesh

from ..core import assembly_sheet, meshcut, plates


def write_3mf(path, meshes):
    """{name: trimesh} as one 3MF (core.meshcut.three_mf)."""
    with open(path, "wb") as f:
        f.write(meshcut.three_mf(meshes))


def write_stl(path, mesh):
    """One mesh as binary STL (trimesh's exporter). The file is ours to close: trimesh, given a
    path, leaves it open when the write fails (a full disk), and Python 3.14 then reports the
    failed flush at garbage collection, after the error line."""
    from trimesh.exchange.stl import export_stl
    with open(path, "wb") as f:
        f.write(export_stl(mesh))


def write_plates(folder, meshes, bed, spacing=5.0, margin=5.0, names=None):
    """The meshes packed onto beds (core.plates.arrange), as folder/plate_N.3mf (one object per
    piece, at its place on the bed) and folder/plate_N.stl (the bed's pieces as one binary
    STL), N from 1; ``folder`` is made. Returns arrange's entry of each plate."""
    arranged = plates.arrange(meshes, bed, spacing, margin, names)
    os.makedirs(folder, exist_ok=True)
    for entry, placed in arranged:
        write_3mf(os.path.join(folder, entry["3mf"]), placed)
        write_stl(os.path.join(folder, entry["stl"]),
                  trimesh.util.concatenate(list(placed.values())))
    return [entry for entry, _ in arranged]


def write_sheet(folder, pieces, steps, title, notes=()):
    """folder/assembly.svg and folder/assembly.html (which embeds the same SVG), drawn by
    core.assembly_sheet; ``folder`` is made. Returns their names relative to folder."""
    os.makedirs(folder, exist_ok=True)
    svg = assembly_sheet.sheet_svg(pieces, title)
    names = ("assembly.svg", "assembly.html")
    for name, text in zip(names, (svg, assembly_sheet.sheet_html(svg, steps, title, notes))):
        with open(os.path.join(folder, name), "w", encoding="utf-8", newline="\n") as stream:
            stream.write(text)
    return names
