"""Each objective doing its job: on a model built for it, switching the objective on changes the
choice the way the paper says; plus the formulas against hand-computed values."""

import numpy as np
import pytest
import trimesh
from shapely.geometry import Polygon

from ChopperWorkbench.core import objectives
from ChopperWorkbench.core.part import prepare_mesh
from ChopperWorkbench.core.search import SearchSettings, search

PRINTER = (200.0, 200.0, 200.0)
OFF = {name: 0.0 for name in objectives.DEFAULT_WEIGHTS}


def closed(*meshes):
    mesh = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
    return prepare_mesh(mesh.vertices, mesh.faces)


def box(extents, centre=(0, 0, 0)):
    return trimesh.creation.box(extents, trimesh.transformations.translation_matrix(centre))


def union(*meshes):
    """A watertight union of overlapping primitives (manifold booleans)."""
    return closed(trimesh.boolean.union(meshes, engine="manifold"))


def only_cut(mesh, **weights):
    plan = search(mesh, SearchSettings(printer=PRINTER, beam_width=1, plane_spacing=5,
                                       weights={**OFF, "part": 1.0, **weights}))
    assert len(plan.cuts) == 1, plan.cuts
    return plan.cuts[0], plan


def test_symmetry_pulls_the_cut_onto_the_mirror_plane():
    """An L-profile bar, symmetric only about x = 0. Without utilization or seam every fitting
    cut scores the same; with symmetry the cut is the one through the mirror plane."""
    profile = Polygon([(0, 0), (40, 0), (40, 10), (10, 10), (10, 25), (0, 25)])
    bar = trimesh.creation.extrude_polygon(profile, 300)
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    bar.apply_translation(-bar.bounds.mean(axis=0))
    mesh = closed(bar)
    plain, _ = only_cut(mesh)
    mirrored, plan = only_cut(mesh, symmetry=0.25)
    assert abs(mirrored.normal[0]) > 0.999 and abs(mirrored.offset) < 1e-6
    assert not (abs(plain.normal[0]) > 0.999 and abs(plain.offset) < 1e-6)
    assert plan.objective["symmetry"] < 1e-3   # the detected plane is a sampled estimate


def test_fragility_keeps_the_cut_out_of_a_thin_flange():
    """A 300 mm bar with a 10 mm flange in its middle: utilization alone cuts through the
    flange, leaving two 5 mm plates; with fragility the cut moves off the flange."""
    mesh = union(box((300, 60, 60)), box((10, 140, 140)))
    plain, _ = only_cut(mesh, util=0.05)
    assert abs(plain.normal[0]) > 0.99 and abs(plain.offset) < 5
    safe, plan = only_cut(mesh, util=0.05, fragility=1.0)
    assert plan.objective["fragility"] == 0.0
    # no cut (nearly) parallel to the flange runs inside it: that is what leaves a thin plate;
    # one across it leaves each side the flange's full 10 mm
    if abs(safe.normal[0]) > 0.95:
        assert abs(safe.offset) >= 5


def test_connector_feasibility_rejects_a_neck_too_thin_for_a_connector():
    """Two blocks joined by an 8 mm rod 120 mm long: only cuts through the rod give two parts
    that fit, and no connector (radius 5 mm + 1.2 mm wall) fits the rod. Without the connector
    objective the search cuts the rod; with it, no cut crosses the rod's free length."""
    mesh = union(box((120, 80, 80), (-120, 0, 0)), box((120, 80, 80), (120, 0, 0)),
                 box((130, 8, 8)))
    free = box((100, 8, 8)).vertices       # the rod away from where it meets the blocks

    def crosses_rod(cut):
        side = free @ np.asarray(cut.normal) - cut.offset
        return side.min() < 0 < side.max()
    plain = search(mesh, SearchSettings(printer=PRINTER, beam_width=1, plane_spacing=5,
                                        weights={**OFF, "part": 1.0, "util": 0.05}))
    assert any(crosses_rod(c) for c in plain.cuts)
    joined = search(mesh, SearchSettings(printer=PRINTER, beam_width=1, plane_spacing=5,
                                         weights={**OFF, "part": 1.0, "util": 0.05,
                                                  "connector": 1.0}))
    assert np.isfinite(joined.objective["connector"])
    assert not any(crosses_rod(c) for c in joined.cuts)
    assert len(joined.leaves) > len(plain.leaves)   # the price: more parts


def test_when_glue_is_allowed_its_weight_trades_it_against_parts():
    """The same rod with sections allowed to go without a connector (the command line's
    default): glue costs half a part at weight 1, so saving a part by gluing the rod wins; at
    weight 3 (1.5 parts) the extra part of cutting beside the rod wins."""
    mesh = union(box((120, 80, 80), (-120, 0, 0)), box((120, 80, 80), (120, 0, 0)),
                 box((130, 8, 8)))
    free = box((100, 8, 8)).vertices
    plans = {}
    for weight in (1.0, 3.0):
        plans[weight] = search(mesh, SearchSettings(
            printer=PRINTER, beam_width=1, plane_spacing=5, connectors_required=False,
            weights={**OFF, "part": 1.0, "util": 0.05, "connector": weight}))
    crossing = {w: [np.ptp(np.sign(free @ np.asarray(c.normal) - c.offset)) > 0 for c in p.cuts]
                for w, p in plans.items()}
    assert any(crossing[1.0]) and not any(crossing[3.0])
    assert len(plans[1.0].leaves) < len(plans[3.0].leaves)


