"""Connector placement in core (no FreeCAD): exact cross-section components, sites that keep
their walls, sizes that suit the section, interference, annealing against greedy."""

import numpy as np
import pytest
import shapely
import trimesh

from ChopperWorkbench.core import anneal, connectors, meshcut
from ChopperWorkbench.core.connectors import ConnectorSettings
from ChopperWorkbench.core.part import prepare_mesh
from ChopperWorkbench.core.plan import Cut, Plan


def closed(mesh):
    return prepare_mesh(mesh.vertices, mesh.faces)


def box(extents, centre=(0, 0, 0)):
    mesh = trimesh.creation.box(extents)
    mesh.apply_translation(centre)
    return closed(mesh)


def two_cut_plan():
    """A 300 × 100 × 60 bar cut at x = 0, then its x > 0 half cut at y = 10."""
    return Plan([Cut(0, (1.0, 0.0, 0.0), 0.0, 1, 2), Cut(2, (0.0, 1.0, 0.0), 10.0, 3, 4)],
                [1, 3, 4])


def test_components_are_the_exact_sections_split_by_later_cuts():
    components = connectors.cross_sections(box((300, 100, 60)), two_cut_plan())
    found = sorted((c.cut, c.below, c.above, round(c.area, 6)) for c in components)
    # cut 0 (x = 0) meets leaf 1 below, and above it leaves 3 (y < 10) and 4 (y > 10)
    assert found == [(0, 1, 3, 60.0 * 60), (0, 1, 4, 40.0 * 60), (1, 3, 4, 150.0 * 60)]


def test_a_section_in_two_separate_parts_is_two_components():
    u_shape = trimesh.boolean.union([
        trimesh.creation.box((40, 40, 200)).apply_translation((-60, 0, 0)),
        trimesh.creation.box((40, 40, 200)).apply_translation((60, 0, 0)),
        trimesh.creation.box((160, 40, 40)).apply_translation((0, 0, -80))], engine="manifold")
    prongs = closed(u_shape)
    plan = Plan([Cut(0, (0.0, 0.0, 1.0), 20.0, 1, 2)], [1, 2])
    components = connectors.cross_sections(prongs, plan)
    assert sorted(round(c.area, 6) for c in components) == [1600.0, 1600.0]


def chair():
    """A 400 × 400 × 30 mm seat at z = 430 on four 35 × 35 mm legs (x, y in ±[145, 180])."""
    parts = [trimesh.creation.box((400, 400, 30)).apply_translation((0, 0, 445))]
    for x in (-162.5, 162.5):
        for y in (-162.5, 162.5):
            parts.append(trimesh.creation.box((35, 35, 430)).apply_translation((x, y, 215)))
    return closed(trimesh.boolean.union(parts, engine="manifold"))


@pytest.mark.parametrize("normal, offset, areas", [
    ((0, 0, 1), 430.0, [35 * 35] * 4),          # on the seat's underside: the four legs
    ((0, 0, 1), 460.0, []),                     # on the seat's top: nothing above
    ((1, 0, 0), -180.0, [30 * 400]),            # on two legs' outer faces: the seat alone
    ((1, 0, 0), -145.0, [30 * 400]),            # on their inner faces
    ((0, 0, 1), 200.0, [35 * 35] * 4),          # across the legs, as before
])
def test_a_section_is_where_material_lies_on_both_sides(normal, offset, areas):
    """A plane lying on faces of the model meets material on one side there: that is no
    section (a chair cut at the seat's underside joins it to its legs by their 35 × 35 mm
    ends, not by the whole seat)."""
    plan = Plan([Cut(0, tuple(float(v) for v in normal), offset, 1, 2)], [1, 2])
    found = sorted(c.area for c in connectors.cross_sections(chair(), plan))
    assert found == pytest.approx(sorted(areas), rel=1e-6)


