"""Mesh repair, cutting a Plan with manifold3d, and writing the pieces: no FreeCAD here."""

import itertools
import time

import numpy as np
import pytest
import manifold3d
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import coil, flat_sheet
from ChopperWorkbench.cad import writers
from ChopperWorkbench.core import crossings, meshcut, surface
from ChopperWorkbench.core.joints import Prism
from ChopperWorkbench.core.plan import Cut, Plan


def open_scan(holes=((0.0, 0.0, -1.0, 0.08), (0.8, 0.0, 0.5, 0.02), (0.0, -0.7, 0.6, 0.015))):
    """A scan-like surface, as a scanner leaves it: a lumpy closed body of 20,480 triangles
    (radius 40-60 mm) with holes where it was not seen, each (direction x, y, z, size) a cap of
    size / 2 of the surface cut away around that direction (the first, at the bottom, like the Stanford bunny's base)."""
    sphere = trimesh.creation.icosphere(5)
    u = sphere.vertices
    radius = 50 + 6 * np.sin(3 * u[:, 0]) * np.cos(2 * u[:, 1]) + 4 * np.sin(5 * u[:, 2])
    centres = sphere.triangles_center / np.linalg.norm(sphere.triangles_center, axis=1)[:, None]
    keep = np.ones(len(sphere.faces), bool)
    for *direction, size in holes:
        direction = np.asarray(direction) / np.linalg.norm(direction)
        keep &= centres @ direction < 1 - size
    return trimesh.Trimesh(u * radius[:, None], sphere.faces[keep], process=False)


def open_bodies():
    """Two overlapping open bodies in one file, as some downloaded models are: a lumpy ball with
    a hole, and a ring through its side (a handle), open where it was cut off."""
    body = open_scan(holes=((0.0, 0.0, 1.0, 0.03),))
    handle = trimesh.creation.torus(30, 8, major_sections=48, minor_sections=16)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    handle.apply_translation((55, 0, 0))
    handle = trimesh.Trimesh(handle.vertices, handle.faces[handle.triangles_center[:, 0] < 80])
    return trimesh.util.concatenate([body, handle])


def box(extents=(40.0, 30.0, 20.0), centre=(0.0, 0.0, 0.0)):
    mesh = trimesh.creation.box(extents)
    mesh.apply_translation(centre)
    return mesh


def assert_solid(mesh):
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0


# ---------------------------------------------------------------------------------------------
# repair

def test_repair_closes_a_box_with_a_missing_side_exactly():
    whole = box()
    top = whole.face_normals[:, 2] > 0.5        # the two triangles of the +z side
    open_box = trimesh.Trimesh(whole.vertices, whole.faces[~top], process=False)
    assert not open_box.is_watertight
    mesh, changes = meshcut.repair(open_box)
    assert_solid(mesh)
    assert mesh.volume == pytest.approx(whole.volume, rel=1e-9)
    assert len(mesh.faces) == len(whole.faces)   # the square is two triangles again
    assert any("filled 1 hole" in c for c in changes), changes


def test_repair_leaves_a_closed_mesh_alone():
    mesh, changes = meshcut.repair(box())
    assert_solid(mesh)
    assert changes == []


def test_repair_turns_an_inside_out_mesh_outwards():
    inside_out = box()
    inside_out.invert()
    mesh, changes = meshcut.repair(inside_out)
    assert_solid(mesh)
    assert mesh.volume == pytest.approx(box().volume, rel=1e-12)
    assert any("fixed normals" in c for c in changes), changes
    # two triangles wound against the rest: the majority decides, only those two turn
    mixed = box()
    faces = mixed.faces.copy()
    faces[[3, 7]] = faces[[3, 7], ::-1]
    mesh, changes = meshcut.repair(trimesh.Trimesh(mixed.vertices, faces, process=False))
    assert_solid(mesh)
    assert "fixed normals (2 faces reversed)" in changes


def test_repair_removes_duplicate_and_degenerate_faces():
    whole = box()
    faces = np.vstack([whole.faces, whole.faces[:3], [[0, 0, 1]]])   # 3 copies, 1 degenerate
    mesh, changes = meshcut.repair(trimesh.Trimesh(whole.vertices, faces, process=False))
    assert_solid(mesh)
    assert len(mesh.faces) == len(whole.faces)
    assert mesh.volume == pytest.approx(whole.volume, rel=1e-12)
    assert "removed 3 duplicate faces" in changes and "removed 1 degenerate face" in changes


def test_repair_merges_split_vertices():
    soup = box()
    soup = trimesh.Trimesh(soup.triangles.reshape(-1, 3), np.arange(36).reshape(-1, 3),
                           process=False)   # every triangle with its own corners
    mesh, changes = meshcut.repair(soup)
    assert_solid(mesh)
    assert len(mesh.vertices) == 8
    assert "merged 28 duplicate vertices" in changes


