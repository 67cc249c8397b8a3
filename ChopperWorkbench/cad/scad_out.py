"""chop.scad: an OpenSCAD program that rebuilds every piece of a chop from the user's own model,
so that an OpenSCAD user can render a piece, or all of them, with a new clearance:

    openscad -D part=3 -D clearance=0.25 -o piece3.stl chop.scad

Each piece is the model intersected with its BSP cell (half-spaces as big cubes), plus its pegs
(or keys), minus its sockets (grooves, dowel holes); dowel pins are parts of their own. The
model is the user's .scad (included, with the -D values it was chopped with) or, for any other
input, the STL of it written beside chop.scad. The connector modules mirror core/joints.py
(its constants are written from there); tests/test_openscad.py renders them against it."""

import json
import math
import os
import re

import numpy as np

from ..core import joints as core_joints
from . import features, openscad
from .document import connectors_of, pieces_of

FILE = "chop.scad"
SOURCE_STL = "chop-source.stl"     # the model, for an input that is not a .scad
MODEL_STL = "chop-model.stl"       # OpenSCAD's mesh of a .scad that cannot be included

# The Chop properties chop.scad makes top-level variables: (name, what it is).
VARIABLES = {
    "Clearance": ("clearance", "gap between a peg's (key's, pin's) walls and its socket's, per side"),
    "DepthClearance": ("depth_clearance", "gap at the bottom of a socket (groove, dowel hole)"),
    "Circumradius": ("circumradius", "preferred connector circumradius (each connector is a "
                     "fraction of it: thin sections get smaller ones)"),
    "ConnectorLength": ("connector_length", "how far a connector reaches into the mating piece"),
    "TipChamfer": ("tip_chamfer", "chamfer on a peg's tip (a pin's ends)"),
}
# A Connector's properties, as the arguments of the modules below.
SIZES = ("Circumradius", "Length", "TipChamfer")

LIBRARY = """\
// ---- connectors: the shapes of ChopperWorkbench's core/joints.py, in a connector's frame
// (the cut plane is z = 0, +z points into the piece with the socket, a key runs along x)
OVERLAP = {overlap};          // a tool reaches this far past the cut plane into its own piece
APOTHEM = cos(180 / 5);       // a pentagon's apothem / its circumradius
KEY_HALF_WIDTH = {key_half_width};    // a key's half-width / its half-length

// A prism from z0 to z1 over a regular polygon of `sides` (0: a circle, pin_segments facets)
// of circumradius r, or (half_width > 0) over a 2 r x 2 half_width rectangle; the z1 end (and
// the z0 end too when both_ends) bevelled: every side moves in by `chamfer` over its last
// `chamfer` of height.
module prism(sides, r, z0, z1, chamfer = 0, half_width = 0, both_ends = false) {{
    n = sides > 0 ? sides : pin_segments;
    inset = half_width > 0 ? [(r - chamfer) / r, (half_width - chamfer) / half_width]
                           : (r - chamfer / (sides > 0 ? cos(180 / n) : 1)) / r;
    low = both_ends ? chamfer : 0;
    module outline() {{
        if (half_width > 0) square([2 * r, 2 * half_width], center = true);
        else circle(r = r, $fn = n);
    }}
    translate([0, 0, z0 + low]) linear_extrude(height = z1 - z0 - chamfer - low) outline();
    if (chamfer > 0) {{
        translate([0, 0, z1 - chamfer]) linear_extrude(height = chamfer, scale = inset) outline();
        if (both_ends)
            translate([0, 0, z0 + chamfer]) mirror([0, 0, 1])
                linear_extrude(height = chamfer, scale = inset) outline();
    }}
}}

function bevel(chamfer, apothem, height) = max(0, min(chamfer, apothem / 2, height / 2));

module peg(r, length, chamfer) prism(5, r, -OVERLAP, length, bevel(chamfer, r * APOTHEM, length));
module socket(r, length) prism(5, r + clearance / APOTHEM, -OVERLAP, length + depth_clearance);
module key(r, length, chamfer)
    prism(4, r, -OVERLAP, length, bevel(chamfer, KEY_HALF_WIDTH * r, length),
          half_width = KEY_HALF_WIDTH * r);
module groove(r, length)
    prism(4, r + clearance, -OVERLAP, length + depth_clearance,
          half_width = KEY_HALF_WIDTH * r + clearance);
module pin(r, length, chamfer)
    prism(0, r, -length, length, bevel(chamfer, r, length), both_ends = true);
module hole(r, length)
    prism(0, r + clearance, -(length + depth_clearance), length + depth_clearance);

// A connector's frame: at `position`, turned by `angle` degrees about `axis`.
module place(position, axis, angle) translate(position) rotate(a = angle, v = axis) children();

// ---- cells
BIG = {big};   // mm: a half-space's cube holds the whole model

// Turns +z onto the unit vector u.
module orient(u) {{
    if (u.z > 1 - 1e-12) children();
    else if (u.z < -1 + 1e-12) rotate([180, 0, 0]) children();
    else rotate(a = acos(u.z), v = cross([0, 0, 1], u)) children();
}}

// The half-space n·x <= d (side -1) or n·x >= d (side +1), n a unit normal.
module half_space(n, d, side) {{
    translate(d * n) orient(side * n)
        translate([-BIG, -BIG, 0]) cube([2 * BIG, 2 * BIG, 2 * BIG]);
}}
"""


