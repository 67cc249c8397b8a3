"""core.fields: inside voxels, the distance field, first-hit ray distances and ambient occlusion."""

import numpy as np
import pytest
import trimesh
from shapely.geometry import Polygon

from ChopperWorkbench.core.fields import (DistanceField, ambient_occlusion, first_hit_distance,
                                          has_fast_rays, inside_voxels)


def _slow_rays(mesh):
    """The same mesh with trimesh's rtree caster forced, as when embreex is not installed."""
    copy = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=False)
    copy.ray = trimesh.ray.ray_triangle.RayMeshIntersector(copy)
    return copy


def _engines(mesh):
    """The mesh as given (Embree if available) and with the fallback casters."""
    return [mesh, _slow_rays(mesh)] if has_fast_rays(mesh) else [mesh]


def _centre_index(origin, pitch, point):
    return tuple(np.round((np.asarray(point, float) - origin) / pitch).astype(int))


def test_inside_voxels_sphere_volume():
    r = 20.0
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=r)
    mask, origin, pitch = inside_voxels(sphere, 1.0)
    assert mask.dtype == bool and pitch == 1.0
    assert abs(mask.sum() * pitch ** 3 / (4 / 3 * np.pi * r ** 3) - 1) < 0.03
    # Padded by two voxels: the outer two layers are empty.
    assert not mask[:2].any() and not mask[-2:].any()
    assert mask[_centre_index(origin, pitch, (0, 0, 0))]


def test_inside_voxels_annulus_hole_is_outside():
    ring = trimesh.creation.annulus(r_min=10, r_max=20, height=10)
    mask, origin, pitch = inside_voxels(ring, 0.5)
    i, j, k = _centre_index(origin, pitch, (0, 0, 0))
    assert not mask[i, j].any()                        # the whole column through the hole
    assert mask[_centre_index(origin, pitch, (15, 0, 0))]
    assert mask[_centre_index(origin, pitch, (0, -15, 2))]
    assert mask[_centre_index(origin, pitch, (-12, 0, 4.5))]
    assert not mask[_centre_index(origin, pitch, (-12, 0, 5.5))]   # above the ring
    assert abs(mask.sum() * pitch ** 3 / ring.volume - 1) < 0.03


def test_inside_voxels_grid_aligned_box_has_no_streaks():
    # Vertices and faces exactly on grid lines and planes: the jitter must keep the fill clean.
    box = trimesh.creation.box(extents=(20, 20, 20))
    mask, _, _ = inside_voxels(box, 1.0)
    assert mask.sum() == 20 ** 3
    filled = np.argwhere(mask)
    low, high = filled.min(axis=0), filled.max(axis=0) + 1
    assert mask[low[0]:high[0], low[1]:high[1], low[2]:high[2]].all()


def test_distance_field_cube():
    cube = trimesh.creation.box(extents=(100, 100, 100))
    field = DistanceField.from_mesh(cube)
    assert field.pitch == pytest.approx(100 / 160, rel=0.01)
    tolerance = 1.5 * field.pitch
    depth = field.distance([[0, 0, 0], [40, 0, 0], [3, -40, 7], [-20, 15, -40.3]])
    assert depth == pytest.approx([50, 10, 10, 9.7], abs=tolerance)
    outside = field.distance([[51, 0, 0], [0, 0, -55], [70, 70, 70], [500, 0, 0]])
    assert np.all(outside <= 0)
    assert field.distance([0, 0, 0]).shape == (1,)


def test_distance_field_explicit_pitch_and_hole():
    ring = trimesh.creation.annulus(r_min=10, r_max=20, height=10)
    field = DistanceField.from_mesh(ring, pitch=0.5)
    assert field.pitch == 0.5
    # The middle of the ring's wall is 5 mm from the top, bottom and both cylinders.
    assert field.distance([[15, 0, 0], [0, 15, 0]]) == pytest.approx([5, 5], abs=0.75)
    assert field.distance([[0, 0, 0]])[0] <= 0