def test_repair_drops_a_back_to_back_pair_joining_two_touching_boxes():
    # Two boxes sharing the square x = 0, the right one the mirror image of the left: each brings
    # its own copy of the same two triangles there, wound opposite ways.
    left = box((20, 30, 20), (-10, 0, 0))
    right = left.copy().apply_transform(np.diag([-1.0, 1.0, 1.0, 1.0]))   # trimesh rewinds it
    mesh, changes = meshcut.repair(trimesh.util.concatenate([left, right]))
    assert_solid(mesh)
    assert mesh.volume == pytest.approx(40 * 30 * 20, rel=1e-12)
    assert len(mesh.split(only_watertight=False)) == 1
    assert any("back-to-back" in c for c in changes), changes


def test_repair_unites_overlapping_bodies_and_keeps_voids():
    a, b = box((20, 20, 20), (0, 0, 0)), box((20, 20, 20), (10, 0, 0))
    mesh, changes = meshcut.repair(trimesh.util.concatenate([a, b]))
    assert_solid(mesh)
    assert mesh.volume == pytest.approx(30 * 20 * 20, rel=1e-9)
    assert any("united 2 overlapping bodies into 1" in c for c in changes), changes
    # a hollow box: the inner shell wound inwards is a void and stays one
    void = box((10, 10, 10))
    void.invert()
    hollow, changes = meshcut.repair(trimesh.util.concatenate([box(), void]))
    assert_solid(hollow)
    assert hollow.volume == pytest.approx(box().volume - 1000, rel=1e-12)
    assert changes == []


def test_repair_resolves_a_surface_passing_through_itself():
    """One surface whose turns overlap (conftest.coil): its faces bound the overlap twice, and
    manifold3d's booleans, which assume they bound one region, measure a check inside the
    overlap at minus its volume. Repaired, the mesh bounds what the surface encloses: a point
    is inside it exactly where the coil's winding number is at least 1."""
    source = coil()
    assert source.is_watertight and len(source.split(only_watertight=False)) == 1
    assert len(crossings.crossing_pairs(source.vertices, source.faces)) > 100
    mesh, changes = meshcut.repair(source)
    assert_solid(mesh)
    assert len(crossings.crossing_pairs(mesh.vertices, mesh.faces)) == 0
    (change,) = changes
    assert change.startswith("resolved the surface passing through itself (")
    assert "kept the outer surface" in change
    # points around the overlap (the first 0.4 turn) and elsewhere on the coil
    rng = np.random.default_rng(7)
    low, high = source.bounds
    points = rng.uniform(low, high, (4000, 3))
    before = np.array([surface.winding_number(p[None], source.triangles)[0] for p in points])
    after = np.array([surface.winding_number(p[None], mesh.triangles)[0] for p in points])
    assert np.abs(after - np.round(after)).max() < 1e-6 and set(np.round(after)) <= {0, 1}
    assert ((before > 0.5) == (after > 0.5)).all()
    assert (before > 1.5).sum() > 20                # some points were in the overlap
    assert mesh.volume < source.volume - 300        # the overlap, counted twice before, is once
    # a check inside the overlap: on the source it reads minus its volume, which must fail;
    # repaired, nothing of it is outside
    angle = 0.2 * 2 * np.pi
    r, z = 30 + 3 * (angle / (2 * np.pi) + 0.5), 5 * (angle / (2 * np.pi) + 0.5)
    place = np.eye(4)
    place[:3, 3] = (r * np.cos(angle), r * np.sin(angle), z)
    check = [(Prism(5, 2.0, -1.0, 1.0), place)]
    with pytest.raises(RuntimeError, match="does not bound a single region"):
        meshcut.join(source, [], [], check)
    (outside, total), = meshcut.join(mesh, [], [], check)[1]
    assert outside == pytest.approx(0.0, abs=1e-9 * total)
    # the same coil as a void (wound inwards) inside a block: the block less the solid coil
    void = source.copy()
    void.apply_translation(-source.bounds.mean(axis=0))
    void.invert()
    block = box((150.0, 150.0, 60.0))
    hollow, _ = meshcut.repair(trimesh.util.concatenate([block, void]))
    assert_solid(hollow)
    assert hollow.volume == pytest.approx(block.volume - mesh.volume, rel=1e-9)


@settings(max_examples=12, deadline=None, derandomize=True, database=None)
@given(turns=st.floats(1.05, 1.9), radius=st.floats(15.0, 60.0), wire=st.floats(3.0, 16.0),
       rise=st.floats(0.05, 0.9), spread=st.floats(0.05, 0.9), sides=st.integers(3, 12),
       steps=st.integers(40, 160), tilt=st.floats(0.0, 3.0))
