"""Structural analysis under gravity (paper §3.2.3, eq. 5) on synthetic solids: no FreeCAD here."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from scipy import ndimage
import trimesh
from shapely.geometry import Polygon

from ChopperWorkbench.core.structure import (
    GRAVITY, KUHN, PLA_DENSITY, StressField, assemble, clamp, default_pitch, exterior_nodes,
    node_grid, solve_clamped, structure_objective, voxel_grid, voxel_nodes, voxel_operators,
    voxelize)

RHO_G = PLA_DENSITY * GRAVITY      # N/mm³


def column(height=200.0, side=20.0):
    """A square column standing on z = 0."""
    mesh = trimesh.creation.box((side, side, height))
    mesh.apply_translation([0, 0, height / 2])
    return mesh


def gallows():
    """An L: a 20×20 mm post 200 mm tall on z = 0 (x in [0, 20], y in [-20, 0]) and, from its
    top, a 20×20 mm arm reaching out to x = 200: a cantilever under its own weight."""
    outline = Polygon([(0, 0), (20, 0), (20, 180), (200, 180), (200, 200), (0, 200)])
    mesh = trimesh.creation.extrude_polygon(outline, 20)         # in xy, extruded along z
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))   # y -> z
    return mesh


def arm_section(x, n=20):
    """Area samples (n², 3) of the arm's cross-section at x, and the area each stands for (mm²)."""
    centres = (np.arange(n) + 0.5) * 20.0 / n
    y, z = np.meshgrid(centres - 20.0, centres + 180.0)
    points = np.stack([np.full(n * n, float(x)), y.ravel(), z.ravel()], axis=1)
    return points, np.full(n * n, (20.0 / n) ** 2)


def one_cut(field, normal, points, weights, **alphas):
    return structure_objective(field, normal, points, weights, np.zeros(len(points), int), 1,
                               **alphas)[0]


@pytest.fixture(scope="module")
def gallows_field():
    return StressField.from_mesh(gallows(), up=[0, 0, 1])


@pytest.fixture(scope="module")
def column_field():
    return StressField.from_mesh(column(), up=[0, 0, 1])


# ------------------------------------------------------------------------------------- voxels

@pytest.mark.parametrize("mesh", [
    trimesh.creation.icosphere(3, radius=50),
    trimesh.creation.box((80, 30, 50), transform=trimesh.transformations.random_rotation_matrix(
        rand=np.random.default_rng(3).random(3))),
    trimesh.creation.annulus(20, 40, 60),
], ids=["sphere", "tilted box", "tube"])
def test_voxels_are_the_cells_whose_centres_are_inside(mesh):
    pitch = default_pitch(mesh)
    origin, filled = voxelize(mesh, pitch)
    centres = origin + pitch * (np.argwhere(np.ones(filled.shape, bool)) + 0.5)
    assert np.array_equal(filled.ravel(), mesh.contains(centres))
    assert filled.sum() * pitch ** 3 == pytest.approx(mesh.volume, rel=0.05)


def test_default_pitch_puts_about_40_voxels_along_the_longest_side():
    mesh = trimesh.creation.box((200, 20, 200))
    assert default_pitch(mesh) == pytest.approx(5.0)
    assert voxelize(mesh, 5.0)[1].shape == (40, 4, 40)


def test_default_grid_is_refined_where_the_model_is_thinner_than_a_voxel():
    rod = trimesh.creation.box((6, 6, 200))     # 6 mm thick, slanted: 4.4 mm voxels break it up
    rod.apply_transform(trimesh.transformations.rotation_matrix(np.radians(30), [1, 1, 0]))
    coarse = default_pitch(rod)
    assert ndimage.label(voxelize(rod, coarse)[1])[1] > 1
    pitch, _, filled = voxel_grid(rod)
    assert pitch < coarse and ndimage.label(filled)[1] == 1
    assert voxel_grid(rod, coarse)[0] == coarse                # a pitch given is kept