def test_a_tree_keeps_the_cost_of_a_section_too_thin_for_any_connector():
    """A slab with a 2 mm tail (the corpus tadpole): cutting the tail off leaves a section too
    thin to sample. When such sections are allowed, the cut costs missing_connector_cost — in the
    tree it makes too (regression: the tree's score forgot it, so a tail cut that got into the
    beam won it), and in every tree grown from that one."""
    from ChopperWorkbench.core import search as search_module
    from ChopperWorkbench.core.candidates import evaluate_normal
    from ChopperWorkbench.core.part import Part
    from ChopperWorkbench.core.problem import Problem
    mesh = union(box((190, 50, 12)), box((30, 2, 2), (105, 0, 0)))
    settings = SearchSettings(printer=PRINTER, beam_width=2, plane_spacing=5,
                              weights={**OFF, "part": 1.0, "util": 0.05, "connector": 1.0},
                              connector_radius=2.2, connector_length=4.6, min_wall=1.2,
                              connectors_required=False)
    problem = Problem(mesh, settings)
    root = Part.from_mesh(mesh, problem)
    tree = search_module.Tree({0: root}, [0], [])
    batch = evaluate_normal(root, np.array([1.0, 0.0, 0.0]), problem)
    tail = int(np.argmin(np.abs(batch.offsets - 110)))
    totals, values = objectives.score_batch(problem, tree, 0, batch,
                                            search_module._candidates(tree, 0, batch))
    cost = objectives.missing_connector_cost(problem)
    assert cost == pytest.approx(objectives.MISSING_CONNECTOR_PARTS / problem.theta0)
    assert values["connector"][tail] == cost
    child = search_module._cut(tree, 0, batch, tail, problem)
    assert child.scores["connector"] == cost
    assert child.score == pytest.approx(totals[tail])
    slab = int(np.argmin(np.abs(batch.offsets)))
    grandchild_batch = evaluate_normal(child.parts[child.largest_leaf()],
                                       np.array([1.0, 0.0, 0.0]), problem)
    target = child.largest_leaf()
    _, later = objectives.score_batch(problem, child, target, grandchild_batch,
                                      search_module._candidates(child, target, grandchild_batch))
    assert np.all(later["connector"][np.isfinite(later["connector"])] >= cost)
    assert values["connector"][slab] == 0.0


def test_each_section_without_a_connector_costs_its_own_missing_cost():
    """Counted, not a flag: with one section glued, a second must not come free (a thin housing
    at the peer's settings was cut into 8 parts with 12 glued sections instead of 4 parts)."""
    class Allowed:
        connectors_required = False
        thin_wall_joints = False
        theta0 = 4
    worst, missing = np.array([0.0, 12.0, 3.0, 0.0]), np.array([2, 0, 1, 0])
    none = np.zeros(4, int)
    cost = objectives.MISSING_CONNECTOR_PARTS / 4
    expected = [2 * cost, 12.0 - objectives.CONNECTOR_RATIO_LIMIT, cost, 0.0]
    # sampled components without a peg site and those too thin to sample cost alike
    assert objectives._connector_value(Allowed(), worst, missing, none, none).tolist() == expected
    assert objectives._connector_value(Allowed(), worst, none, missing, none).tolist() == expected
    # where keys will join the sampled ones (walls), they cost a tie-break, the others glue
    Allowed.thin_wall_joints = True
    keyed = objectives.KEYED_CONNECTOR_PARTS / 4
    value = objectives._connector_value(Allowed(), worst, missing, np.array([0, 0, 0, 1]), none)
    assert value.tolist() == pytest.approx([2 * keyed, 12.0 - objectives.CONNECTOR_RATIO_LIMIT,
                                            keyed, cost])
    assert keyed < cost / 5
    Allowed.connectors_required = True
    value = objectives._connector_value(Allowed(), worst, missing, none, none)
    assert np.isfinite(value).all()               # keyed walls are joined, not refused
    Allowed.thin_wall_joints = False
    value = objectives._connector_value(Allowed(), worst, missing, none, none)
    assert np.isinf(value[[0, 2]]).all() and value[3] == 0.0
    value = objectives._connector_value(Allowed(), worst, none, missing, none)
    assert np.isinf(value[[0, 2]]).all() and value[3] == 0.0
    # a sliver (a section piece too narrow for any joint) costs a part, more than glue; it is
    # refused where connectors are required
    slivers = np.array([0, 0, 1, 2])
    assert np.isinf(objectives._connector_value(Allowed(), worst, none, none, slivers)[2:]).all()
    Allowed.connectors_required = False
    value = objectives._connector_value(Allowed(), worst, none, none, slivers)
    sliver = objectives.SLIVER_PARTS / 4
    assert value.tolist() == pytest.approx([0.0, 12.0 - objectives.CONNECTOR_RATIO_LIMIT,
                                            sliver, 2 * sliver])
    assert sliver > cost


