"""Check a `chopper chop` output folder independently of the run that wrote it: only the files
are read (report.json for names, rotations and the input's volume), never the run's document.

For each piece: it reads back as a valid closed solid from its STEP (CAD input) or as a
watertight mesh from its STL, whose 3MF holds the same volume (mesh input); it fits the printer
in its reported print_rotation; no two pieces (nor dowel pins) overlap; every peg, key and pin
stands free in its socket, groove or hole, the gap measured on the STEP pieces the smaller of its
clearances (± 0.01 mm); and the pieces' volumes add up to the input's, plus what each connector
adds or takes (≤ 1e-4 relative). A folder made from a file of several solids is checked solid
by solid.

    .venv/bin/python tools/verify.py OUT_DIR        # prints the problems, exit 1 if any"""

import functools
import itertools
import json
import os
import sys

import numpy as np

VOLUME_RTOL = 1e-4
GAP_MM = 0.01              # a joint's measured gap against its clearances
OVERLAP_RTOL = 1e-6        # pairwise common volume allowed, × the input's volume
FIT_MM = 1e-3


class Piece:
    def __init__(self, entry, vertices, solid, volume=None):
        self.name, self.entry = entry["name"], entry
        self.vertices, self.solid = vertices, solid         # solid: a Part shape or a manifold
        self.volume = volume        # a mesh's; a STEP piece's are measured when asked

    @property
    def occ_volume(self):
        return self.volume if self.volume is not None else float(self.solid.Volume)

    @functools.cached_property
    def volumes(self):
        """(OCC's, precise, its error), mm³ (the precise one takes a while on curved shells)."""
        if self.volume is not None:
            return np.array([self.volume, self.volume, 0.0])
        from ChopperWorkbench.cad import shapes
        return shapes.volumes(self.solid)


def check_folder(out):
    """(report, problems: [str]) for an output folder; an index report (several solids) is
    returned with the problems of every solid's folder, prefixed by the folder's name."""
    with open(os.path.join(out, "report.json")) as f:
        report = json.load(f)
    if "solids" not in report:
        return report, check_solid(out, report)
    problems = []
    for entry in report["solids"]:
        _, found = check_folder(os.path.join(out, entry["folder"]))
        problems += [f"{entry['folder']}: {p}" for p in found]
    return report, problems


def check_solid(out, report):
    from ChopperWorkbench.cad import shapes
    problems = []
    if report.get("schema") != "chopper-report/1":
        problems.append(f"report schema is {report.get('schema')!r}")
    printer = np.array(report["printer_mm"], float)
    pieces = []
    for entry in report["pieces"]:
        if not (entry.get("fits") is True and entry.get("valid") is True):
            problems.append(f"{entry['name']}: the report says fits={entry.get('fits')}, "
                            f"valid={entry.get('valid')}")
        try:
            piece = _read(out, entry)
        except Exception as error:    # noqa: BLE001  (a piece that does not read back)
            problems.append(f"{entry['name']}: {error}")
            continue
        pieces.append(piece)
        if entry.get("pin"):
            continue
        turned = piece.vertices @ np.array(entry["print_rotation"], float).T
        extents = turned.max(axis=0) - turned.min(axis=0)
        if np.any(extents > printer + FIT_MM):
            problems.append(f"{piece.name} is {_mm(extents)} in its print rotation: it does "
                            f"not fit the {_mm(printer)} printer")
    by_name = {p.name: p for p in pieces}
    for c in report["connectors"]:      # a dowel pin stands centred on its connector's place
        pin = by_name.get(c.get("pin"))
        if pin is not None and pin.entry.get("step"):
            solids = pin.solid.Solids
            centre = sum(np.array(x.CenterOfMass) * x.Volume for x in solids) / sum(
                x.Volume for x in solids)
            if np.linalg.norm(centre - np.array(c["position_mm"])) > 0.01:
                problems.append(f"{pin.name} is centred at {_mm(centre)}, not at its "
                                f"connector's position {_mm(c['position_mm'])}")
    for c in report["connectors"]:
        problem = _joint_gap(c, by_name)
        if problem:
            problems.append(problem)
    volume = report["input"]["volume_mm3"]
    for a, b in itertools.combinations(pieces, 2):
        common = _common_volume(a, b)
        if common > OVERLAP_RTOL * volume:
            problems.append(f"{a.name} and {b.name} overlap by {common:.4g} mm³")
    # Two measurements of a solid's volume that fail differently (see shapes.precise_volume),
    # each within its error: real material loss shows in both.
    change = (sum(c.get("volume_change_mm3", 0.0) for c in report["connectors"])
              - sum(p.get("label_volume_mm3", 0.0) for p in report["pieces"]))
    whole = [report["input"].get("volume_occ_mm3", volume), volume,
             report["input"].get("volume_error_mm3", 0.0)]
    solids = [p for p in pieces if not p.entry.get("pin")]
    wanted = whole[0] + change          # OCC's first: where they add up, nothing is lost
    ok = abs(sum(p.occ_volume for p in solids) - wanted) <= VOLUME_RTOL * abs(wanted)
    if not ok:
        ok, error = shapes.volumes_add_up([p.volumes for p in solids], whole, VOLUME_RTOL,
                                          change)
    if not ok:
        total = sum(p.volumes[1] for p in pieces if not p.entry.get("pin"))
        problems.append(f"the pieces hold {total:.7g} mm³, but the input and its connectors "
                        f"{whole[1]:.7g} mm³ (relative {error:.2g}, by either measurement)")
    if len(report["cuts"]) != sum(not p.get("pin") for p in report["pieces"]) - 1:
        problems.append(f"{len(report['cuts'])} cuts for {len(report['pieces'])} pieces")
    return problems