def test_six_tetrahedra_per_voxel_form_a_conforming_mesh():
    """The solver's split of each voxel (KUHN) on voxel_nodes' shared corners."""
    filled = np.random.default_rng(0).random((6, 5, 4)) < 0.6
    nodes, corners = voxel_nodes(filled, np.zeros(3), 2.0)
    tets = corners[:, KUHN].reshape(-1, 4)
    assert len(tets) == 6 * filled.sum()
    corners = nodes[tets]
    volume = np.einsum("ij,ij->i", corners[:, 1] - corners[:, 0],
                       np.cross(corners[:, 2] - corners[:, 0], corners[:, 3] - corners[:, 0])) / 6
    assert np.allclose(volume, 8.0 / 6)                      # positive, and they fill each voxel
    faces = np.sort(tets[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]].reshape(-1, 3), axis=1)
    _, uses = np.unique(faces, axis=0, return_counts=True)
    assert uses.max() == 2                                   # no face met by three tetrahedra
    # every triangle used once lies on the voxels' boundary: two per exposed square face
    exposed = sum(np.count_nonzero(np.diff(np.pad(filled, 1).astype(int), axis=a))
                  for a in range(3))
    assert np.count_nonzero(uses == 1) == 2 * exposed
    assert len(nodes) == len(np.unique(nodes, axis=0))      # shared corners are one node


def test_clamps_the_lowest_five_percent_of_exterior_vertices_at_least_20():
    filled = np.ones((10, 10, 10), bool)
    origin, pitch = np.zeros(3), 1.0
    nodes, corners = voxel_nodes(filled, origin, pitch)
    up = np.array([0.0, 0.0, 1.0])
    fixed, held = clamp(filled, origin, pitch, nodes, corners, up)
    assert held.all()
    assert np.all(nodes[fixed, 2] == 0) and fixed.sum() == 121      # the whole bottom, ties kept
    # tilted so that one corner is lowest: 5% of the 602 exterior nodes, at least 20
    tilted = np.array([1.0, np.sqrt(2), np.pi]) / np.sqrt(3 + np.pi ** 2)   # no two nodes level
    fixed, _ = clamp(filled, origin, pitch, nodes, corners, tilted)
    assert fixed.sum() == 31
    height = nodes @ tilted
    outer = exterior_nodes(filled).ravel()[
        np.ravel_multi_index(np.rint(nodes).astype(int).T, (11, 11, 11))]
    assert outer[fixed].all()
    assert height[fixed].max() < height[outer & ~fixed].min()


# --------------------------------------------------------------------------------- elasticity

def test_multigrid_cg_solve_matches_a_direct_solve():
    mesh = trimesh.creation.icosphere(3, radius=12)      # a curved boundary: ragged coarse grids
    pitch, up = 1.2, np.array([0.3, -0.2, 1.0]) / np.sqrt(1.13)
    origin, filled = voxelize(mesh, pitch)
    nodes, corners = voxel_nodes(filled, origin, pitch)
    fixed, held = clamp(filled, origin, pitch, nodes, corners, up)
    assert held.all()
    stiffness = assemble(corners, len(nodes), voxel_operators(pitch, 3500.0, 0.35)[0])
    load = np.tile(-up, len(nodes)) * np.repeat(np.linspace(1, 2, len(nodes)), 3)
    fixed_dofs = np.repeat(fixed, 3)
    u = solve_clamped(stiffness, load, fixed_dofs, node_grid(nodes, origin, pitch))
    free = np.flatnonzero(~fixed_dofs)
    direct = spla.spsolve(stiffness[free][:, free].tocsc(), load[free])
    assert len(free) > 10_000                                  # big enough for a coarse level
    assert np.all(u[fixed_dofs] == 0)
    assert np.abs(u[free] - direct).max() <= 1e-7 * np.abs(direct).max()


def test_cantilever_is_stressed_most_at_the_root_of_its_arm(gallows_field):
    field = gallows_field
    assert np.all(field.nodes[field.fixed, 2] < 20)               # it stands on the post's foot
    root = one_cut(field, [1, 0, 0], *arm_section(30))
    tip = one_cut(field, [1, 0, 0], *arm_section(180))
    assert root > 3 * tip > 0
    # beam theory at the root: M = ρ g A (L − x)² / 2, top fibre tension M c / I; the mean tension
    # over the section is a quarter of it
    moment = RHO_G * 400 * (200 - 30) ** 2 / 2
    mean_tension = moment * 10 / (20 ** 4 / 12) / 4
    tension_only = one_cut(field, [1, 0, 0], *arm_section(30), alpha_s=0.0)
    assert tension_only == pytest.approx(mean_tension, rel=0.3)


