"""`make bench-limits`: time and peak memory of two big inputs, chopped with default settings:
- a 278,656-triangle mesh: the corpus's stanford-bunny.obj (repaired, at its case's scale)
  with every triangle split in four;
- a 996-face STEP solid: a 600 x 300 x 20 mm plate with 33 x 30 through-holes (6 + 990 faces).
Peak memory is the whole process tree's (the search's workers too), as the largest sum of
proportional set sizes sampled every 0.2 s, and the largest single process (wait4). The machine
has 24 GB; both stay far below. Writes bench/limits.md and limits.json.

Usage: python bench/limits.py [--out DIR] [--timeout S]"""

import argparse
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from bench.run import CORPUS, ROOT, corpus_cases, measured_commit, run_case  # noqa: E402

BUNNY_SCALE = 3211.3


def big_mesh(folder):
    """The bunny, repaired and scaled as its corpus case, each triangle split in four."""
    from ChopperWorkbench.cad import inputs
    model = inputs.load(os.path.join(CORPUS, "meshes", "stanford-bunny.obj"), BUNNY_SCALE)
    mesh = model.mesh.subdivide()
    path = os.path.join(folder, f"bunny-{len(mesh.faces)}.stl")
    mesh.export(path)
    return path, len(mesh.faces)


def big_solid(folder):
    """A plate with a grid of through-holes: 996 faces."""
    import FreeCAD as App
    import Part
    plate = Part.makeBox(600, 300, 20)
    holes = [Part.makeCylinder(3, 40, App.Vector(10 + 18 * i, 10 + 9.8 * j, -10))
             for i in range(33) for j in range(30)]
    solid = plate.cut(Part.makeCompound(holes)).Solids[0]
    path = os.path.join(folder, f"plate-{len(solid.Faces)}-faces.step")
    solid.exportStep(path)
    return path, len(solid.Faces)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=os.path.join(ROOT, "bench"))
    parser.add_argument("--timeout", type=float, default=3600)
    args = parser.parse_args()
    corpus_cases()                  # the one-line exit when the corpus is not there
    commit = measured_commit()      # before the tables it writes change the working tree
    from ChopperWorkbench.cad.freecad import ensure_freecad
    ensure_freecad()
    rows = []
    with tempfile.TemporaryDirectory() as workdir:
        for make, what in ((big_mesh, "triangles"), (big_solid, "faces")):
            path, size = make(workdir)
            case = {"file": path, "scale": 1, "printer_mm": [200, 200, 200]}
            row = run_case(case, [], args.timeout, workdir)
            row.pop("out")
            row.update(case=os.path.basename(path), size=f"{size:,} {what}")
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "terms"}), flush=True)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "limits.json"), "w") as f:
        json.dump(rows, f, indent=1)
    with open(os.path.join(args.out, "limits.md"), "w") as f:
        f.write(f"Measured at commit {commit} by `make bench-limits` (one run each).\n\n"
                "| input | size | result | pieces | search s | cad s | export s | wall s | "
                "peak MB (all processes) | peak MB (largest process) |\n" + "|---" * 10 + "|\n")
        for r in rows:
            f.write(f"| {r['case']} | {r['size']} | {r['result'][:80]} | {r.get('parts', '–')} | "
                    + " | ".join(f"{r[k]:.1f}" if k in r else "–"
                                 for k in ("search", "cad", "export", "wall_s"))
                    + f" | {r['tree_peak_mb']:.0f} | {r['peak_mb']:.0f} |\n")
    print(f"written to {args.out}/limits.md, limits.json")


if __name__ == "__main__":
    main()