def test_avoided_faces_push_the_seam_elsewhere():
    """A bar whose middle 60 mm are marked 'avoid': the seam leaves them, though utilization
    would cut in the middle."""
    mesh = closed(box((300, 60, 60)).subdivide_to_size(8))
    plain, _ = only_cut(mesh, util=0.05, seam=0.1)
    assert abs(plain.offset) < 10
    centres = mesh.triangles_center
    from ChopperWorkbench.core.problem import AVOID_PENALTY
    marks = np.where(np.abs(centres[:, 0]) < 30, AVOID_PENALTY, np.nan)
    plan = search(mesh, SearchSettings(printer=PRINTER, beam_width=1, plane_spacing=5,
                                       weights={**OFF, "part": 1.0, "util": 0.05, "seam": 0.1},
                                       face_penalty=marks))
    (moved,) = plan.cuts
    assert abs(moved.normal[0]) > 0.9
    assert abs(moved.offset) >= 30


def test_structure_moves_the_cut_away_from_the_most_stressed_section():
    """A cantilever: a post with an arm; under its own weight the arm's root is the most
    stressed section. With gravity the cut through the arm moves away from the root."""
    post = box((40, 40, 180), (0, 0, 90))
    arm = box((260, 40, 40), (150, 0, 160))
    mesh = union(post, arm)
    weights = {"util": 0.05}
    plain = search(mesh, SearchSettings(printer=PRINTER, beam_width=1, plane_spacing=5,
                                        weights={**OFF, "part": 1.0, **weights}))
    loaded = search(mesh, SearchSettings(printer=PRINTER, beam_width=1, plane_spacing=5,
                                         weights={**OFF, "part": 1.0, **weights,
                                                  "structure": 1.0},
                                         upright=(0, 0, 1), youngs_modulus=3500.0))
    assert "structure" not in plain.objective        # not scored with its weight 0
    assert np.isfinite(loaded.objective["structure"]) and loaded.objective["structure"] >= 0

    def root_distance(plan):
        """How far from the arm's root (x = 20) the cuts that split the arm pass, at its axis."""
        distances = []
        for cut in plan.cuts:
            n = np.asarray(cut.normal)
            if abs(n[0]) > 0.5:
                x = (cut.offset - n[1] * 0 - n[2] * 160) / n[0]
                distances.append(abs(x - 20))
        return min(distances) if distances else np.inf
    assert root_distance(loaded) > root_distance(plain)


# ---- the formulas against hand-computed values --------------------------------------------

def test_part_and_utilization_formulas():
    class P:  # a stand-in problem with the numbers the formulas read
        theta0, printer_volume = 4, 1000.0
    leaves = objectives.Leaves(np.array([[1, 2, 1]]), np.array([[500.0, 1500.0, 100.0]]))
    b = objectives.Batch(None, None, None, leaves, np.array([0]))
    assert objectives.PartCount().batch(P, b)[0] == pytest.approx(4 / 4)
    # worst part: the 100 mm³ one: 1 - 100 / (1 × 1000)
    assert objectives.Utilization().batch(P, b)[0] == pytest.approx(0.9)


def test_a_part_that_fits_counts_once_per_separate_body():
    """An arch 270 mm high on a 200 mm printer: the one cut across its legs leaves the part below
    it two separate legs, two objects to print. f_part counts three, not the paper's two."""
    from ChopperWorkbench.core.part import lump_count
    legs = [box((20, 60, 250), (x, 0, 125)) for x in (-80, 80)]
    arch = union(*legs, box((180, 60, 20), (0, 0, 260)))
    assert lump_count(arch.vertices, arch.faces) == 1
    apart = closed(*legs)
    assert lump_count(apart.vertices, apart.faces) == 2
    plan = search(arch, SearchSettings(printer=PRINTER, beam_width=1, plane_spacing=5,
                                       weights={**OFF, "part": 1.0}))
    assert len(plan.cuts) == 1 and abs(plan.cuts[0].normal[2]) > 0.99
    assert plan.objective["part"] == pytest.approx(3 / 2)      # Θ0 = 2