def _read(out, entry):
    if entry.get("step"):
        import Part
        from ChopperWorkbench.cad import shapes
        shape = Part.Shape()
        shape.read(os.path.join(out, entry["step"]))
        if not shape.Solids or not shape.isValid() or not all(
                shell.isClosed() for solid in shape.Solids for shell in solid.Shells):
            raise ValueError(f"{entry['step']} is not a valid closed solid")
        vertices, _ = shapes.tessellate(shape, 0.02)
        return Piece(entry, np.asarray(vertices, float), shape)
    import trimesh
    from ChopperWorkbench.core import meshcut
    mesh = trimesh.load(os.path.join(out, entry["stl"]), force="mesh")
    if not mesh.is_watertight or mesh.volume <= 0:
        raise ValueError(f"{entry['stl']} is not a closed, outward mesh")
    if entry.get("3mf"):
        (again,) = meshcut.read_3mf(os.path.join(out, entry["3mf"])).values()
        if abs(again.volume - mesh.volume) > 1e-6 * mesh.volume:
            raise ValueError(f"{entry['3mf']} holds {again.volume:.7g} mm³, its STL "
                             f"{mesh.volume:.7g}")
    return Piece(entry, np.asarray(mesh.vertices, float), meshcut.to_manifold(mesh),
                 float(mesh.volume))


def _joint_gap(connector, by_name):
    """A problem with one connector, or None: the gap between what goes in (the male piece's
    peg or key, or the pin) and the piece it goes into, within a cylinder around the connector's
    axis that holds its socket, groove or hole and no other connector's, must be the smaller of
    its clearances: the sides and the bottom are that far apart, nothing nearer. STEP pieces
    only (a mesh piece's faces are its triangles)."""
    inner = by_name.get(connector.get("pin") or connector.get("male"))
    outers = [by_name.get(name) for name in
              (connector["pieces"] if connector.get("pin") else [connector["female"]])]
    if inner is None or any(o is None for o in outers) or not all(
            p.entry.get("step") for p in [inner, *outers]):
        return None
    import FreeCAD as App
    import Part
    r, reach = connector["circumradius_mm"], connector["length_mm"]
    clearance, depth = connector["clearance_mm"], connector["depth_clearance_mm"]
    axis = App.Vector(*connector["axis"]).normalize()
    base = App.Vector(*connector["position_mm"])
    # a pentagon's socket corner lies r + 1.24 clearance out, a key's groove corner less; the
    # next connector's peg is at least a wall beyond
    radius = 1.05 * r + 1.3 * clearance + 0.5
    start = -(reach + depth + 1.0) if connector.get("pin") else 0.05
    cylinder = Part.makeCylinder(radius, reach + depth + 1.0 - start, base + axis * start, axis)
    tongue = inner.solid if connector.get("pin") else inner.solid.common(cylinder)
    expected = min(clearance, depth)
    for outer in outers:
        if not tongue.Volume > 0:
            return f"{connector['name']}: nothing of {inner.name} stands in its socket"
        gap = tongue.distToShape(outer.solid.common(cylinder))[0]
        if abs(gap - expected) > GAP_MM:
            return (f"{connector['name']}: {inner.name} is {gap:.3f} mm from {outer.name}, "
                    f"where its clearances make {expected:.3f} mm")
    return None


def _common_volume(a, b):
    low = np.maximum(a.vertices.min(axis=0), b.vertices.min(axis=0))
    high = np.minimum(a.vertices.max(axis=0), b.vertices.max(axis=0))
    if np.any(low >= high):
        return 0.0
    if hasattr(a.solid, "common") and hasattr(b.solid, "common"):
        return float(a.solid.common(b.solid).Volume)
    return float((_manifold(a) ^ _manifold(b)).volume())


def _manifold(piece):
    """A STEP piece beside mesh pieces (a pin of a mesh chop) as a manifold3d solid."""
    if not hasattr(piece.solid, "common"):
        return piece.solid
    from ChopperWorkbench.cad import shapes
    from ChopperWorkbench.core import meshcut
    from ChopperWorkbench.core.part import prepare_mesh
    vertices, faces = shapes.tessellate(piece.solid, 0.02)
    return meshcut.to_manifold(prepare_mesh(vertices, faces))


def _mm(values):
    return " x ".join(f"{v:.2f}" for v in values) + " mm"


def main(argv=None):
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from ChopperWorkbench.cad.freecad import ensure_freecad
    ensure_freecad()
    (out,) = argv if argv is not None else sys.argv[1:]
    _, problems = check_folder(out)
    for problem in problems:
        print(problem)
    print(f"{out}: {'OK' if not problems else f'{len(problems)} problem(s)'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
