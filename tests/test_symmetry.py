"""Reflective symmetry detection and the symmetry objective (paper §3.2, eq. 9)."""

import numpy as np
import pytest
import trimesh

from ChopperWorkbench.core.symmetry import (SymmetryPlane, detect_symmetry, hemisphere_directions,
                                            symmetry_objective, symmetry_of_points)


def _box(extents, centre):
    box = trimesh.creation.box(extents)
    box.apply_translation(centre)
    return box


def _cylinder(radius, height, centre):
    cylinder = trimesh.creation.cylinder(radius=radius, height=height)
    cylinder.apply_translation(centre)
    return cylinder


def _mirrored_model():
    """Mirror-symmetric about x = 5 only: lopsided in y (an arm on one side) and in z (posts up,
    feet down)."""
    return trimesh.util.concatenate([
        _box((40, 20, 10), (5, 0, 0)),
        _box((10, 30, 10), (5, 25, 0)),
        _cylinder(4, 30, (20, -5, 15)), _cylinder(4, 30, (-10, -5, 15)),
        _box((8, 8, 8), (17, 12, -9)), _box((8, 8, 8), (-7, 12, -9)),
    ])


def _lopsided_model():
    """Three arms of different lengths off a bar, each on its own side: no mirror plane (the best
    plane's Hausdorff distance is ~0.17 of the diagonal, well over the paper's 0.1)."""
    return trimesh.util.concatenate([
        _box((80, 20, 20), (0, 0, 0)),
        _box((20, 70, 20), (40, 35, 10)),
        _box((20, 20, 60), (-40, -10, 30)),
        _box((15, 15, 15), (10, -20, -10)),
    ])


def _placed(mesh, seed):
    """The mesh turned and moved arbitrarily (so no plane lies on the direction grid), and the
    transform used."""
    rng = np.random.default_rng(seed)
    transform = trimesh.transformations.random_rotation_matrix(rng.random(3))
    transform[:3, 3] = rng.normal(size=3) * 20.0
    return mesh.copy().apply_transform(transform), transform


def _diagonal(mesh):
    return float(np.linalg.norm(np.ptp(mesh.bounds, axis=0)))


def test_hemisphere_directions_are_unit_and_spread():
    directions = hemisphere_directions(500)
    assert directions.shape == (500, 3)
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert np.all(directions[:, 2] > 0)                      # one per antipodal pair
    # Evenly spread: every direction of the sphere is within ~6° of one of them (or its antipode).
    probes = trimesh.sample.sample_surface_sphere(2000, seed=1)
    nearest = np.abs(probes @ directions.T).max(axis=1)
    assert np.degrees(np.arccos(nearest.min())) < 6.0


def test_reflect_is_an_isometric_involution():
    plane = SymmetryPlane(np.array([0.6, 0.0, 0.8]), 3.0, 0.0)
    points = np.random.default_rng(0).normal(size=(50, 3)) * 10
    mirrored = plane.reflect(points)
    assert np.allclose(plane.reflect(mirrored), points)
    assert np.allclose(mirrored @ plane.normal - 3.0, -(points @ plane.normal - 3.0))
    assert np.allclose(np.linalg.norm(mirrored[1:] - mirrored[0], axis=1),
                       np.linalg.norm(points[1:] - points[0], axis=1))


@pytest.mark.parametrize("seed", [0, 1])
def test_detects_the_mirror_plane(seed):
    mesh, transform = _placed(_mirrored_model(), seed)
    normal = transform[:3, :3] @ [1.0, 0.0, 0.0]
    offset = normal @ trimesh.transform_points([[5.0, 0.0, 0.0]], transform)[0]
    plane = detect_symmetry(mesh, seed=seed)
    assert plane is not None
    sign = np.sign(plane.normal @ normal)
    assert abs(plane.normal @ normal) > 0.999
    assert abs(sign * plane.offset - offset) < 0.005 * _diagonal(mesh)
    # A true mirror plane comes out at the sampling noise, far under the acceptance threshold.
    assert plane.distance < 0.03 * _diagonal(mesh)
    assert np.isclose(np.linalg.norm(plane.normal), 1.0)


def test_lopsided_model_has_no_symmetry():
    mesh, _ = _placed(_lopsided_model(), 3)
    assert detect_symmetry(mesh) is None
    # ... but with a looser threshold its best plane is still returned.
    loose = detect_symmetry(mesh, threshold=1.0)
    assert loose is not None and loose.distance > 0.12 * _diagonal(mesh)


def test_box_gives_one_of_its_face_planes():
    mesh, transform = _placed(trimesh.creation.box((100, 60, 30)), 4)
    plane = detect_symmetry(mesh)
    assert plane is not None
    axes = transform[:3, :3].T                              # rows: the box's axes in the world
    assert np.abs(axes @ plane.normal).max() > 0.999
    assert abs(plane.offset - plane.normal @ transform[:3, 3]) < 0.005 * _diagonal(mesh)