def test_any_coil_passing_through_itself_is_resolved(turns, radius, wire, rise, spread, sides,
                                                     steps, tilt):
    """Coils of every shape whose turns overlap (each turn is ``rise`` and ``spread`` of the
    profile's inradius from the last), turned so that no coordinate is round: each repaired
    into a closed solid that holds a point exactly where the coil's winding number is at least
    1, with nothing crossing any more."""
    import shapely
    inradius = wire / 2 * np.cos(np.pi / sides)
    t = np.linspace(0.0, 2 * np.pi * turns, steps)
    r = radius + spread * inradius * t / (2 * np.pi)
    path = np.column_stack([r * np.cos(t), r * np.sin(t), rise * inradius * t / (2 * np.pi)])
    corners = np.arange(sides) * 2 * np.pi / sides
    profile = np.column_stack([np.cos(corners), np.sin(corners)]) * wire / 2
    source = trimesh.creation.sweep_polygon(shapely.Polygon(profile), path)
    source.apply_transform(trimesh.transformations.rotation_matrix(tilt, (0.3, -1.0, 0.6)))
    mesh, changes = meshcut.repair(source)
    assert_solid(mesh)
    assert len(crossings.crossing_pairs(mesh.vertices, mesh.faces)) == 0
    assert any("passing through itself" in c for c in changes), changes
    points = np.random.default_rng(1).uniform(*source.bounds, (600, 3))
    before = np.array([surface.winding_number(p[None], source.triangles)[0] for p in points])
    after = np.array([surface.winding_number(p[None], mesh.triangles)[0] for p in points])
    assert ((before > 0.5) == (after > 0.5)).all()
    assert mesh.volume < source.volume


def test_crossing_pairs_are_exact_on_flat_regions():
    """Neighbours on a flat region (a subdivided box: four coplanar triangles for each, in a
    tilted frame, so that no coordinate is round) are not crossings; the double-precision sign
    of their orientation is noise there. A fold of the surface through a face is."""
    mesh = box((40.0, 30.0, 20.0)).subdivide().subdivide()
    mesh.apply_transform(trimesh.transformations.rotation_matrix(0.7, (1.0, 2.0, 3.0)))
    assert len(crossings.crossing_pairs(mesh.vertices, mesh.faces)) == 0
    repaired, changes = meshcut.repair(mesh)
    assert changes == [] and len(repaired.faces) == len(mesh.faces)
    # two triangles crossing like an X, and two only touching at a corner
    vertices = np.array([(0, 0, 0), (10, 0, 0), (0, 10, 0), (2, 2, -5), (3, 3, 5), (4, 1, 5),
                         (10, 0, 0), (12, 0, 5), (12, 5, 5)], float)
    faces = np.array([(0, 1, 2), (3, 4, 5), (6, 7, 8)])
    assert crossings.crossing_pairs(vertices, faces).tolist() == [[0, 1]]


def test_repair_splits_a_non_manifold_edge():
    # Two boxes touching along one edge: that edge has four triangles; each box keeps its two
    # (they bound its wedge of material), and the boxes become two closed bodies.
    a, b = box((10, 10, 10), (5, 5, 0)), box((10, 10, 10), (-5, -5, 0))
    mesh, changes = meshcut.repair(trimesh.util.concatenate([a, b]))
    assert_solid(mesh)
    assert sorted(body.volume for body in mesh.split(only_watertight=True)) == pytest.approx(
        [1000, 1000], rel=1e-12)
    assert any("split 1 non-manifold edge" in c for c in changes), changes
    # a fin on a box's edge bounds nothing: it goes
    fin = trimesh.Trimesh([(0, 0, -5), (0, 0, 5), (-8, -3, 0)], [(0, 1, 2)], process=False)
    mesh, changes = meshcut.repair(trimesh.util.concatenate([a, fin]))
    assert_solid(mesh)
    assert mesh.volume == pytest.approx(1000, rel=1e-12)
    assert any("removed 1 loose flat sheet" in c for c in changes), changes


def test_repair_rejects_an_open_surface_with_a_huge_hole():
    sphere = trimesh.creation.icosphere(3, radius=20)
    bowl = trimesh.Trimesh(sphere.vertices, sphere.faces[sphere.triangles_center[:, 2] > 0])
    with pytest.raises(ValueError, match="open surface"):
        meshcut.repair(bowl)


def test_repair_closes_an_open_scan():
    bunny = open_scan()
    assert not bunny.is_watertight
    start = time.perf_counter()
    mesh, changes = meshcut.repair(bunny)
    assert time.perf_counter() - start < 15
    assert_solid(mesh)
    assert len(bunny.faces) < len(mesh.faces) < 1.05 * len(bunny.faces)
    assert 0.3 < mesh.volume / mesh.convex_hull.volume < 1
    assert any(c.startswith("filled") for c in changes), changes