def test_planes_through_edges_and_vertices_of_a_box():
    cube = box((100, 100, 100))
    diagonal = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)
    edge = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    for normal, offset, area in [
            (diagonal, diagonal @ (50, 50, 50), None),             # through a vertex only
            (edge, edge @ (50, 50, 0), None),                      # along an edge only
            (diagonal, 0.0, 3 * np.sqrt(3) / 4 * 100 ** 2),        # a hexagon through the middle
            (edge, edge @ (50, -50, 0), np.sqrt(2) * 100 * 100)]:  # through two opposite edges
        plan = Plan([Cut(0, tuple(normal), float(offset), 1, 2)], [1, 2])
        found = [c.area for c in connectors.cross_sections(cube, plan)]
        assert found == ([] if area is None else [pytest.approx(area, rel=1e-6)])


def test_sites_keep_the_socket_walls_and_shrink_on_thin_sections():
    settings = ConnectorSettings()
    plan = Plan([Cut(0, (1.0, 0.0, 0.0), 0.0, 1, 2)], [1, 2])
    # a plate 12 mm thick: the 5 mm connector's socket needs 2 × (5.25 + 1.2) = 12.9 mm
    plate = box((300, 12, 80))
    result = connectors.layout(plate, plan, settings)
    (component,) = result.components
    assert component.scale is not None and component.scale < 1.0
    assert result.connectors
    for joint in result.connectors:
        r = joint.scale * settings.radius
        hole = settings.hole_radius(r)
        u, v = joint.position @ connectors.plane_axes(np.array([1.0, 0, 0])).T
        edge = shapely.distance(component.polygon.boundary, shapely.points(u, v))
        assert edge >= hole + settings.min_wall - 1e-9
        assert abs(joint.position[0]) < 1e-9          # on the plane
    # 5 mm thick: not even the smallest (2 mm) peg has its walls (auto gives it keys)
    thin = connectors.layout(box((300, 5, 80)), plan, ConnectorSettings(kind="pentagon"))
    assert not thin.connectors
    ((component, reason),) = thin.missing()
    assert "too thin" in reason and "2 mm" in reason


def test_interfering_pairs_match_brute_force():
    rng = np.random.default_rng(3)
    n = 120
    positions = rng.uniform(0, 60, (n, 3))
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    reach = np.stack([np.zeros(n), rng.uniform(2, 12, n)], axis=1)
    envelope = rng.uniform(1, 4, n)
    found = {tuple(p) for p in connectors.interfering_pairs(positions, axes, reach, envelope)}
    expected = set()
    for i in range(n):
        for j in range(i + 1, n):
            # dense sampling of both segments: a close upper bound of their distance
            t = np.linspace(0, 1, 200)[:, None]
            a = positions[i] + t * reach[i, 1] * axes[i]
            b = positions[j] + t * reach[j, 1] * axes[j]
            d = np.min(np.linalg.norm(a[:, None] - b[None], axis=2))
            if d < envelope[i] + envelope[j] - 0.05:
                expected.add((i, j))
            elif d < envelope[i] + envelope[j] + 0.05:
                found.discard((i, j))          # too close to call by sampling
    assert expected <= found
    assert len(found - expected) <= 2           # only borderline pairs may differ


def test_interfering_pairs_by_plane_match_the_general_search():
    """With a label per cut (its sites stand on it, pegs either way, dowels both ways), the
    pairs are the same as without: labels only narrow the candidates."""
    rng = np.random.default_rng(5)
    normals = [np.array([0.0, 0.0, 1.0]), np.array([1.0, 1.0, 0.0]) / np.sqrt(2)]
    positions, axes, plane = [], [], []
    for label, normal in enumerate(normals):
        helper = np.cross(normal, [0.3, 0.5, 0.8])
        u = helper / np.linalg.norm(helper)
        v = np.cross(normal, u)
        grid = rng.uniform(-30, 30, (300, 2))
        positions.append(grid[:, :1] * u + grid[:, 1:] * v + 2.0 * label * normal)
        axes.append(np.where(rng.random((300, 1)) < 0.5, 1.0, -1.0) * normal)
        plane.append(np.full(300, label))
    positions, axes, plane = np.vstack(positions), np.vstack(axes), np.concatenate(plane)
    depth = rng.uniform(4, 12, len(positions))
    reach = np.stack([np.where(rng.random(len(positions)) < 0.3, -depth, 0.0), depth], axis=1)
    envelope = rng.uniform(1, 4, len(positions))
    general = connectors.interfering_pairs(positions, axes, reach, envelope)
    grouped = connectors.interfering_pairs(positions, axes, reach, envelope, plane=plane)
    assert len(general) > 100 and any(plane[a] != plane[b] for a, b in general)
    assert {tuple(p) for p in general} == {tuple(p) for p in grouped}