@pytest.mark.parametrize("slow", [False, True])
def test_first_hit_distance_box(slow):
    box = trimesh.creation.box(extents=(100, 60, 40))
    if slow:
        box = _slow_rays(box)
    assert first_hit_distance(box, [[0, 0, 0]], [1, 0, 0])[0] == pytest.approx(50)
    assert first_hit_distance(box, [[0, 0, 0]], [[0, 0, -2]])[0] == pytest.approx(20)
    # Outside, pointing away: escapes. Pointing back: meets the near face.
    far = first_hit_distance(box, [[80, 0, 0], [80, 0, 0]], [[1, 0, 0], [-1, 0, 0]])
    assert np.isinf(far[0]) and far[1] == pytest.approx(30)
    # Leaving a corner inwards along the diagonal: the opposite corner, not its own faces.
    corner = np.array([[50, 30, 20]])
    diagonal = 2 * np.linalg.norm(corner)
    assert first_hit_distance(box, corner, -corner[0])[0] == pytest.approx(diagonal)
    # Many directions from the centre (more than the fallback groups by direction).
    directions = np.random.default_rng(3).standard_normal((100, 3))
    unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    expected = np.min(np.array([50, 30, 20]) / np.abs(unit), axis=1)
    got = first_hit_distance(box, np.zeros((100, 3)), directions)
    assert got == pytest.approx(expected)
    got = first_hit_distance(box, np.zeros((10, 3)), directions[:10])   # grouped fallback path
    assert got == pytest.approx(expected[:10])


def _slotted_block(width=4.0, depth=30.0, side=18.0, base=10.0, length=60.0):
    """A watertight block with a narrow deep slot along y: a U profile in x-z (slot over
    |x| < width/2, from z = base to base + depth), extruded over y in [0, length] and subdivided so
    the slot floor and the tops have vertices of their own."""
    half = width / 2
    top = base + depth
    profile = Polygon([(-half - side, 0), (half + side, 0), (half + side, top), (half, top),
                       (half, base), (-half, base), (-half, top), (-half - side, top)])
    block = trimesh.creation.extrude_polygon(profile, length)     # profile in x-y, extruded along z
    block.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    block.apply_translation([0, length, 0])                      # profile x-y -> x-z, along +y
    vertices, faces = trimesh.remesh.subdivide_to_size(block.vertices, block.faces, max_edge=3.0)
    return trimesh.Trimesh(vertices, faces)


def test_ambient_occlusion_slot_floor_darker_than_top():
    block = _slotted_block()
    assert block.is_watertight and block.volume > 0
    floor = np.argmin(np.linalg.norm(block.vertices - [0, 30, 10], axis=1))
    top = np.argmin(np.linalg.norm(block.vertices - [-11, 30, 40], axis=1))
    assert np.allclose(block.vertices[floor], [0, 30, 10], atol=1.5)
    assert np.allclose(block.vertices[top], [-11, 30, 40], atol=1.5)
    results = []
    for mesh in _engines(block):
        ao = ambient_occlusion(mesh, rays=32, seed=0)
        assert ao.shape == (len(block.vertices),)
        assert np.all((ao >= 0) & (ao <= 1))
        assert ao[top] > 0.99                               # nothing above a flat top face
        assert ao[floor] < 0.3 and ao[floor] < ao[top] - 0.5
        results.append(ao)
    # Engine-independent: Embree and the vectorised fallback cast the same rays.
    assert np.abs(results[0] - results[-1]).max() < 0.05


def test_ambient_occlusion_deterministic_for_a_seed():
    block = _slotted_block(length=30.0)
    a = ambient_occlusion(block, rays=16, seed=7)
    b = ambient_occlusion(block, rays=16, seed=7)
    c = ambient_occlusion(block, rays=16, seed=8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.abs(a - c).mean() < 0.1                       # a different draw, the same picture


def test_ambient_occlusion_convex_is_open():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=10)
    for mesh in _engines(sphere):
        assert ambient_occlusion(mesh, rays=16) == pytest.approx(1.0)
