"""The assembly sheet (core.assembly_sheet): the SVG's structure, culling, painter's order and
reduction on generated boxes and spheres, and the HTML table."""

import os
import xml.etree.ElementTree as ET
from html.parser import HTMLParser

import numpy as np
import trimesh

from ChopperWorkbench.core import assembly_sheet
from ChopperWorkbench.cad.writers import write_sheet
from ChopperWorkbench.core.assembly_sheet import sheet_html, sheet_svg

NS = "{http://www.w3.org/2000/svg}"
VIEW = (1.0, -1.0, 0.8)


def piece(number, mesh, offset=(0, 0, 0), label=None):
    return {"number": number, "label": label or f"Piece{number:03d}", "vertices": mesh.vertices,
            "faces": mesh.faces, "offset": np.asarray(offset, float)}


def exploded(count=4):
    """count boxes side by side in x, exploded apart along x, then a sphere above them."""
    pieces = [piece(n, trimesh.creation.box((20, 30, 10)), (n * 30.0, 0, 0)) for n in
              range(1, count + 1)]
    return pieces + [piece(count + 1, trimesh.creation.icosphere(3, radius=12), (60, 10, 40))]


def polygons(root):
    """(piece number, rgb) per polygon in document order; the piece is the palette entry whose
    colour the shaded fill is a multiple of."""
    palette = assembly_sheet.PALETTE
    found = []
    for element in root.iter(NS + "polygon"):
        rgb = np.array([int(element.get("fill")[k:k + 2], 16) for k in (1, 3, 5)], float)
        ratio = rgb / palette
        match = np.flatnonzero(np.ptp(ratio, axis=1) < 0.02)
        assert len(match) == 1, (rgb, match)
        found.append((int(match[0]), rgb))
    return found


def labels(root):
    group = next(g for g in root.iter(NS + "g") if g.get("class") == "labels")
    return [(int(t.text), float(t.get("x")), float(t.get("y"))) for t in group.iter(NS + "text")]


def test_svg_parses_with_one_label_per_piece_inside_the_view_box():
    pieces = exploded()
    root = ET.fromstring(sheet_svg(pieces, "Rocket <v2> & co", size_px=(800, 600)))
    assert root.tag == NS + "svg" and (root.get("width"), root.get("height")) == ("800", "600")
    x0, y0, w, h = map(float, root.get("viewBox").split())
    found = labels(root)
    assert sorted(n for n, _, _ in found) == [p["number"] for p in pieces]
    for _, x, y in found:
        assert x0 < x < x0 + w and y0 < y < y0 + h
    assert [t.text for t in root.iter(NS + "text") if t.get("class") == "title"] == \
        ["Rocket <v2> & co"]
    assert {e.tag[len(NS):] for e in root.iter()} <= {"svg", "g", "polygon", "circle", "text"}


def test_every_piece_drawn_in_its_colour_and_back_faces_culled():
    pieces = exploded()
    found = polygons(ET.fromstring(sheet_svg(pieces, "t")))
    indices = [p["number"] % len(assembly_sheet.PALETTE) for p in pieces]
    assert len(set(indices)) == len(pieces)
    assert {i for i, _ in found} == set(indices)
    for box in pieces[:-1]:         # 12 triangles, 3 of 6 sides visible from a general direction
        shown = [rgb for i, rgb in found if i == box["number"] % len(assembly_sheet.PALETTE)]
        assert len(shown) == 6
        assert len({tuple(rgb) for rgb in shown}) == 3        # three sides, three shades
    sphere = pieces[-1]
    count = sum(i == sphere["number"] for i, _ in found)
    assert 0.4 * len(sphere["faces"]) < count < 0.6 * len(sphere["faces"])
    top = polygons(ET.fromstring(sheet_svg(pieces[:1], "t", view=(0, 0, 1))))
    assert len(top) == 2                     # seen from straight above: only the top side


def test_far_piece_painted_before_near_piece():
    box = trimesh.creation.box((10, 10, 10))
    direction = np.asarray(VIEW) / np.linalg.norm(VIEW)
    near, far = piece(1, box, 40 * direction), piece(2, box, (0, 0, 0))
    for pieces in ([near, far], [far, near]):
        order = [i for i, _ in polygons(ET.fromstring(sheet_svg(pieces, "t", view=VIEW)))]
        assert order == [2] * 6 + [1] * 6


def test_large_mesh_reduced_to_a_valid_small_svg():
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=50)
    assert len(sphere.faces) == 81920
    text = sheet_svg([piece(3, sphere), piece(4, trimesh.creation.box((30, 30, 30)), (0, 0, 90))],
                     "big", max_triangles=5000)
    assert len(text.encode()) < 2_000_000
    root = ET.fromstring(text)
    found = polygons(root)
    assert len(found) <= 5000
    assert sum(i == 3 for i, _ in found) > 2500      # the sphere still drawn in detail
    assert sum(i == 4 for i, _ in found) == 6        # the box kept whole: no fusing of pieces
    sphere_points = np.array([[float(c) for xy in e.get("points").split() for c in xy.split(",")]
                              for e, (i, _) in zip(root.iter(NS + "polygon"), found) if i == 3])
    # The silhouette survives: the drawn sphere is still about round.
    span = np.ptp(sphere_points.reshape(-1, 2), axis=0)
    assert abs(span[0] - span[1]) < 0.05 * span.max()


class Table(HTMLParser):
    def __init__(self):
        super().__init__()
        self.rows, self.cell = [], None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self.cell = ""

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.rows[-1].append(self.cell)
            self.cell = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell += data


STEPS = [{"step": 1, "cut": "<b>& plane 1", "joins": ["7", "3"],
          "connectors": {"pentagon": 3, "key": 1}, "glued": 0},
         {"step": 2, "cut": "plane 2", "joins": ["7+3", "<b>&"],
          "connectors": {"dowel": 2, "pentagon": 1, "clip": 2, "magnet": 1}, "glued": 2},
         {"step": 3, "cut": "plane 3", "joins": ["1", "2"], "connectors": {}, "glued": 1}]


def test_html_table_escaped_with_the_svg_inline():
    svg = sheet_svg(exploded(2), "t")
    page = sheet_html(svg, STEPS, "Title <b>&", notes=["Glue <b>& clamp", "Print at 0.2 mm"])
    assert svg.strip() in page and "<b>" not in page
    table = Table()
    table.feed(page)
    assert table.rows == [
        ["Step", "Cut", "Joins", "Connectors", "Glued sections"],
        ["1", "<b>& plane 1", "7 + 3", "3 pentagon pegs, 1 key", "—"],
        ["2", "plane 2", "7+3 + <b>&", "2 dowel pins, 1 pentagon peg, 2 clips, 1 magnet", "2"],
        ["3", "plane 3", "1 + 2", "—", "1"]]
    assert "<p>Glue &lt;b&gt;&amp; clamp</p>" in page and "<p>Print at 0.2 mm</p>" in page


def test_write_sheet_writes_what_the_functions_return(tmp_path):
    pieces = exploded(3)
    folder = str(tmp_path / "out")
    assert write_sheet(folder, pieces, STEPS, "Sheet", notes=["n"]) == \
        ("assembly.svg", "assembly.html")
    with open(os.path.join(folder, "assembly.svg"), encoding="utf-8") as stream:
        svg = stream.read()
    with open(os.path.join(folder, "assembly.html"), encoding="utf-8") as stream:
        page = stream.read()
    assert svg == sheet_svg(pieces, "Sheet")
    assert page == sheet_html(svg, STEPS, "Sheet", notes=["n"])