def test_layout_is_deterministic_and_keeps_no_interfering_pair():
    mesh, plan = box((300, 100, 60)), two_cut_plan()
    settings = ConnectorSettings(seed=7)
    first = connectors.layout(mesh, plan, settings)
    second = connectors.layout(mesh, plan, settings)
    assert [j.to_dict() for j in first.connectors] == [j.to_dict() for j in second.connectors]
    assert {j.component for j in first.connectors} == set(range(len(first.components)))
    positions = np.array([j.position for j in first.connectors])
    axes = np.array([j.axis for j in first.connectors])
    length = np.array([j.scale for j in first.connectors]) * settings.full_length
    reach = np.stack([np.zeros(len(length)), length + settings.depth_clearance], axis=1)
    radius = np.array([settings.hole_radius(j.scale * settings.radius, j.kind)
                       for j in first.connectors])
    assert not len(connectors.interfering_pairs(positions, axes, reach,
                                                radius + 0.5 * settings.min_wall))


def test_pegs_do_not_push_a_piece_past_the_printer():
    # a 200 × 100 × 60 bar cut in the middle: each half is 100 × 100 × 60; a 10 mm peg fits
    # on either side in a 110 mm cube printer, only a peg under 4.5 mm in a 104.5 mm one
    mesh = box((200, 100, 60))
    plan = Plan([Cut(0, (1.0, 0.0, 0.0), 0.0, 1, 2)], [1, 2],
                print_frames={1: np.eye(3), 2: np.eye(3)})
    settings = ConnectorSettings()
    roomy = connectors.layout(mesh, plan, settings, printer=(110.0, 110.0, 110.0))
    assert roomy.connectors and roomy.components[0].scale == 1.0
    tight = connectors.layout(mesh, plan, settings, printer=(104.5, 104.5, 104.5))
    assert tight.connectors
    for joint in tight.connectors:
        assert joint.kind == "pentagon" and joint.scale * settings.full_length <= 4.5
    # no room for any peg: the section takes dowels, whose pins are pieces of their own
    snug = connectors.layout(mesh, plan, settings, printer=(100.5, 100.5, 100.5))
    assert snug.connectors and all(j.kind == "dowel" for j in snug.connectors)
    assert snug.components[0].kind == "dowel" and snug.components[0].scale == 1.0
    dowels = connectors.layout(mesh, plan, ConnectorSettings(kind="dowel"),
                               printer=(100.5, 110.0, 110.0))
    assert dowels.connectors and dowels.components[0].scale == 1.0   # pins are pieces of their own