def write(chop, folder, scad=None, scale=1.0):
    """Write chop.scad for a recomputed chop into ``folder``, with chop-source.stl beside it
    for a model that is not a .scad, chop-model.stl for one that `use`s a library. ``scad``:
    the openscad.Source the model was read from, if it was; ``scale``: the --scale it was read
    with. Returns the names written."""
    pieces = pieces_of(chop)
    joints = connectors_of(chop)
    pins = [c for c in joints if c.Type == "Dowel"]
    written = [FILE]
    if scad is None:
        _write_source(chop.Source, os.path.join(folder, SOURCE_STL))
        written.append(SOURCE_STL)
    big = 2 * _reach(chop.Source) + 1.0    # a cut plane is within reach of the origin too
    out = [_header(chop, pieces, pins, scad), _variables(chop),
           LIBRARY.format(overlap=_num(core_joints.OVERLAP_MM),
                          key_half_width=_num(core_joints.KEY_HALF_WIDTH), big=_num(big)),
           _model(scad, scale, folder, written)]
    for k, piece in enumerate(pieces, 1):
        out.append(_piece(chop, k, piece))
    for k, pin in enumerate(pins, len(pieces) + 1):
        out.append(f"// Part {k}: the dowel pin of {pin.Label}, between "
                   f"{pin.Male.Label} and {pin.Female.Label}\n"
                   f"module part_{k}() {_placed(pin)} pin({_sizes(chop, pin)});\n")
    out.append(_dispatch(_outward(chop, pieces, pins)))
    with open(os.path.join(folder, FILE), "w", encoding="utf-8") as f:
        f.write("\n".join(out))
    return written


def _header(chop, pieces, pins, scad):
    what = f"{os.path.basename(scad.path)}" if scad else f"{chop.Source.Label} ({SOURCE_STL})"
    lines = [f"// chop.scad: the {len(pieces)} pieces of {what} as chopped by ChopperWorkbench,",
             "// each the model inside its cut planes, with its pegs and minus its sockets.",
             "// Render one part:     openscad -D part=3 -o part3.stl chop.scad",
             "// ... with a new fit:  openscad -D part=3 -D clearance=0.25 -o part3.stl chop.scad",
             f"// Parts 1-{len(pieces)} are the pieces"
             + (f", {len(pieces) + 1}-{len(pieces) + len(pins)} the dowel pins" if pins else "")
             + "; part = 0 shows them all in place.", ""]
    return "\n".join(lines)


def _variables(chop):
    lines = ["part = 0;   // 0: every part; N: part N alone (each where it sits in the model)"]
    for prop, (name, what) in VARIABLES.items():
        lines.append(f"{name} = {_num(getattr(chop, prop).Value)};   // mm, {what}")
    lines.append("explode = 0;   // mm: with part = 0, each part is moved this far out")
    lines.append(f"pin_segments = {core_joints.CIRCLE_SEGMENTS};   // facets of a dowel pin and "
                 "its holes (as in the mesh pieces)")
    return "\n".join(lines) + "\n"


