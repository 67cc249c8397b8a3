"""The search core on synthetic meshes: no FreeCAD here."""

import glob
import os
import tempfile

import numpy as np
import pytest
import trimesh

from ChopperWorkbench.core import obb
from ChopperWorkbench.core.candidates import candidate_offsets, evaluate_normal, offsets_along
from ChopperWorkbench.core.normals import uniform_normals
from ChopperWorkbench.core.part import Part, cut_mesh, prepare_mesh
from ChopperWorkbench.core.plan import ABOVE, BELOW, Plan
from ChopperWorkbench.core.problem import Problem
from ChopperWorkbench.core.search import SearchSettings, default_start_method, search

# The objectives of the first issue only: part count and utilization.
BASIC = {"part": 1.0, "util": 0.05}


def closed(mesh):
    return prepare_mesh(mesh.vertices, mesh.faces)


def test_uniform_normals_are_129_distinct_unit_directions_without_antipodes():
    n = uniform_normals(3)
    assert n.shape == (129, 3)
    assert np.allclose(np.linalg.norm(n, axis=1), 1)
    dots = n @ n.T
    np.fill_diagonal(dots, 0)
    assert np.abs(dots).max() < 1 - 1e-6   # no repeats, no opposite pairs
    # together with their opposites they cover the sphere evenly: every direction is near one
    probe = np.random.default_rng(1).normal(size=(2000, 3))
    probe /= np.linalg.norm(probe, axis=1)[:, None]
    assert np.abs(probe @ n.T).max(axis=1).min() > np.cos(np.radians(12))


@pytest.mark.parametrize("extents, printer, expected", [
    ((100, 100, 100), (200, 200, 200), 1),
    ((450, 100, 100), (200, 200, 200), 3),
    ((250, 190, 100), (200, 300, 100), 1),    # turned: 250 along the printer's 300
    ((401, 401, 10), (200, 200, 200), 9),
    ((200, 200, 200), (200, 200, 200), 1),    # exactly the printer still fits
])
def test_theta_tiles_the_box_with_printer_volumes_in_the_best_orientation(extents, printer, expected):
    t, perm = obb.theta(np.array(extents, float), np.array(printer, float))
    assert t == expected
    sides = np.array(printer)[obb.AXIS_PERMUTATIONS[perm]]
    assert np.prod(np.maximum(np.ceil(np.array(extents) / sides - 1e-9), 1)) == expected