def test_annealing_beats_greedy_on_real_sections():
    mesh, plan = box((300, 100, 60)), two_cut_plan()
    settings = ConnectorSettings()
    components = connectors.cross_sections(mesh, plan)
    from ChopperWorkbench.core.fields import DistanceField
    field = DistanceField.from_mesh(mesh, 1.0)
    levels = connectors._Levels(mesh, plan)
    sites = [connectors._sites(plan, c, settings, field, levels) for c in components]
    positions = np.vstack([s[0] for s in sites])
    owner = np.concatenate([np.full(len(s[0]), k) for k, s in enumerate(sites)])
    radius = np.array([c.scale * settings.radius for c in components])
    area = np.array([c.area for c in components])
    axes = np.vstack([s[1] for s in sites])
    length = radius[owner] / settings.radius * settings.full_length
    reach = np.stack([np.zeros(len(owner)), length + settings.depth_clearance], axis=1)
    pairs = connectors.interfering_pairs(positions, axes, reach,
                                         settings.hole_radius(radius[owner]) + 0.6)
    args = (positions, owner, radius, area, pairs)
    annealed = anneal.energy(anneal.place(*args), *args)
    greedy = anneal.energy(anneal.greedy(*args), *args)
    assert annealed <= greedy + 1e-12
    assert annealed < 1e9          # every component has a connector (no C/ε term)


def test_glue_only_misses_no_connector():
    glued = connectors.layout(box((300, 100, 60)), two_cut_plan(), ConnectorSettings(kind="none"))
    assert len(glued.components) == 3 and not glued.connectors and glued.missing() == []


def test_settings_are_checked():
    with pytest.raises(ValueError, match="connector type"):
        ConnectorSettings(kind="screw").validate()
    with pytest.raises(ValueError, match="radius"):
        ConnectorSettings(radius=0).validate()
    assert ConnectorSettings(radius=5, min_radius=2).scales()[-1] == pytest.approx(0.4)
    assert ConnectorSettings(radius=5, min_radius=2).scales()[0] == 1.0


def test_a_component_blocked_at_full_size_takes_a_smaller_connector():
    """Two cuts 12 mm apart across a 30 × 30 mm bar: with a full-size connector in the middle of
    the first section, every full-size site of the second meets it. The second then tries the
    smaller sizes and takes a site clear of it, rather than being left for glue."""
    from ChopperWorkbench.core.fields import connector_field
    bar = box((200, 30, 30))
    plan = Plan([Cut(0, (1.0, 0.0, 0.0), 0.0, 1, 2), Cut(2, (1.0, 0.0, 0.0), 12.0, 3, 4)],
                [1, 3, 4])
    settings = ConnectorSettings()
    room = settings.search_room()
    field = connector_field(bar, room["connector_radius"], room["min_wall"])
    first, second = sorted(connectors.cross_sections(bar, plan), key=lambda c: c.cut)
    components = [first, second]

    levels = connectors._Levels(bar, plan)

    def sites(component, below=None):
        return connectors._sites(plan, component, settings, field, levels, below=below)

    sites(first)
    blocker = connectors.Connector(0, 0, np.zeros(3), np.array([1.0, 0.0, 0.0]), male=1,
                                   female=3, scale=first.scale)
    positions, axes, _, _ = sites(second)
    assert second.scale == 1.0 and len(positions)
    assert not connectors._clear_sites(positions, axes, second, [blocker], settings).any()
    placed = connectors._unblocked(plan, components, [blocker], settings, sites)
    assert [j.component for j in placed] == [0, 1]
    added = placed[1]
    assert added.scale < 1.0 and second.scale == added.scale and second.reason is None
    reach, envelope = connectors._reach_and_envelope(
        np.array([1.0, added.scale]), np.array([False, False]), settings)
    assert not len(connectors.interfering_pairs(np.array([blocker.position, added.position]),
                                                np.array([blocker.axis, added.axis]), reach,
                                                envelope))
    # the whole placement joins both sections
    assert connectors.layout(bar, plan, settings, field=field).missing() == []


def tube(wall, radius=60.0, height=300.0):
    """A round tube standing on z = 0: the thin wall of a duct or vase."""
    outer = trimesh.creation.cylinder(radius, height, sections=128)
    inner = trimesh.creation.cylinder(radius - wall, height + 2, sections=128)
    return closed(trimesh.boolean.difference([outer, inner], engine="manifold"))