def test_a_part_is_judged_for_support_on_its_cut_faces_too():
    """A dome cut off a ball, in the tilted box a search might fit it in: on any face of that
    box it rests on a point of its rim or its curved side, and a slicer must hold it up from the
    first layer; on its cut face it needs nothing. Part.support takes the better."""
    from types import SimpleNamespace
    from ChopperWorkbench.core import printpose
    from ChopperWorkbench.core.part import Part
    ball = trimesh.creation.icosphere(subdivisions=4, radius=50.0)
    dome = trimesh.intersections.slice_mesh_plane(ball, (0, 0, 1), (0, 0, 0), cap=True)
    tilt = trimesh.transformations.rotation_matrix(np.radians(35), (1, 0, 0))[:3, :3]
    frame = tilt.T                                   # rows: the box's axes
    extents = np.ptp(dome.vertices @ frame.T, axis=0)
    part = Part(dome, float(dome.volume), 1, frame, 0, extents, cell=(((0, 0, 1), 0.0, 1),))
    problem = SimpleNamespace(printer=(200.0, 200.0, 200.0), overhang_deg=40.0)
    tri = printpose.Triangles(dome.vertices, dome.faces)
    on_the_box = printpose.frame_support(tri, frame, extents, problem.printer, 40.0)
    assert on_the_box > 0.01 * dome.volume
    assert part.support(problem) < 1e-6 * dome.volume


def test_connector_ratio_of_a_square_section():
    """A 40 × 40 mm section sampled every 2 mm, with feasible sites only in its central
    10 × 10 mm: A = 1600, a = hull (8 × 8 = 64) + perimeter 32 × r + π r²."""
    spacing, r = 2.0, 5.0
    grid = np.arange(-19, 20, spacing)
    u, v = np.meshgrid(grid, grid, indexing="ij")
    points = np.column_stack([np.zeros(u.size), u.ravel(), v.ravel()])
    feasible = (np.abs(points[:, 1]) <= 5) & (np.abs(points[:, 2]) <= 5)
    ratio = objectives.component_ratio(points, feasible, spacing ** 2, r, np.array([1, 0, 0.0]))
    expected = 1600 / (10 * 10 + 40 * r + np.pi * r ** 2)   # sites span -5..5
    assert ratio == pytest.approx(expected, rel=1e-9)
    assert objectives.component_ratio(points, np.zeros(len(points), bool), 4.0, r,
                                      np.array([1, 0, 0.0])) == np.inf


def test_seam_cost_is_the_penalised_perimeter():
    """One straight cut of a 300 × 60 × 40 bar at x = 0, with uniform penalty 1: the seam is the
    section's perimeter, 200 mm; ε = 200 / d0."""
    from ChopperWorkbench.core.candidates import evaluate_normal
    from ChopperWorkbench.core.part import Part
    from ChopperWorkbench.core.problem import Problem
    mesh = closed(box((300, 60, 40)))
    marks = np.ones(len(mesh.faces))   # every face marked with penalty 1
    problem = Problem(mesh, SearchSettings(printer=PRINTER, weights={**OFF, "part": 1.0,
                                                                     "seam": 0.1},
                                           face_penalty=marks))
    part = Part.from_mesh(mesh, problem)
    batch = evaluate_normal(part, np.array([1.0, 0, 0]), problem)
    j = int(np.argmin(np.abs(batch.offsets)))
    assert batch.offsets[j] == pytest.approx(0.0)
    assert batch.seam[j] == pytest.approx(200.0, rel=1e-9)
    assert problem.d0 == pytest.approx(np.linalg.norm([300, 60, 40]), rel=1e-6)


def test_fragility_marks_planes_within_tau_of_a_face_behind_material():
    """A 100 × 100 × 10 mm slab, cut parallel to its faces: every plane through it leaves a
    plate thinner than τ (15 mm)."""
    from ChopperWorkbench.core.candidates import evaluate_normal
    from ChopperWorkbench.core.part import Part
    from ChopperWorkbench.core.problem import Problem
    mesh = closed(box((100, 100, 10)).subdivide_to_size(20))
    problem = Problem(mesh, SearchSettings(printer=(50.0, 50.0, 50.0), plane_spacing=1.0,
                                           weights={**OFF, "part": 1.0, "fragility": 1.0}))
    part = Part.from_mesh(mesh, problem)
    across = evaluate_normal(part, np.array([0, 0, 1.0]), problem)
    assert across.fragile.all()
    along = evaluate_normal(part, np.array([1.0, 0, 0]), problem)
    inner = np.abs(along.offsets) <= 50 - problem.fragility_tau
    assert not along.fragile[inner].any()
    assert along.fragile[~inner].all()     # within τ of the end faces: a thin end plate


def test_split_ratio_bounds_never_exceed_the_exact_ratios():
    """The cheap bound the search ranks by stays below what the sections then measure."""
    from ChopperWorkbench.core.search import _record
    rng = np.random.default_rng(3)
    normal = np.array([0.0, 0.0, 1.0])
    for trial in range(20):
        points = np.column_stack([rng.uniform(0, 60, 400), np.zeros(400), rng.uniform(0, 40, 400)])
        feasible = rng.random(400) < rng.uniform(0.05, 0.9)
        record = _record(np.array([0.0, 1.0, 0.0]), points, feasible, 4.0, 3.0)
        offsets = np.sort(rng.uniform(-5, 45, 30))
        clear = 4.2
        bounds = objectives._split_ratio_bounds(record, normal, offsets, clear)
        h = points @ normal
        for row, d in enumerate(offsets):
            for bound, side in zip(bounds, (h < d, h >= d)):
                exact = 0.0
                if side.any():
                    keep = feasible & side & (np.abs(h - d) >= clear)
                    exact = objectives.component_ratio(points[side], keep[side], 4.0, 3.0,
                                                       record.normal)
                assert bound[row] <= exact * (1 + 1e-12), (trial, row, bound[row], exact)


