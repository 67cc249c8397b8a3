"""Connector placement (paper §3.3): eq. 10 against hand-computed values, and the annealer against
the greedy baseline on sample cross-sections."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ChopperWorkbench.core import anneal

EPS, W = 1e-5, 1e10
FAST = dict(zero_iterations=5000, cooling_iterations=60000)
NO_PAIRS = np.zeros((0, 2), int)


def grid(x0, x1, y0, y1, z=0.0, keep=None, spacing=3.0):
    """Sites at cell centres of a spacing mm grid over [x0, x1] × [y0, y1] at height z."""
    x, y = np.meshgrid(np.arange(x0 + spacing / 2, x1, spacing),
                       np.arange(y0 + spacing / 2, y1, spacing))
    sites = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])
    return sites if keep is None else sites[keep(sites)]


def section(*components, radius=3.0):
    """Arguments for place() from (sites, area) per component; sites closer than two connector
    radii interfere, across components too."""
    positions = np.concatenate([sites for sites, _ in components])
    component = np.concatenate([np.full(len(sites), g) for g, (sites, _) in enumerate(components)])
    area = np.array([a for _, a in components], float)
    pairs = np.array(sorted(cKDTree(positions).query_pairs(2 * radius)), int).reshape(-1, 2)
    return positions, component, np.full(len(area), radius), area, pairs


RECT = section((grid(0, 100, 0, 60), 100 * 60))
L_SHAPE = section((grid(0, 80, 0, 80, keep=lambda p: (p[:, 0] < 30) | (p[:, 1] < 30)),
                   80 * 80 - 50 * 50))
# Two sections 4 mm apart overlapping over x in [50, 60]: sites there interfere across them.
TWO = section((grid(0, 60, 0, 40), 60 * 40), (grid(50, 90, 0, 40, z=4.0), 40 * 40))
SAMPLES = {"rectangle": RECT, "L": L_SHAPE, "two": TWO}


def interfering(chosen, pairs):
    on = np.zeros(max(pairs.max(initial=0), chosen.max(initial=0)) + 1, bool)
    on[chosen] = True
    return int(np.count_nonzero(on[pairs[:, 0]] & on[pairs[:, 1]]))


def one_site_energy(area, radius):
    rc = min(20 * radius, 0.5 * math.sqrt(area))
    return area / (EPS + math.pi * rc * rc)


@pytest.mark.parametrize("area, radius", [(6000.0, 3.0), (1e5, 2.0)])
def test_energy_one_connector(area, radius):
    # 6000 mm²: r_C clamped to 0.5 √C; 1e5 mm²: r_C = 20 r = 40 mm.
    E = anneal.energy([0], [[1, 2, 3]], [0], [radius], [area], NO_PAIRS)
    assert E == pytest.approx(one_site_energy(area, radius), rel=1e-12)
    if area == 1e5:
        assert E == pytest.approx(1e5 / (EPS + math.pi * 1600), rel=1e-12)


def test_energy_two_connectors_overlap():
    area, radius = 1e5, 2.0                     # r_C = 40 mm
    positions = [[0, 0, 0], [10, 0, 0], [100, 0, 0]]
    close = anneal.energy([0, 1], positions, [0, 0, 0], [radius], [area], NO_PAIRS)
    c = 2 * math.pi * 1600 - 2 * math.pi * (40 - 5) ** 2
    assert close == pytest.approx(area / (EPS + c), rel=1e-12)
    apart = anneal.energy([0, 2], positions, [0, 0, 0], [radius], [area], NO_PAIRS)
    assert apart == pytest.approx(area / (EPS + 2 * math.pi * 1600), rel=1e-12)


def test_energy_negative_coverage():
    area, radius = 1e5, 2.0
    positions = np.zeros((3, 3))                # coincident: each pair subtracts 2π r_C²
    two = anneal.energy([0, 1], positions, [0, 0, 0], [radius], [area], NO_PAIRS)
    assert two == pytest.approx(area / EPS, rel=1e-12)
    three = anneal.energy([0, 1, 2], positions, [0, 0, 0], [radius], [area], NO_PAIRS)
    c = 3 * math.pi * 1600 - 3 * 2 * math.pi * 1600
    assert three == pytest.approx(area / EPS - c / area, rel=1e-12)


def test_energy_interference_and_empty_components():
    positions = [[0, 0, 0], [200, 0, 0], [0, 0, 50]]
    args = ([0, 0, 1], [3.0, 0.5, 3.0], [6000.0, 1e5, 900.0])
    pairs = [[2, 0], [0, 2], [0, 2], [1, 1]]    # order, duplicates and a self-pair ignored
    E = anneal.energy([0, 1, 2], positions, *args, pairs)
    # components 0 (two sites 200 mm apart: no overlap), 1 (one site, r_C = 20 × 0.5 mm),
    # 2 (no sites at all: C/ε)
    c0 = 2 * math.pi * (0.5 * math.sqrt(6000)) ** 2
    expected = W + 6000 / (EPS + c0) + 1e5 / (EPS + math.pi * 10 ** 2) + 900.0 / EPS
    assert E == pytest.approx(expected, rel=1e-12)
    assert anneal.energy([], positions, *args, pairs) == pytest.approx(
        (6000 + 1e5 + 900) / EPS, rel=1e-12)


def test_deterministic_under_seed():
    first = anneal.place(*L_SHAPE, seed=3, **FAST)
    assert np.array_equal(first, anneal.place(*L_SHAPE, seed=3, **FAST))
    others = [anneal.place(*L_SHAPE, seed=s, **FAST) for s in range(4)]
    assert any(not np.array_equal(first, o) for o in others)


def test_pair_order_and_duplicates_do_not_matter():
    positions, component, radius, area, pairs = TWO
    shuffled = np.concatenate([pairs[:, ::-1], pairs[::7]])
    assert np.array_equal(anneal.place(*TWO, seed=1, **FAST),
                          anneal.place(positions, component, radius, area, shuffled, seed=1,
                                       **FAST))


@pytest.mark.parametrize("name", SAMPLES)
def test_annealed_beats_greedy_on_samples(name):
    case = SAMPLES[name]
    chosen = anneal.place(*case, **FAST)
    baseline = anneal.greedy(*case)
    for result in (chosen, baseline):
        assert interfering(result, case[4]) == 0
        assert set(case[1][result]) == set(range(len(case[3])))   # every component covered
        assert np.all(np.diff(result) > 0)
    assert anneal.energy(chosen, *case) <= anneal.energy(baseline, *case)


def test_full_schedule_on_rectangle():
    # The default 15,000 + 300,000 iterations: strictly better than greedy here.
    chosen, tracked = anneal._anneal(*RECT)
    assert tracked == pytest.approx(anneal.energy(chosen, *RECT), rel=1e-9)
    assert tracked < anneal.energy(anneal.greedy(*RECT), *RECT)
    assert interfering(chosen, RECT[4]) == 0


@pytest.mark.parametrize("name", SAMPLES)
def test_tracked_energy_matches_direct(name):
    chosen, tracked = anneal._anneal(*SAMPLES[name], seed=5, **FAST)
    assert tracked == pytest.approx(anneal.energy(chosen, *SAMPLES[name]), rel=1e-9)


def test_interfering_pair_dropped_even_when_worth_keeping():
    # Two huge one-site components: C/ε = 1e11 > w_I, so eq. 10 alone would keep both sites.
    case = ([[0, 0, 0], [0, 0, 1]], [0, 1], [3.0, 3.0], [1e6, 1e6], [[0, 1]])
    assert anneal.energy([0, 1], *case) < anneal.energy([0], *case)
    chosen, tracked = anneal._anneal(*case, **FAST)
    assert len(chosen) == 1
    assert tracked == pytest.approx(anneal.energy(chosen, *case), rel=1e-9)


def test_degenerate_inputs():
    empty = anneal.place(np.zeros((0, 3)), np.zeros(0, int), [], [], NO_PAIRS)
    assert empty.dtype.kind == "i" and empty.shape == (0,)
    # A component with no sites (label 1) only adds its constant C/ε.
    positions, component, radius, area, pairs = RECT
    chosen = anneal.place(positions, component, [3.0, 3.0], [6000.0, 500.0], pairs, **FAST)
    assert len(chosen) and set(component[chosen]) == {0}
    assert anneal.energy(chosen, positions, component, [3.0, 3.0], [6000.0, 500.0], pairs) == \
        pytest.approx(anneal.energy(chosen, *RECT) + 500.0 / EPS, rel=1e-12)