@pytest.mark.parametrize("wall", [2.5, 4.0, 6.0])
def test_walls_too_thin_for_a_peg_take_keys_along_the_wall(wall):
    plan = Plan([Cut(0, (0.0, 0.0, 1.0), 3.0, 1, 2)], [1, 2])
    settings = ConnectorSettings()
    result = connectors.layout(tube(wall), plan, settings)
    (component,) = result.components
    assert component.kind == "key" and not result.missing()
    assert len(result.connectors) >= 3           # around the ring, not one
    for joint in result.connectors:
        assert joint.kind == "key"
        r = joint.scale * settings.radius
        height, side_wall = settings.key_size(r)
        # the groove with its walls fits across the wall: key + 2 clearances + 2 walls
        assert 0.5 * r + 2 * settings.clearance + 2 * side_wall <= wall + 1e-9
        assert side_wall >= 0.5 * settings.min_wall - 1e-9
        radial = joint.position[:2] / np.linalg.norm(joint.position[:2])
        assert abs(joint.direction[:2] @ radial) < 0.05      # along the ring
        assert abs(joint.direction[2]) < 1e-9 and abs(joint.position[2] - 3.0) < 1e-9
        # the groove's envelope lies in the section
        centre = joint.position[:2] @ np.array(connectors.plane_axes(np.array([0, 0, 1.0])))[:, :2].T
        along = joint.direction[:2] @ np.array(connectors.plane_axes(np.array([0, 0, 1.0])))[:, :2].T
        envelope = connectors._rectangles(centre[None], along[None] / np.linalg.norm(along),
                                          r + settings.clearance + side_wall,
                                          0.25 * r + settings.clearance + side_wall)
        assert shapely.contains(component.polygon.buffer(1e-6), envelope).all()
    # pegs only: none fits any of these walls
    assert not connectors.layout(tube(wall), plan, ConnectorSettings(kind="pentagon")).connectors


def test_a_wall_under_the_thinnest_key_is_glued_and_says_what_it_needs():
    plan = Plan([Cut(0, (0.0, 0.0, 1.0), 3.0, 1, 2)], [1, 2])
    result = connectors.layout(tube(2.0), plan, ConnectorSettings())
    ((component, reason),) = result.missing()
    assert not result.connectors
    assert "thinnest key needs a 2.2 mm wall" in reason and "2.0 mm" in reason


def test_a_groove_needs_its_depth_in_the_wall():
    """A 4 mm wall that ends 1 mm above the cut: no room for a groove on that side, so each key
    stands on the short side and its groove goes into the long one."""
    wall = tube(4.0, height=300.0)
    plan = Plan([Cut(0, (0.0, 0.0, 1.0), 149.0, 1, 2)], [1, 2])
    result = connectors.layout(wall, plan, ConnectorSettings())
    assert result.connectors and all(j.axis[2] < 0 for j in result.connectors)


def test_keys_of_two_cuts_together_do_not_push_a_piece_past_the_printer():
    """A board cut in three 243 mm pieces for a 250 mm printer: one 5 mm-high key on a piece's
    end leaves it fitting (248 mm), keys on both ends of the middle piece do not (253 mm). They
    count together as pegs do (IKEA Lack's shelf went through the connector check with such a
    piece and failed the pieces' fit check after the whole search): the section with no room for
    a dowel goes without, with the reason."""
    from ChopperWorkbench.core.connectors import Component, Connector
    board = box((729, 100, 10))
    plan = Plan([Cut(0, (1.0, 0.0, 0.0), -121.5, 1, 2), Cut(2, (1.0, 0.0, 0.0), 121.5, 3, 4)],
                [1, 3, 4], print_frames={leaf: np.eye(3) for leaf in (1, 3, 4)})
    settings = ConnectorSettings(radius=5.0, min_radius=5.0)
    printer = np.array([250.0, 210.0, 220.0])
    boxes = connectors._leaf_boxes(meshcut.cut_pieces(board, plan), plan)
    middle = 3                                        # between x = -121.5 and 121.5
    components = [Component(0, 1, 2, 1000.0, np.array([-121.5, 0, 0]), 1.0, "key"),
                  Component(1, 3, 4, 1000.0, np.array([121.5, 0, 0]), 1.0, "key")]
    keys = [Connector(0, 0, np.array([-121.5, 0.0, 0.0]), np.array([-1.0, 0, 0]), middle, 1,
                      1.0, "key", np.array([0, 1.0, 0])),
            Connector(1, 1, np.array([121.5, 0.0, 0.0]), np.array([1.0, 0, 0]), middle, 4,
                      1.0, "key", np.array([0, 1.0, 0]))]
    assert all(connectors._grown_theta(boxes[middle], [k], settings, printer) == 1 for k in keys)
    assert connectors._grown_theta(boxes[middle], keys, settings, printer) > 1
    kept = connectors._fit_pegs(plan, keys, [False, False], components, boxes, printer, settings)
    assert len(kept) == 1
    assert connectors._grown_theta(boxes[middle], kept, settings, printer) == 1
    (lost,) = [c for c in components if c.reason]
    assert "too big for the printer" in lost.reason