def test_a_cut_beside_another_cuts_line_on_an_earlier_section_costs_a_sliver():
    """Two sides of a cut (y = 0) chopped at nearly the same x leave a strip of the y = 0 section
    too narrow for any joint, between a piece of one side and a piece of the other (the corpus
    housing: cuts 0.87 mm apart, a 3.6 mm² section glued). The two halves here differ in length
    by 2 mm, so their candidate offsets along x lie 1.5 mm apart: the strip costs SLIVER_PARTS,
    in the batch and in the tree, where a cut 3.5 mm or more away costs nothing of the kind."""
    from ChopperWorkbench.core import search as search_module
    from ChopperWorkbench.core.candidates import evaluate_normal
    from ChopperWorkbench.core.part import Part
    from ChopperWorkbench.core.problem import Problem
    mesh = union(box((420, 30, 60), (0, -15, 0)), box((422, 30, 60), (1, 15, 0)))
    settings = SearchSettings(printer=PRINTER, beam_width=2, plane_spacing=5,
                              weights={**OFF, "part": 1.0, "connector": 1.0},
                              connector_radius=2.2, connector_length=4.6, min_wall=1.2,
                              connectors_required=False, thin_wall_joints=True)
    problem = Problem(mesh, settings)
    assert problem.sliver_width == pytest.approx(2.2)
    root = Part.from_mesh(mesh, problem)
    tree = search_module.Tree({0: root}, [0], [])
    x, y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])

    def cut(tree, target, normal, offset):
        batch = evaluate_normal(tree.parts[target], normal, problem)
        j = int(np.argmin(np.abs(batch.offsets - offset)))
        assert batch.offsets[j] == pytest.approx(offset)
        return search_module._cut(tree, target, batch, j, problem), batch

    halves, _ = cut(tree, 0, y, 0.0)
    front, back = sorted(halves.leaves, key=lambda i: halves.parts[i].mesh.centroid[1])
    sides, _ = cut(halves, front, x, 10.0)
    assert sides.state.slivers == 0
    batch = evaluate_normal(sides.parts[back], x, problem)
    _, values = objectives.score_batch(problem, sides, back, batch,
                                       search_module._candidates(sides, back, batch))
    sliver = objectives.SLIVER_PARTS / problem.theta0
    cost = dict(zip(np.round(batch.offsets, 6), values["connector"]))
    assert cost[8.5] - cost[3.5] == pytest.approx(sliver, abs=0.2 * sliver)
    for offset, slivers in ((8.5, 1), (3.5, 0), (13.5, 0)):
        grown, _ = cut(sides, back, x, offset)
        assert grown.state.slivers == slivers
        assert grown.scores["connector"] == pytest.approx(cost[offset])


def test_a_section_is_exact_where_a_plane_meets_faces_vertices_and_holes():
    """candidates.section_region against areas worked out by hand: a plate with a square hole
    on a stepped base, planes through the hole, on the step's face (material on one side only
    there: not a section), through the top's edge and corner, and against dV/dd of the
    volumes the candidates measure, on planes of every direction."""
    from ChopperWorkbench.core.candidates import _volumes_and_seams, section_region
    from ChopperWorkbench.core.part import Part
    from ChopperWorkbench.core.problem import Problem
    base = box((100, 60, 20), (0, 0, 10))
    top = box((50, 60, 20), (-25, 0, 30))
    hole = box((20, 20, 80), (20, 0, 0))
    mesh = closed(trimesh.boolean.difference([trimesh.boolean.union([base, top],
                                                                    engine="manifold"), hole],
                                             engine="manifold"))
    problem = Problem(mesh, SearchSettings(printer=PRINTER, weights={**OFF, "part": 1.0}))
    part = Part.from_mesh(mesh, problem)
    z, x = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    assert section_region(part, z, 10.0).area == pytest.approx(6000 - 400)
    assert section_region(part, z, 20.0).area == pytest.approx(50 * 60)   # the step's face
    assert section_region(part, z, 40.0).is_empty                         # the top face
    assert section_region(part, x, 20.0).area == pytest.approx(40 * 20)   # through the hole
    assert section_region(part, x, 0.0).area == pytest.approx(60 * 20)   # the top's end face
    assert section_region(part, x, 50.0).is_empty                         # the end face
    edge, corner = np.array([-1.0, 0, 1]) / np.sqrt(2), np.array([-1.0, -1, 1]) / np.sqrt(3)
    assert section_region(part, edge, 90 / np.sqrt(2)).area < 1e-6      # touches an edge
    assert section_region(part, corner, 120 / np.sqrt(3)).area < 1e-6   # touches a corner
    assert section_region(part, edge, 80 / np.sqrt(2)).area == pytest.approx(
        60 * 10 * np.sqrt(2))                                           # a corner cut off
    rng = np.random.default_rng(5)
    arrays = part.arrays()
    for normal in rng.normal(size=(12, 3)):
        normal /= np.linalg.norm(normal)
        heights = arrays.vertices @ normal
        for d in rng.uniform(heights.min() + 1, heights.max() - 1, 4):
            e = 1e-4
            volume, _, _ = _volumes_and_seams(part, normal, heights, np.array([d - e, d + e]),
                                              np.zeros(len(arrays.faces)))
            assert section_region(part, normal, d).area == pytest.approx(
                (volume[1] - volume[0]) / (2 * e), rel=1e-4, abs=1e-3)