def test_batched_volumes_and_extents_match_real_cuts():
    mesh = closed(trimesh.creation.icosphere(3, radius=100))
    printer = np.array([80.0, 80.0, 80.0])
    problem = Problem(mesh, SearchSettings(printer=tuple(printer), plane_spacing=7.0,
                                           weights=BASIC))
    part = Part.from_mesh(mesh, problem)
    normal = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    batch = evaluate_normal(part, normal, problem)
    assert np.allclose(batch.volume.sum(axis=0), mesh.volume)
    for j in (0, 5, len(batch.offsets) // 2, len(batch.offsets) - 1):
        below, above = cut_mesh(mesh, normal, batch.offsets[j])
        assert batch.volume[0, j] == pytest.approx(below.volume, rel=1e-9)
        assert batch.volume[1, j] == pytest.approx(above.volume, rel=1e-9)
        for side, half in enumerate((below, above)):
            frame = batch.frames[batch.frame[side, j]]
            extents, _ = obb.extents_in_frame(half.vertices, frame)
            t, _ = obb.theta(extents, printer)
            assert t == batch.theta[side, j]


def test_offsets_are_evenly_spaced_strictly_inside_the_part():
    h = np.array([0.0, 23.0])
    d = offsets_along(h, 5.0)
    assert np.allclose(np.diff(d), 5.0)
    assert d.min() > 0 and d.max() < 23
    assert d.min() - 0 == pytest.approx(23 - d.max())


def test_offsets_include_the_cuts_that_leave_whole_printer_sizes():
    """Beside the grid, the planes a whole number of printer sizes (less FIT_SPARE) from either
    end: a 395 mm part on a 200 mm printer has a cut leaving two pieces that fit, which no
    offset of the 5 mm grid gives (195 leaves 200 above, 200 leaves 200 below: 4.8 mm wide)."""
    from ChopperWorkbench.core.candidates import FIT_SPARE
    heights = np.array([0.0, 395.0])
    grid = offsets_along(heights, 5.0)
    assert not ((grid > 195.0) & (grid < 200.0)).any()
    d = candidate_offsets(heights, 5.0, (200.0, 200.0, 150.0))
    assert np.all(np.diff(d) > 0) and d.min() > 0 and d.max() < 395
    assert set(grid) <= set(d)
    reach = {200.0 * (1 - FIT_SPARE), 150.0 * (1 - FIT_SPARE)}
    for size in reach:
        assert np.isclose(d, size).any() and np.isclose(d, 395 - size).any()
    assert np.isclose(d, 2 * 150.0 * (1 - FIT_SPARE)).any()
    assert len(d) == len(grid) + 6          # 200 and 150 from each end, and 300 from each end
    two = d[(d > 395 - 200) & (d < 200)]
    assert len(two) == 2


def test_a_bar_just_under_two_printer_lengths_chops_in_two():
    """395 mm on a 200 mm printer: two pieces (on the 5 mm grid alone the search had to make 3)."""
    bar = closed(trimesh.creation.box((395, 40, 40)))
    plan = search(bar, SearchSettings(printer=(200, 200, 200), beam_width=2, weights=BASIC))
    assert len(plan.leaves) == 2


def test_offsets_of_a_part_made_to_a_whole_number_of_printer_sizes():
    """600 mm on a 300 mm printer (and 599.5, 900): a plane FIT_SPARE short of a size from one
    end leaves more than the rest can take from the other; the middle of the window that can
    (at most a size on one side, the rest on the other) is tried: the even split for two."""
    for span, size, side in ((600.0, 300.0, 300.0), (599.5, 300.0, 299.75),
                             (900.0, 300.0, 300.0), (899.9, 300.0, 299.95)):
        d = candidate_offsets(np.array([0.0, span]), 40.0, (size, size, size))
        pieces = int(np.ceil(span / size - 1e-9))
        assert np.isclose(d, side).any() and np.isclose(d, span - side).any()
        assert span - side <= (pieces - 1) * size + 1e-9 and side <= size
    # away from whole numbers of sizes nothing changes: 395 on 200 (the test above)
    d = candidate_offsets(np.array([0.0, 395.0]), 5.0, (200.0, 200.0, 150.0))
    assert len(d) == len(offsets_along(np.array([0.0, 395.0]), 5.0)) + 6


def test_a_box_made_to_two_printer_lengths_chops_in_two_per_length():
    """Fuzz example 216: 141 × 600 × 376.3 mm on a 297 × 300 × 242 mm printer is four pieces of
    141 × 300 × 188.15 (600 exactly two of the 300 mm side). With only the planes FIT_SPARE short
    of a size the search cut corners off (one step at a time, 25 pieces and counting)."""
    box = closed(trimesh.creation.box((141, 600, 376.3)))
    plan = search(box, SearchSettings(printer=(297, 300, 242), beam_width=1, plane_spacing=40,
                                      weights=BASIC))
    assert len(plan.leaves) == 4


def test_a_part_that_fits_needs_no_cut():
    plan = search(closed(trimesh.creation.box((50, 60, 70))), SearchSettings(printer=(100, 100, 100),
                                                                          weights=BASIC))
    assert plan.cuts == [] and plan.leaves == [0]


def test_search_partitions_a_long_bar_into_fitting_parts():
    bar = closed(trimesh.creation.box((450, 60, 60)))
    steps = []
    plan = search(bar, SearchSettings(printer=(200, 200, 200), beam_width=2, plane_spacing=10,
                                 weights=BASIC),
                  progress=steps.append)
    assert len(plan.leaves) == 3 and len(plan.cuts) == 2
    assert plan.objective["part"] == pytest.approx(1.0)        # Σ Θ = 3 = Θ0
    assert [s.step for s in steps] == [0, 1, 2]           # 0: the quick plan
    # re-apply the plan to the mesh: every leaf fits and the volume is conserved
    parts = {0: bar}
    for cut in plan.cuts:
        parts[cut.below], parts[cut.above] = cut_mesh(parts[cut.part], cut.normal, cut.offset)
    total = 0.0
    for leaf in plan.leaves:
        extents, _ = obb.extents_in_frame(parts[leaf].vertices, plan.print_frames[leaf])
        assert obb.theta(extents, np.array([200.0] * 3))[0] == 1
        total += parts[leaf].volume
    assert total == pytest.approx(bar.volume, rel=1e-9)


@pytest.mark.parametrize("limit, hurry, stopped", [(1e-9, None, "time limit"),
                                                    (None, lambda: True, "asked")])
def test_a_search_cut_short_finishes_its_best_tree_into_a_complete_plan(limit, hurry, stopped):
    """Past the time limit (or asked to hurry, as by Ctrl-C) before its first step, the search
    keeps the quick plan it made first: every part still fits."""
    bar = closed(trimesh.creation.box((700, 60, 60)))
    widths = []
    plan = search(bar, SearchSettings(printer=(200, 200, 200), beam_width=4, plane_spacing=10,
                                      weights=BASIC, time_limit=limit),
                  progress=lambda p: widths.append(len(p.beam)), should_hurry=hurry)
    assert plan.stopped == stopped and Plan.from_dict(plan.to_dict()).stopped == stopped
    assert widths and set(widths) == {1}           # one tree from the first step on
    parts = {0: bar}
    for cut in plan.cuts:
        parts[cut.below], parts[cut.above] = cut_mesh(parts[cut.part], cut.normal, cut.offset)
    assert len(plan.leaves) >= 4
    for leaf in plan.leaves:
        extents, _ = obb.extents_in_frame(parts[leaf].vertices, plan.print_frames[leaf])
        assert obb.theta(extents, np.array([200.0] * 3))[0] == 1


def test_a_search_without_a_limit_is_not_cut_short():
    plan = search(closed(trimesh.creation.box((450, 60, 60))),
                  SearchSettings(printer=(200, 200, 200), beam_width=2, plane_spacing=10,
                                 weights=BASIC))
    assert plan.stopped == ""


def test_a_quick_complete_plan_comes_first_and_the_beam_may_only_improve_on_it():
    """Step 0 reports a complete plan (every part fits) before any beam step; the plan
    returned scores no worse, and says when the first complete plan was known."""
    from shapely.geometry import Polygon
    outline = Polygon([(0, 0), (500, 0), (500, 60), (60, 60), (60, 400), (0, 400)])
    l_shape = closed(trimesh.creation.extrude_polygon(outline, 60.0))
    seen = []
    plan = search(l_shape, SearchSettings(printer=(200, 200, 200), beam_width=2,
                                          plane_spacing=10, weights=BASIC),
                  progress=seen.append)
    assert seen[0].step == 0 and [p.step for p in seen[1:]] == list(range(1, len(seen)))
    quick_score, parts, fitting = seen[0].beam[0]
    assert parts == fitting >= 4
    assert plan.objective["total"] <= quick_score + 1e-12
    assert 0 < plan.first_plan_s <= seen[0].elapsed_s + 1e-6


def test_utilization_prefers_large_parts():
    """A 300 mm bar for a 200 mm printer: any cut gives two fitting parts; the utilization term
    makes the worst part as large as it can be, so the cut lands near the middle."""
    bar = closed(trimesh.creation.box((300, 40, 40)))
    plan = search(bar, SearchSettings(printer=(200, 200, 200), beam_width=1, plane_spacing=5,
                                                weights=BASIC))
    (cut,) = plan.cuts
    assert abs(cut.offset * cut.normal[0]) < 10 and abs(cut.normal[0]) > 0.99


def test_plan_round_trips_through_json_and_gives_paths():
    bar = closed(trimesh.creation.box((450, 60, 60)))
    plan = search(bar, SearchSettings(printer=(200, 200, 200), beam_width=1, plane_spacing=10,
                                                weights=BASIC))
    again = Plan.from_dict(plan.to_dict())
    assert again.to_dict() == plan.to_dict()
    for leaf in plan.leaves:
        path = plan.path(leaf)
        assert path and all(side in (BELOW, ABOVE) for _, side in path)


def test_open_mesh_is_refused_with_a_reason():
    box = trimesh.creation.box((10, 10, 10))
    with pytest.raises(ValueError, match="not closed"):
        prepare_mesh(box.vertices, box.faces[:-1])


def test_core_never_imports_freecad():
    import subprocess
    import sys
    code = ("import sys, ChopperWorkbench.core.search, ChopperWorkbench.core.objectives;"
            "assert 'FreeCAD' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("model", ["dumbbell", "cow-like"])
def test_lazy_sections_give_the_same_plan_as_measuring_every_normal(model, monkeypatch):
    """The search measures cross-sections only for normals whose lower bound can still reach the
    beam; with the workers measuring every normal in full, the plan is the same."""
    from ChopperWorkbench.core import search as search_module
    from ChopperWorkbench.core.connectors import ConnectorSettings
    from ChopperWorkbench.core.objectives import default_weights
    if model == "dumbbell":    # a neck too thin for a connector beside two thick ends
        parts = [trimesh.creation.box((150, 80, 80)), trimesh.creation.cylinder(6, 200),
                 trimesh.creation.box((150, 80, 80))]
        parts[0].apply_translation((0, 0, -170))
        parts[2].apply_translation((0, 0, 170))
        mesh = trimesh.boolean.union(parts, engine="manifold")
    else:
        mesh = trimesh.creation.capsule(450, 60, count=[24, 24])
        mesh.apply_transform(trimesh.transformations.rotation_matrix(0.4, (1, 1, 0)))
    mesh = prepare_mesh(mesh.vertices, mesh.faces)
    # On the dumbbell, glue in the neck (half a part at weight 1) costs more than the extra
    # part of cutting both ends off at weight 3: two cuts, the second bounded by the first.
    # (Pegs only: keys would join the neck at a twentieth of a part.)
    weights = dict(default_weights(True), connector=3.0 if model == "dumbbell" else 1.0)
    settings = SearchSettings(printer=(200, 200, 200), beam_width=3, plane_spacing=10,
                              normal_count=25, workers=1, weights=weights,
                              **ConnectorSettings("pentagon", radius=5,
                                                  min_radius=5).search_room())
    from ChopperWorkbench.core.candidates import CandidateBatch
    row, rows, seen = CandidateBatch.row, [], []

    def counted(batch, j, part, problem):
        rows.append(j)
        return row(batch, j, part, problem)

    monkeypatch.setattr(CandidateBatch, "row", counted)
    lazy = search(mesh, settings, progress=lambda p: seen.append(p.candidates))
    if model == "cow-like":      # every section takes connectors: the bounds are tight
        assert len(rows) < 0.05 * seen[-1]      # few candidates measured with their sections
    full = search_module.evaluate_normal
    monkeypatch.setattr(search_module, "evaluate_normal",
                        lambda part, normal, problem, sections=True: full(part, normal, problem))
    eager = search(mesh, settings)
    assert lazy.to_dict() == eager.to_dict()
    assert len(lazy.cuts) >= 2


def test_worker_processes_give_the_plan_of_one_process():
    """With two workers, parts are scored and grown in worker processes, forked for each step
    or spawned once (the problem pickled to them, each step read from a file), and the grown
    trees come back pickled as their new parts: the plan is the one a single process finds."""
    from ChopperWorkbench.core.connectors import ConnectorSettings
    from ChopperWorkbench.core.objectives import default_weights
    mesh = trimesh.creation.capsule(450, 60, count=[24, 24])
    mesh.apply_transform(trimesh.transformations.rotation_matrix(0.4, (1, 1, 0)))
    mesh = prepare_mesh(mesh.vertices, mesh.faces)
    # fork only where it is the default: Python 3.12+ warns that forking with threads may
    # deadlock, and spawn must give the same plan there
    runs = [(1, None), (2, "spawn")] + ([(2, "fork")] if default_start_method() == "fork" else [])
    plans = [search(mesh, SearchSettings(printer=(200, 200, 200), beam_width=3, plane_spacing=10,
                                         normal_count=25, workers=workers, start_method=method,
                                         weights=default_weights(True),
                                         **ConnectorSettings(radius=5, min_radius=5).search_room()))
             for workers, method in runs]
    assert len(plans[0].cuts) >= 2
    assert all(plan.to_dict() == plans[0].to_dict() for plan in plans[1:])
    assert not glob.glob(os.path.join(tempfile.gettempdir(), "chopper-step-*"))   # removed