def test_a_section_both_pieces_lie_on_takes_dowels():
    """A ball cut at its equator: each half's only flat face is its cut, so a peg on either
    leaves that half nothing to lie on. The section takes dowels: both lie on their cuts."""
    ball = trimesh.creation.icosphere(subdivisions=4, radius=90)
    plan = Plan([Cut(0, (0.0, 0.0, 1.0), 0.0, 1, 2)], [1, 2],
                print_frames={1: np.eye(3), 2: np.eye(3)})
    placed = connectors.layout(prepare_mesh(ball.vertices, ball.faces), plan,
                               ConnectorSettings(), printer=np.array([200.0, 200.0, 200.0]))
    assert placed.connectors and all(j.kind == "dowel" for j in placed.connectors)
    assert not placed.missing()


def test_pegs_turn_round_when_they_leave_a_piece_nothing_to_lie_on():
    """A dome cut at z = 50: the cap's only flat face is its cut face. Pegs standing out of it
    leave the cap nothing to print on (a peg on the bed face cannot print); turned round, the
    ring carries them pointing up from its base and the cap lies on its cut face, sockets down.
    layout() never leaves the pegs on the cap."""
    from dataclasses import replace
    from ChopperWorkbench.core import printpose
    ball = trimesh.creation.icosphere(subdivisions=4, radius=100)
    dome = trimesh.intersections.slice_mesh_plane(ball, (0, 0, 1), (0, 0, 0), cap=True)
    plan = Plan([Cut(0, (0.0, 0.0, 1.0), 50.0, 1, 2)], [1, 2],
                print_frames={1: np.eye(3), 2: np.eye(3)})
    printer = np.array([250.0, 250.0, 250.0])
    settings = ConnectorSettings()
    mesh = prepare_mesh(dome.vertices, dome.faces)
    placed = connectors.layout(mesh, plan, settings, printer=printer)
    assert placed.connectors and all(j.male == 1 for j in placed.connectors)   # ring: below
    pieces = meshcut.cut_pieces(mesh, plan)
    boxes = connectors._leaf_boxes(pieces, plan)
    on_cap = [replace(j, male=2, female=1, axis=-j.axis) for j in placed.connectors]
    downs = connectors._print_downs(plan, pieces, printer)
    assert downs[2][2] < -0.99 and connectors._on_the_bed(on_cap, downs)  # the cap on its cut
    components = connectors.cross_sections(mesh, plan)
    turned = connectors._pegs_off_the_bed(plan, on_cap, [True] * len(on_cap), pieces,
                                          components, boxes, printer, settings)
    assert all(j.male == 1 and j.axis[2] > 0 for j in turned)
    ring = printpose.best_pose(pieces[1].vertices, pieces[1].faces, printer,
                               [j.axis for j in turned])
    assert ring.flat and not ring.on_peg and ring.down[2] < -0.99    # on its base, pegs up