def _tube_across(wall):
    """A 300 mm square tube, 100 mm across, with walls ``wall`` thick, searched with keys for
    the walls too thin for pegs: (problem, the one-part tree, the batch of planes along it)."""
    from ChopperWorkbench.core import search as search_module
    from ChopperWorkbench.core.candidates import evaluate_normal
    from ChopperWorkbench.core.part import Part
    from ChopperWorkbench.core.problem import Problem
    mesh = closed(trimesh.boolean.difference([box((300, 100, 100)),
                                              box((320, 100 - 2 * wall, 100 - 2 * wall))],
                                             engine="manifold"))
    settings = SearchSettings(printer=PRINTER, beam_width=2, plane_spacing=5,
                              weights={**OFF, "part": 1.0, "connector": 1.0},
                              connector_radius=2.2, connector_length=4.6, min_wall=1.2,
                              connectors_required=False, thin_wall_joints=True)
    problem = Problem(mesh, settings)
    tree = search_module.Tree({0: Part.from_mesh(mesh, problem)}, [0], [])
    return problem, tree, evaluate_normal(tree.parts[0], np.array([1.0, 0.0, 0.0]), problem)


@pytest.mark.parametrize("wall, keyed", [(3.0, True), (1.5, False)])
def test_a_plane_across_thin_walls_is_measured_from_its_exact_section(wall, keyed):
    """A square tube: every plane across it meets a ring too thin for any peg. Such planes are
    not sampled (on a shell the grid is most of the search's cost and misses the walls): the
    ring is a wall keys will join (3 mm) or, under the thinnest key's 2.2 mm, a section too
    thin for any joint (1.5 mm), costed from the exact section alone, in the batch and in the
    tree."""
    from ChopperWorkbench.core import search as search_module
    problem, tree, batch = _tube_across(wall)
    sections = batch.sections
    assert len(sections.points) == 0                      # no plane was sampled
    ring = 100 ** 2 - (100 - 2 * wall) ** 2
    for j in range(len(batch)):
        assert [p.area for p, _ in sections.walls[j]] == (pytest.approx([ring]) if keyed else [])
        # a straight tube's wall runs on behind every plane across it: a key fits anywhere
        # half the thinnest joint's width from its edges
        inner = 100 ** 2 - (100 - 2 * wall) ** 2 - 4 * (100 - wall) * problem.sliver_width
        assert [c.area for _, c in sections.walls[j]] == (pytest.approx([inner], rel=0.02)
                                                         if keyed else [])
        assert sections.missed[j] == (0 if keyed else 1)
    _, values = objectives.score_batch(problem, tree, 0, batch,
                                       search_module._candidates(tree, 0, batch))
    cost = (objectives.KEYED_CONNECTOR_PARTS if keyed
            else objectives.MISSING_CONNECTOR_PARTS) / problem.theta0
    assert values["connector"] == pytest.approx(cost)
    middle = int(np.argmin(np.abs(batch.offsets)))
    child = search_module._cut(tree, 0, batch, middle, problem)
    assert child.scores["connector"] == pytest.approx(cost)
    assert len(child.state.records) == (1 if keyed else 0)