def _model(scad, scale, folder, written):
    """The model() module: the source's STL, the user's .scad included in a module with the
    -D values it was chopped with, or (for a .scad that `use`s a library, which OpenSCAD allows
    only at a file's top level) OpenSCAD's mesh of it."""
    if scad is None:
        return (f"// The model as it was chopped (the pieces' source, {SOURCE_STL} beside this "
                f"file).\nmodule model() import(\"{SOURCE_STL}\", convexity = 10);\n")
    scaled = f"scale({_num(scale)}) " if scale != 1.0 else ""
    uses = openscad.library_uses(scad.path)
    if uses:
        openscad.render(scad.path, os.path.join(folder, MODEL_STL), scad.options, [])
        written.append(MODEL_STL)
        settings = " ".join(f"-D {name}={value}" for name, value in scad.defines)
        return (f"// The model as it was chopped: OpenSCAD's mesh of {scad.path}"
                + (f" with {settings}" if settings else "") + f", {MODEL_STL} beside this "
                f"file: it uses <{uses[0]}>, which OpenSCAD\n// allows only at a file's top "
                "level, so it cannot be included in a module here. Re-chop after editing it.\n"
                f"module model() {scaled}import(\"{MODEL_STL}\", convexity = 10);\n")
    body = [f"    include <{scad.path.replace(os.sep, '/')}>"]
    body += [f"    {name} = {value};   // -D {name}={value}, as chopped" for name, value in scad.defines]
    inner = "module user_model() {\n" + "\n".join(body) + "\n}\n"
    return (f"// The model as it was chopped: {scad.path} (edit the path if you move it)\n"
            + inner + f"module model() {scaled}user_model();\n")


def _piece(chop, k, piece):
    cuts = [f"the {'n·x <= d' if side < 0 else 'n·x >= d'} side of {cut.Label}"
            for cut, side in zip(piece.Cuts, piece.Sides)]
    adds, takes, joined = [], [], []
    for c in piece.Connectors:
        role = features.Connector.role(c, piece)
        other = c.Female if c.Male == piece else c.Male
        joined.append(f"{other.Label} at {c.Cut.Label}")
        placed, sizes, size_only = _placed(c), _sizes(chop, c), _sizes(chop, c, chamfer=False)
        remark = (f"   // {c.Label}: " + ("a hole for its pin, shared with" if c.Type == "Dowel"
                                          else "into" if role == "male" else "for the one of")
                  + f" {other.Label}")
        if c.Type == "Dowel":
            takes.append(f"{placed} hole({size_only});{remark}")
        elif role == "male":
            shape = "key" if c.Type == "Key" else "peg"
            adds.append(f"{placed} {shape}({sizes});{remark}")
        else:
            shape = "groove" if c.Type == "Key" else "socket"
            takes.append(f"{placed} {shape}({size_only});{remark}")
    for label in json.loads(piece.LabelOutlines) if piece.LabelOutlines else ():
        takes.append(_label(label))
    title = f"// Part {k}: {piece.Label}, the model on " + ", ".join(cuts)
    if joined:
        title += "\n// joined to " + ", ".join(dict.fromkeys(joined))
    cell = ["model();"] + [
        f"half_space({_vector(features.CutPlane.plane(cut)[0])}, "
        f"{_num(features.CutPlane.plane(cut)[1])}, {side:+d});   // {cut.Label}"
        for cut, side in zip(piece.Cuts, piece.Sides)]
    body = _block("intersection()", cell)
    if adds:
        body = _block("union()", body + adds)
    if takes:
        body = _block("difference()", body + takes)
    return title + f"\nmodule part_{k}() {{\n" + "\n".join("    " + line for line in body) + "\n}\n"


def _label(label):
    """A debossed label as the piece has it: its outline (rings as in cad.labels) extruded from
    its depth below the cut face to a little above, in the face's frame."""
    origin, u, v, n = (np.asarray(a, float) for a in label["frame"])
    matrix = [[u[i], v[i], n[i], origin[i]] for i in range(3)] + [[0, 0, 0, 1]]
    polygons = []
    for rings in label["polygons"]:
        points, paths = [], []
        for ring in rings:
            paths.append(list(range(len(points), len(points) + len(ring))))
            points += ring
        polygons.append(f"polygon({_matrix(points)}, {paths});")
    shapes = " ".join(polygons)
    return (f"multmatrix({_matrix(matrix)}) translate([0, 0, {_num(-label['depth'])}]) "
            f"linear_extrude({_num(label['depth'] + label['lift'])}) {{ {shapes} }}"
            f"   // label {label['text']}")