# --- symmetry objective ---------------------------------------------------------------------

X_PLANE = SymmetryPlane(np.array([1.0, 0.0, 0.0]), 0.0, 0.0)


def _brute_force(plane, d0, old, new, index, m):
    values = np.zeros(m)
    for j in range(m):
        points = np.concatenate([old, new[index == j]])
        if len(points) == 0:
            continue
        mirrored = plane.reflect(points)
        nearest = np.linalg.norm(points[:, None, :] - mirrored[None, :, :], axis=-1).min(axis=1)
        values[j] = np.sqrt(np.mean(nearest ** 2)) / d0
    return values


def test_symmetric_pair_scores_zero():
    points = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    assert symmetry_of_points(X_PLANE, 10.0, points) == pytest.approx(0.0, abs=1e-12)


def test_single_point_scores_twice_its_distance_to_the_plane():
    assert symmetry_of_points(X_PLANE, 10.0, [[1.0, 0.0, 0.0]]) == pytest.approx(2.0 / 10.0)


def test_hand_computed_rms():
    # p1 = (1,0,0), p2 = (3,0,0): images (−1,0,0), (−3,0,0); nearest distances 2 and 4.
    points = np.array([[1.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    assert symmetry_of_points(X_PLANE, 5.0, points) == pytest.approx(np.sqrt(10.0) / 5.0)


def test_batch_tells_symmetric_from_asymmetric_candidates():
    old = np.array([[2.0, 1.0, 0.0], [-2.0, 1.0, 0.0]])       # shared, symmetric
    new = np.array([[1.0, 0.0, 5.0], [-1.0, 0.0, 5.0],          # candidate 0: symmetric
                    [1.0, 0.0, 5.0], [3.0, 0.0, 5.0]])          # candidate 1: one-sided
    values = symmetry_objective(X_PLANE, 10.0, old, new, np.array([0, 0, 1, 1]), 2)
    assert values[0] == pytest.approx(0.0, abs=1e-9)
    assert values[1] > 0.05
    assert values == pytest.approx(_brute_force(X_PLANE, 10.0, old, new, np.array([0, 0, 1, 1]), 2))


def test_no_plane_or_no_points_scores_zero():
    new = np.array([[1.0, 0.0, 0.0]])
    assert np.array_equal(symmetry_objective(None, 1.0, np.empty((0, 3)), new, [0], 3), np.zeros(3))
    values = symmetry_objective(X_PLANE, 1.0, np.empty((0, 3)), new, np.array([1]), 3)
    assert values[0] == 0.0 and values[2] == 0.0 and values[1] == pytest.approx(2.0)
    assert np.array_equal(
        symmetry_objective(X_PLANE, 1.0, np.empty((0, 3)), np.empty((0, 3)), [], 4), np.zeros(4))


@pytest.mark.parametrize("m, k, n", [(1, 0, 5), (1, 7, 0), (3, 0, 40), (5, 10, 60),
                                     (8, 25, 30), (20, 40, 300), (6, 1, 1)])
def test_batch_matches_brute_force(m, k, n):
    rng = np.random.default_rng(100 * m + k + n)
    plane = SymmetryPlane(trimesh.unitize(rng.normal(size=3)), float(rng.normal()), 0.0)
    old = rng.normal(size=(k, 3)) * 20.0 + 5.0
    # Some new points mirror old or other new ones exactly, so zero distances are exercised too.
    new = rng.normal(size=(n, 3)) * 20.0 + 5.0
    if n >= 2 and k >= 1:
        new[0] = plane.reflect(old[:1])[0]
        new[1] = plane.reflect(new[2:3])[0] if n > 2 else new[1]
    index = rng.integers(0, m, n) if m > 1 else np.zeros(n, np.int64)
    values = symmetry_objective(plane, 50.0, old, new, index, m)
    assert values.shape == (m,)
    assert values == pytest.approx(_brute_force(plane, 50.0, old, new, index, m), rel=1e-5,
                                   abs=1e-7)


def test_single_tree_is_a_batch_of_one():
    rng = np.random.default_rng(7)
    points = rng.normal(size=(30, 3))
    plane = SymmetryPlane(np.array([0.0, 1.0, 0.0]), 0.2, 0.0)
    expected = _brute_force(plane, 3.0, points, np.empty((0, 3)), np.empty(0, np.int64), 1)[0]
    assert symmetry_of_points(plane, 3.0, points) == pytest.approx(expected)
    split = symmetry_objective(plane, 3.0, points[:10], points[10:], np.zeros(20, np.int64), 1)
    assert split[0] == pytest.approx(expected, rel=1e-6)