def test_a_slanted_wall_strip_cut_off_its_floor_is_glued_not_keyed():
    """A vertical plane slanting across a tray (5 mm floor, 2 mm walls) meets one U-shaped
    section: the floor's band, keyable (the floor runs on behind the plane), and the walls'
    strips, 2.5 mm wide but leaving the wall within a groove's depth. The section is a wall for
    keys, and the strips are priced glued; once a later cut above the floor leaves only the
    strips, their record is glued too, not a wall keys will join (the open box's one glued
    section came from such a plane)."""
    from ChopperWorkbench.core import search as search_module
    from ChopperWorkbench.core.candidates import evaluate_normal
    from ChopperWorkbench.core.part import Part
    from ChopperWorkbench.core.problem import Problem
    tray = closed(trimesh.boolean.difference([box((300, 100, 100)),
                                              box((296, 96, 100), (0, 0, 5))],
                                             engine="manifold"))
    settings = SearchSettings(printer=PRINTER, beam_width=2, plane_spacing=5,
                              weights={**OFF, "part": 1.0, "connector": 1.0},
                              connector_radius=2.2, connector_length=4.6, min_wall=1.2,
                              sliver_width=2.2, key_depth=1.5,
                              connectors_required=False, thin_wall_joints=True)
    problem = Problem(tray, settings)
    tree = search_module.Tree({0: Part.from_mesh(tray, problem)}, [0], [])
    slant = np.array([0.8, 0.6, 0.0])
    batch = evaluate_normal(tree.parts[0], slant, problem)
    j = int(np.argmin(np.abs(batch.offsets)))
    [(shape, core)] = batch.sections.walls[j]
    floor = 5 * 96 / 0.8
    assert shape.area == pytest.approx(floor + 2 * 2.5 * 100, rel=0.01)
    # a key can be centred in the floor's band (eroded by 1.1 mm), not on the strips
    assert core.area == pytest.approx((5 - 2.2) * (96 / 0.8 - 2.2), rel=0.05)
    # the strips, wide enough to stand alone, are counted glued already: any later cut that
    # fits the parts to the printer would part them from the floor
    assert batch.sections.missed[j] == 1
    records, _ = search_module._next_records(tree, 0, batch, j, problem)
    [wall] = [r for r in records if r.key_core is not None]
    assert wall.joinable()
    (lower, upper), slivers = wall.split(np.array([0.0, 0.0, 1.0]), 0.0, 3.4, 2.2)
    assert slivers == 0 and upper.shape.area == pytest.approx(2 * 2.5 * 50, rel=0.05)
    assert lower.joinable() and not upper.joinable()
    worst, unsited, glued, _ = search_module.TreeState(records=(upper,)).connector_outside(None,
                                                                                           None)
    assert (unsited, glued) == (0, 1)
    assert search_module.TreeState(records=(lower,)).connector_outside(None, None)[1:3] == (1, 0)