def test_repair_rejects_a_flat_sheet(tmp_path):
    with pytest.raises(ValueError, match="flat sheet"):
        meshcut.repair(trimesh.load(flat_sheet(tmp_path / "sheet.obj"), force="mesh"))


def test_open_multi_body_models_are_repaired_into_one_solid():
    mesh, changes = meshcut.repair(open_bodies())
    assert_solid(mesh)
    assert len(mesh.split(only_watertight=False)) == 1
    assert any(c.startswith("filled") for c in changes)
    assert any(c.startswith("united") for c in changes)


# ---------------------------------------------------------------------------------------------
# cut_pieces

def two_cut_plan():
    """Part 0 by x = 0 into 1 (x ≤ 0) and 2; part 2 by y = 0 into 3 (y ≤ 0) and 4."""
    return Plan([Cut(0, (1.0, 0.0, 0.0), 0.0, 1, 2), Cut(2, (0.0, 1.0, 0.0), 0.0, 3, 4)],
                [1, 3, 4])


def test_cut_pieces_of_a_box():
    solid = box((40, 30, 20), (5, 3, 0))      # x in [-15, 25], y in [-12, 18]
    pieces = meshcut.cut_pieces(solid, two_cut_plan())
    assert set(pieces) == {1, 3, 4}
    for piece in pieces.values():
        assert_solid(piece)
    expected = {1: 15 * 30 * 20, 3: 25 * 12 * 20, 4: 25 * 18 * 20}
    for leaf, volume in expected.items():
        assert pieces[leaf].volume == pytest.approx(volume, rel=1e-12)
    assert pieces[1].bounds[1, 0] == pytest.approx(0, abs=1e-12)
    assert pieces[3].bounds[1, 1] == pytest.approx(0, abs=1e-12)
    solids = {leaf: meshcut.to_manifold(p) for leaf, p in pieces.items()}
    for a, b in itertools.combinations(solids, 2):
        assert abs((solids[a] ^ solids[b]).volume()) < 1e-9 * solid.volume
    union = manifold3d.Manifold.batch_boolean(list(solids.values()), manifold3d.OpType.Add)
    assert union.volume() == pytest.approx(solid.volume, rel=1e-12)


def test_cut_pieces_of_a_repaired_scan_keep_the_volume_to_double_precision():
    bunny, _ = meshcut.repair(open_scan())
    bunny.apply_scale(3.7)      # coordinates that are not round numbers
    c = bunny.bounds.mean(axis=0)
    slant = np.array([0.3, 0.9, 0.1]) / np.linalg.norm([0.3, 0.9, 0.1])
    plan = Plan([Cut(0, (1.0, 0.0, 0.0), c[0], 1, 2), Cut(1, (0.0, 1.0, 0.0), c[1], 3, 4),
                 Cut(2, tuple(slant), float(slant @ c), 5, 6)], [3, 4, 5, 6])
    pieces = meshcut.cut_pieces(bunny, plan)
    for piece in pieces.values():
        assert_solid(piece)
    total = sum(p.volume for p in pieces.values())
    assert total == pytest.approx(bunny.volume, rel=1e-9)


def test_cut_pieces_names_an_empty_leaf():
    plan = Plan([Cut(0, (1.0, 0.0, 0.0), 100.0, 1, 2)], [1, 2])   # misses the box
    with pytest.raises(RuntimeError, match="piece 2"):
        meshcut.cut_pieces(box(), plan)


# ---------------------------------------------------------------------------------------------
# files

def test_3mf_round_trip(tmp_path):
    pieces = meshcut.cut_pieces(box((40, 30, 20), (5, 3, 0)), two_cut_plan())
    named = {f"piece {leaf}": mesh for leaf, mesh in pieces.items()}
    path = tmp_path / "pieces.3mf"
    writers.write_3mf(path, named)
    back = meshcut.read_3mf(path)
    assert set(back) == set(named)
    for name, mesh in named.items():
        assert back[name].is_watertight
        assert back[name].volume == pytest.approx(mesh.volume, rel=1e-12)
        assert np.array_equal(back[name].vertices, mesh.vertices)
    try:
        import lxml  # noqa: F401  trimesh reads 3MF only with lxml
    except ImportError:
        return
    scene = trimesh.load(path)
    assert sum(g.volume for g in scene.geometry.values()) == \
        pytest.approx(sum(m.volume for m in named.values()), rel=1e-12)


def test_stl_written_reads_back(tmp_path):
    path = tmp_path / "box.stl"
    writers.write_stl(path, box())
    back = trimesh.load(path)
    assert back.is_watertight
    assert back.volume == pytest.approx(box().volume, rel=1e-6)   # STL is float32