def _matrix(rows):
    return "[" + ", ".join(_vector(row) for row in rows) + "]"


def _block(head, lines):
    return [head + " {"] + ["    " + line for line in lines] + ["}"]


# Colours of the pieces in the view of them all (part = 0), in turn.
PALETTE = ("SteelBlue", "Goldenrod", "IndianRed", "SeaGreen", "MediumPurple", "Chocolate",
           "CadetBlue", "OliveDrab")


def _outward(chop, pieces, pins):
    """Per part, the unit direction from the model's centre to the part's (a pin: the mean of
    its two pieces'), along which `explode` moves it."""
    def centre(shape_or_mesh):
        box = shape_or_mesh.BoundBox
        return np.array([box.Center.x, box.Center.y, box.Center.z])

    def unit(v):
        length = np.linalg.norm(v)
        return v / length if length > 1e-9 else np.zeros(3)

    source = chop.Source
    middle = centre(source.Mesh if source.isDerivedFrom("Mesh::Feature") else source.Shape)
    away = {p.Name: unit(centre(p.Mesh if isinstance(p.Proxy, features.MeshPiece) else p.Shape)
                         - middle)
            for p in pieces}
    return [away[p.Name] for p in pieces] + [unit(away[c.Male.Name] + away[c.Female.Name])
                                             for c in pins]


def _dispatch(outward):
    parts = len(outward)
    every = [f"    translate(explode * {_vector(direction)}) color(\"{PALETTE[k % len(PALETTE)]}\") "
             f"part_{k + 1}();" for k, direction in enumerate(outward)]
    lines = ["// part = 0: every part in its colour, moved out from the model's centre by explode",
             "if (part == 0) {"] + every + ["}"]
    lines += [f"if (part == {k}) part_{k}();" for k in range(1, parts + 1)]
    lines.append(f'if (part < 0 || part > {parts}) echo("part must be 0 (all) or 1 to {parts}");')
    return "\n".join(lines) + "\n"


def _placed(connector):
    placement = features.Connector.placement(connector)
    rotation = placement.Rotation
    axis = rotation.Axis
    return (f"place({_vector(placement.Base)}, {_vector(axis)}, "
            f"{_num(math.degrees(rotation.Angle))})")


def _sizes(chop, connector, chamfer=True):
    """The module arguments of a connector's size: each an expression of the top-level
    variables where the document's is one of the Chop's properties (times a factor), else its
    value."""
    props = SIZES if chamfer else SIZES[:2]
    return ", ".join(_expression(chop, connector, prop) for prop in props)


def _expression(chop, obj, prop):
    expressions = dict(obj.ExpressionEngine)
    match = re.fullmatch(r"\s*(\w+)\.(\w+)\s*(?:\*\s*([0-9.eE+-]+))?\s*",
                         expressions.get(prop, ""))
    if match and match.group(1) == chop.Name and match.group(2) in VARIABLES:
        name = VARIABLES[match.group(2)][0]
        return f"{name} * {match.group(3)}" if match.group(3) else name
    return _num(getattr(obj, prop).Value)


def _vector(v):
    return "[" + ", ".join(_num(x) for x in v) + "]"


def _num(x):
    x = float(x)
    return "0" if abs(x) < 1e-12 else f"{x:.10g}"


def _reach(source):
    """The distance (mm) from the origin to the farthest corner of the source's box."""
    box = source.Mesh.BoundBox if source.isDerivedFrom("Mesh::Feature") else source.Shape.BoundBox
    return math.sqrt(sum(max(abs(low), abs(high)) ** 2 for low, high in (
        (box.XMin, box.XMax), (box.YMin, box.YMax), (box.ZMin, box.ZMax))))


def _write_source(source, path):
    """The source as STL: its mesh, or its solid tessellated as the pieces' STL files are."""
    from . import meshes, shapes, writers
    if source.isDerivedFrom("Mesh::Feature"):
        mesh = meshes.to_trimesh(source.Mesh)
    else:
        mesh = meshes.to_trimesh(shapes.fine_mesh(features.source_shape(source)))
    writers.write_stl(path, mesh)