def test_stress_scales_with_density_and_displacement_inversely_with_modulus():
    mesh = gallows()
    base = StressField.from_mesh(mesh, [0, 0, 1], density=1e-9, youngs_modulus=2000.0)
    heavy = StressField.from_mesh(mesh, [0, 0, 1], density=2e-9, youngs_modulus=2000.0)
    stiff = StressField.from_mesh(mesh, [0, 0, 1], density=1e-9, youngs_modulus=4000.0)
    scale = np.abs(base.voxel_stress).max()
    assert np.abs(heavy.voxel_stress - 2 * base.voxel_stress).max() <= 1e-6 * 2 * scale
    sag = np.abs(base.displacement).max()
    assert sag > 0
    assert np.abs(stiff.displacement - base.displacement / 2).max() <= 1e-6 * sag
    # a statically loaded homogeneous body: the stress does not depend on the modulus at all
    assert np.abs(stiff.voxel_stress - base.voxel_stress).max() <= 1e-6 * scale


def test_column_carries_its_own_weight_in_compression(column_field):
    field = column_field
    heights = np.array([50.0, 100.0, 150.0])
    probes = np.stack([np.full(3, 3.0), np.full(3, -4.0), heights], axis=1)
    axial = field.stress_at(probes)[:, 2, 2]
    expected = -RHO_G * (200 - heights)
    assert np.all(axial < 0)
    assert axial == pytest.approx(expected, rel=0.15)
    # a horizontal cut: all compression, so no tension, and only a trace of shear
    centres = np.arange(-9.5, 10, 1.0)
    x, y = np.meshgrid(centres, centres)
    for h in heights:
        points = np.stack([x.ravel(), y.ravel(), np.full(x.size, h)], axis=1)
        weights = np.ones(len(points))
        assert one_cut(field, [0, 0, 1], points, weights, alpha_s=0.0) == 0.0
        assert one_cut(field, [0, 0, 1], points, weights) < 0.05 * RHO_G * (200 - h)


def test_points_off_the_voxels_take_the_nearest_voxels_stress(column_field):
    field = column_field
    inside = field.stress_at([[9.0, 9.0, 102.0]])
    assert np.array_equal(field.stress_at([[60.0, 60.0, 102.0]]), inside)     # beside the column
    assert np.array_equal(field.stress_at([[2.0, 2.0, 1e4]]),
                          field.stress_at([[2.0, 2.0, 198.0]]))              # far above it


# ---------------------------------------------------------------------------------- objective

def test_batched_objective_equals_one_cut_at_a_time(gallows_field):
    rng = np.random.default_rng(7)
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    m = 6
    points = rng.uniform([0, -20, 0], [200, 0, 200], size=(500, 3))
    weights = rng.uniform(0.1, 2.0, size=500)
    index = rng.integers(0, m - 1, size=500)                  # the last candidate has no samples
    batched = structure_objective(gallows_field, normal, points, weights, index, m,
                                  alpha_t=1.3, alpha_s=0.7)
    assert batched.shape == (m,)
    looped = [one_cut(gallows_field, normal, points[index == j], weights[index == j],
                      alpha_t=1.3, alpha_s=0.7) if np.any(index == j) else 0.0 for j in range(m)]
    assert batched == pytest.approx(looped, rel=1e-12)
    assert batched[-1] == 0.0 and np.all(batched[:-1] > 0)


def test_objective_is_the_area_weighted_mean_of_tension_and_shear():
    # σ with a known traction on the plane z = const: σ_zz = 2 (tension), σ_xz = 1 (shear)
    class Uniform:
        def stress_at(self, points):
            sigma = np.zeros((3, 3))
            sigma[2, 2], sigma[0, 2], sigma[2, 0] = 2.0, 1.0, 1.0
            return np.broadcast_to(sigma, (len(points), 3, 3))

    points = np.zeros((4, 3))
    value = structure_objective(Uniform(), [0, 0, 1], points, np.ones(4), np.zeros(4, int), 1)
    assert value[0] == pytest.approx(1.0 * 2 + 0.5 * 1)       # default α_t = 1, α_s = 0.5
    flipped = structure_objective(Uniform(), [0, 0, -1], points, np.ones(4), np.zeros(4, int), 1)
    assert flipped[0] == pytest.approx(value[0])              # the plane's side does not matter

    class Squeezed(Uniform):
        def stress_at(self, points):
            return -super().stress_at(points)

    squeezed = structure_objective(Squeezed(), [0, 0, 1], points, np.ones(4), np.zeros(4, int), 1)
    assert squeezed[0] == pytest.approx(0.5 * 1)              # compression is ignored, shear not