@pytest.mark.parametrize("wall", [3.0, 1.5])
def test_walls_measured_when_a_plane_is_asked_are_those_of_the_whole_batch(wall):
    """The search measures a normal's sections at once and each thin plane's walls only when it
    reads that plane (with its nearest ones): every plane reads the same walls, their cores and
    the same counts of glued components (and the same samples elsewhere) as when the batch
    measured all of them."""
    from ChopperWorkbench.core import candidates
    problem, tree, whole = _tube_across(wall)
    part = tree.parts[0]
    slant = np.array([0.8, 0.6, 0.0])
    for normal, at_once in [(np.array([1.0, 0.0, 0.0]), whole),
                            (slant, candidates.evaluate_normal(part, slant, problem))]:
        lazy = candidates.evaluate_normal(part, normal, problem, sections=False)
        lazy.measure_sections(part, problem)
        # every plane is too thin for a peg, but planes through a vertex go to the grid
        assert len(lazy.sections.deferred) >= len(lazy) - 2
        for j in [len(lazy) // 2, 0, *range(len(lazy))]:      # in the search's order: any
            one = lazy.row(j, part, problem)
            expected = at_once.sections.walls[j]
            assert [a for p, c in one.sections.walls[0] for a in (p.area, c.area)] == \
                pytest.approx([a for p, c in expected for a in (p.area, c.area)])
            assert one.sections.missed[0] == at_once.sections.missed[j]
            assert len(one.sections.points) == np.count_nonzero(at_once.sections.index == j)
        assert not lazy.sections.deferred


def test_the_search_bound_counts_the_walls_of_earlier_cuts_and_stays_below_the_exact_cost():
    """After a cut across a 3 mm tube leaves a wall for keys, the cheap bound of every next cut
    of a half (no sections measured) already counts that wall, and never exceeds the cost the
    sections then measure, where the next cut may split the wall or leave it whole."""
    from ChopperWorkbench.core import search as search_module
    from ChopperWorkbench.core.candidates import evaluate_normal
    problem, tree, batch = _tube_across(3.0)
    child = search_module._cut(tree, 0, batch, int(np.argmin(np.abs(batch.offsets))), problem)
    keyed = objectives.KEYED_CONNECTOR_PARTS / problem.theta0
    for target in child.leaves:
        part = child.parts[target]
        for normal in (np.array([1.0, 0, 0]), np.array([0, 1.0, 0]),
                       np.array([1.0, 0, 1]) / np.sqrt(2)):
            bound_batch = evaluate_normal(part, normal, problem, sections=False)
            exact_batch = evaluate_normal(part, normal, problem)
            leaves = search_module._candidates(child, target, bound_batch)
            _, bound = objectives.score_batch(problem, child, target, bound_batch, leaves)
            _, exact = objectives.score_batch(problem, child, target, exact_batch, leaves)
            assert (bound["connector"] >= keyed * (1 - 1e-12)).all()    # the earlier wall
            assert (bound["connector"] <= exact["connector"] * (1 + 1e-12)).all()


def test_a_measured_candidate_scores_the_section_objectives_again_and_keeps_the_rest():
    """The search scores a measured candidate as the bound's settled part (the objectives that
    read no sections) plus the section objectives on its measured batch: that is its full
    exact score, on planes through a thick slab, a thin fin and both."""
    from ChopperWorkbench.core import search as search_module
    from ChopperWorkbench.core.candidates import evaluate_normal
    from ChopperWorkbench.core.part import Part
    from ChopperWorkbench.core.problem import Problem
    mesh = union(box((190, 50, 40)), box((60, 3, 30), (120, 0, 0)))
    settings = SearchSettings(printer=PRINTER, beam_width=2, plane_spacing=5,
                              weights=dict(objectives.DEFAULT_WEIGHTS), connector_radius=2.2,
                              connector_length=4.6, min_wall=1.2, connectors_required=False,
                              thin_wall_joints=True)
    problem = Problem(mesh, settings)
    assert {o.name for o in problem.objectives} >= {"symmetry", "seam", "connector", "util"}
    tree = search_module.Tree({0: Part.from_mesh(mesh, problem)}, [0], [])
    reading = [o for o in problem.objectives if o.uses_sections]
    compared = 0
    for normal in (np.array([1.0, 0, 0]), np.array([1.0, 0.3, 0.2]) / np.linalg.norm([1, .3, .2])):
        bound, _, settled = search_module.score_batch(
            problem, tree, 0, evaluate_normal(tree.parts[0], normal, problem, sections=False))
        measured = evaluate_normal(tree.parts[0], normal, problem)
        exact, _, settled_exact = search_module.score_batch(problem, tree, 0, measured)
        again, _, _ = search_module.score_batch(problem, tree, 0, measured, reading)
        alive = np.isfinite(exact)
        assert alive.sum() > 5 and (bound[alive] <= exact[alive] + 1e-12).all()
        assert settled[alive] == pytest.approx(settled_exact[alive], rel=1e-12)
        assert settled[alive] + again[alive] == pytest.approx(exact[alive], rel=1e-12)
        compared += alive.sum()
    assert compared > 20


def test_a_cut_that_leaves_a_part_as_many_printer_boxes_keeps_its_seam_estimate():
    """ε̂ (eq. 8): a part made smaller in Θ by a cut expects its future cuts to cost that cut's
    ε; a part the cut only shaved keeps its parent's estimate (the input's: its middle planes'
    ε), so shaving a corner makes no future cut cheaper. The batch's seam term and the grown
    tree's agree."""
    from ChopperWorkbench.core import search as search_module
    from ChopperWorkbench.core.candidates import evaluate_normal, middle_seam
    from ChopperWorkbench.core.part import Part
    from ChopperWorkbench.core.problem import Problem
    mesh = box((590, 60, 60))                      # Θ 3 on a 200 mm printer
    problem = Problem(mesh, SearchSettings(printer=PRINTER, plane_spacing=5,
                                           weights={**OFF, "part": 1.0, "seam": 0.1}))
    root = Part.from_mesh(mesh, problem)
    root.seam_estimate = middle_seam(root, problem)
    assert root.seam_estimate > 0
    tree = search_module.Tree({0: root}, [0], [])
    batch = evaluate_normal(root, np.array([1.0, 0, 0]), problem)
    _, values = objectives.score_batch(problem, tree, 0, batch,
                                       search_module._candidates(tree, 0, batch))
    for d, estimate in ((-290.0, root.seam_estimate), (-90.0, None)):
        j = int(np.argmin(np.abs(batch.offsets - d)))
        child = search_module._cut(tree, 0, batch, j, problem)
        above = child.parts[child.cuts[-1].above]
        assert above.theta == (3 if estimate is not None else 2)
        assert above.seam_estimate == pytest.approx(
            estimate if estimate is not None else batch.seam[j] / problem.d0)
        assert child.scores["seam"] == pytest.approx(values["seam"][j])


def test_section_rings_chain_the_same_in_a_closed_mesh_and_around_a_defect():
    """candidates._chain: segments keyed by the edges they start and end on form rings, each in
    order; where a defect leaves a chain open, the chain is still one ring, in order."""
    from ChopperWorkbench.core.candidates import _chain
    rng = np.random.default_rng(2)
    lengths = [5, 3, 12]
    keys = rng.permutation(sum(lengths)) + 100            # the edge each ring position starts on
    starts, ends, first = [], [], 0
    for n in lengths:
        ring = keys[first:first + n]
        starts += list(ring)
        ends += list(np.roll(ring, -1))
        first += n
    for open_chain in (False, True):
        start, end = np.array(starts), np.array(ends)
        if open_chain:
            end[4] = 999                                    # ring 0's last segment leads nowhere
        shuffle = rng.permutation(len(start))
        ring, rank = _chain(start[shuffle], end[shuffle])
        position = np.empty(len(start), int)
        position[shuffle] = np.arange(len(start))           # where each segment went
        for first, n in zip(np.cumsum([0] + lengths[:-1]), lengths):
            mine = position[first:first + n]
            assert len(set(ring[mine])) == 1 and (np.bincount(ring)[ring[mine[0]]] == n)
            order = mine[np.argsort(rank[mine])]
            # in ring order: each segment ends where the next starts (an open ring at its gap)
            following = np.roll(order, -1)
            joined = start[shuffle][following] == end[shuffle][order]
            assert joined.sum() >= n - 1
            assert joined.all() or open_chain
