"""Connector placement by simulated annealing (paper §3.3, eq. 10).

Every connected component g of every cross-section has candidate connector sites; a placement is a
subset of them, minimising

    E = w_I Σ_{i<j chosen} I_ij + Σ_g [C_g / (ε + max(0, c_g)) + (−c_g / C_g if c_g < 0)]

where C_g is the component's area and c_g the area its connectors cover: π r_C² each, with
r_C = min(20 × connector radius, 0.5 √C_g), less 2π (r_C − d/2)² for each pair at distance
d < 2 r_C. The annealer starts from the empty set, runs at zero temperature, then cools linearly;
energy changes are computed incrementally (O(chosen sites of the touched components) per move)."""

import math
import random

import numpy as np
from scipy.spatial import cKDTree

W_INTERFERE = 1e10
EPS = 1e-5
COVER_FACTOR = 20.0         # r_C = 20 × the connector radius on large sections
NUDGE_SITES = 8             # neighbours of a connector that set the start temperature


def _inputs(positions, component, radius, area, interferes):
    """The inputs as arrays, plus r_C per component and the unique interfering pairs (a < b)."""
    positions = np.asarray(positions, float).reshape(-1, 3)
    component = np.asarray(component, int).reshape(-1)
    radius = np.asarray(radius, float).reshape(-1)
    area = np.asarray(area, float).reshape(-1)
    rc = np.minimum(COVER_FACTOR * radius, 0.5 * np.sqrt(area))
    pairs = np.sort(np.asarray(interferes, np.int64).reshape(-1, 2), axis=1)
    key = np.unique(pairs[:, 0] * max(len(positions), 1) + pairs[:, 1])   # sorted, as rows
    pairs = np.column_stack([key // max(len(positions), 1), key % max(len(positions), 1)])
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]   # a site does not interfere with itself
    return positions, component, area, rc, pairs


def _term(c, C):
    """One component's share of E for covered area c (mm²) and area C (mm²)."""
    return C / (EPS + c) if c > 0 else C / EPS - c / C


def energy(chosen, positions, component, radius, area, interferes):
    """E of a set of chosen site indices, computed directly from the formula (not incrementally).
    positions (n, 3) mm; component (n,) int; radius (g,) mm; area (g,) mm²; interferes (p, 2)."""
    positions, component, area, rc, pairs = _inputs(positions, component, radius, area,
                                                    interferes)
    on = np.zeros(len(positions), bool)
    on[np.asarray(chosen, int).reshape(-1)] = True
    total = W_INTERFERE * np.count_nonzero(on[pairs[:, 0]] & on[pairs[:, 1]])
    for g in range(len(area)):
        sites = positions[on & (component == g)]
        r = rc[g]
        d = np.linalg.norm(sites[:, None] - sites[None], axis=2)[np.triu_indices(len(sites), 1)]
        c = len(sites) * math.pi * r * r - np.sum(2 * math.pi * (r - d[d < 2 * r] / 2) ** 2)
        total += _term(float(c), float(area[g]))
    return float(total)


class _State:
    """A placement with the bookkeeping that makes a move's ΔE cheap: the chosen sites of each
    component, the covered area c_g of each, and for each site how many chosen sites interfere
    with it. All plain Python lists: the inner loop is pure Python and numpy calls cost ~1 µs."""

    def __init__(self, positions, component, area, rc, pairs):
        n, g = len(positions), len(area)
        self.xyz = [tuple(p) for p in positions.tolist()]
        self.comp = component.tolist()
        self.area = area.tolist()
        self.rc = rc.tolist()
        self.lim = (4 * rc * rc).tolist()           # (2 r_C)²: pairs closer than this overlap
        self.cover = (math.pi * rc * rc).tolist()
        # Each site's interfering sites (built with numpy: 680k pairs took 0.7 s in a loop).
        source = np.concatenate([pairs[:, 0], pairs[:, 1]])
        target = np.concatenate([pairs[:, 1], pairs[:, 0]])[np.argsort(source, kind="stable")]
        ends = np.cumsum(np.bincount(source, minlength=n))
        self.adj = [a.tolist() for a in np.split(target, ends[:-1])] if n else []
        self.members = [[] for _ in range(g)]       # chosen sites of each component
        self.c = [0.0] * g
        self.hits = [0] * n                         # chosen sites interfering with each site
        self.pairs = 0                              # chosen interfering pairs
        self.on, self.off = [], list(range(n))      # chosen / not chosen, for uniform picks
        self.slot = [-1] * n                        # index in members[comp] (-1: not chosen)
        self.where = list(range(n))                 # index in on or off

    def overlap(self, s, g, skip=-1):
        """Σ 2π (r_C − d/2)² over the chosen sites of component g (except skip) near site s."""
        x, y, z = self.xyz[s]
        r, lim, xyz, total = self.rc[g], self.lim[g], self.xyz, 0.0
        for t in self.members[g]:
            u, v, w = xyz[t]
            d2 = (x - u) ** 2 + (y - v) ** 2 + (z - w) ** 2
            if d2 < lim and t != skip:
                h = r - 0.5 * math.sqrt(d2)
                total += h * h
        return 2 * math.pi * total

    def add(self, s, c):
        """Choose site s, leaving its component's covered area at c."""
        g = self.comp[s]
        self.slot[s] = len(self.members[g])
        self.members[g].append(s)
        self.c[g] = c
        self._move(s, self.off, self.on)
        self.pairs += self.hits[s]
        for t in self.adj[s]:
            self.hits[t] += 1

    def remove(self, s, c):
        """Drop site s, leaving its component's covered area at c (exactly 0 when it empties)."""
        g = self.comp[s]
        members, i = self.members[g], self.slot[s]
        members[i] = members[-1]
        self.slot[members[i]] = i
        members.pop()
        self.slot[s] = -1
        self.c[g] = c if members else 0.0
        self._move(s, self.on, self.off)
        self.pairs -= self.hits[s]
        for t in self.adj[s]:
            self.hits[t] -= 1

    def _move(self, s, source, target):
        i = self.where[s]
        source[i] = source[-1]
        self.where[source[i]] = i
        source.pop()
        self.where[s] = len(target)
        target.append(s)

    def removal(self, s):
        """(ΔE, c_g after) of dropping chosen site s."""
        g = self.comp[s]
        c = self.c[g] - self.cover[g] + self.overlap(s, g, skip=s) if len(self.members[g]) > 1 \
            else 0.0
        area = self.area[g]
        return -W_INTERFERE * self.hits[s] + _term(c, area) - _term(self.c[g], area), c

    def addition(self, s):
        """(ΔE, c_g after) of choosing site s."""
        g = self.comp[s]
        c = self.c[g] + self.cover[g] - self.overlap(s, g)
        area = self.area[g]
        return W_INTERFERE * self.hits[s] + _term(c, area) - _term(self.c[g], area), c

    def energy(self):
        """E from the tracked pair count and covered areas."""
        return W_INTERFERE * self.pairs + sum(map(_term, self.c, self.area))

    def snapshot(self):
        return list(self.on), list(self.c), self.pairs

    def restore(self, snap):
        """Back to a snapshot; its covered areas are the tracked ones, not recomputed."""
        on, c, _ = snap
        for s in list(self.on):
            self.remove(s, 0.0)
        for s in on:
            self.add(s, 0.0)
        self.c = list(c)


def _run(st, rng, iterations, t0, best):
    """iterations Metropolis moves on st, temperature t0 cooling linearly to 0 (t0 = 0: accept only
    ΔE ≤ 0 — ties are accepted so the walk can drift across plateaus of equal energy). best is
    (E, snapshot) of the lowest state seen; returns it updated."""
    rnd, exp, sqrt, pi2 = rng.random, math.exp, math.sqrt, 2 * math.pi
    comp, xyz, adj, members, c, hits = st.comp, st.xyz, st.adj, st.members, st.c, st.hits
    rc, lim, cover, area, on, off, slot = st.rc, st.lim, st.cover, st.area, st.on, st.off, st.slot
    n, e = len(comp), st.energy()
    best_e, snap = best
    for k in range(iterations):
        if rnd() < 0.5 or not on or not off:        # (1) toggle one site
            s = int(rnd() * n)
            g = comp[s]
            r, lg, cg, ag = rc[g], lim[g], c[g], area[g]
            x, y, z = xyz[s]
            ov = 0.0
            for t in members[g]:
                u, v, w = xyz[t]
                d2 = (x - u) ** 2 + (y - v) ** 2 + (z - w) ** 2
                if d2 < lg and t != s:
                    h = r - 0.5 * sqrt(d2)
                    ov += h * h
            if slot[s] < 0:
                cn = cg + cover[g] - pi2 * ov
                de = W_INTERFERE * hits[s]
            else:
                cn = cg - cover[g] + pi2 * ov if len(members[g]) > 1 else 0.0
                de = -W_INTERFERE * hits[s]
            de += ((ag / (EPS + cn) if cn > 0 else ag / EPS - cn / ag)
                   - (ag / (EPS + cg) if cg > 0 else ag / EPS - cg / ag))
            if de > 0 and (t0 <= 0 or rnd() >= exp(-de * iterations / (t0 * (iterations - k)))):
                continue
            if slot[s] < 0:
                st.add(s, cn)
            else:
                st.remove(s, cn)
        else:                                       # (2) move a chosen site to an unchosen one
            a, b = on[int(rnd() * len(on))], off[int(rnd() * len(off))]
            ga, gb = comp[a], comp[b]
            # b's count loses a if they interfere; a chosen a~b makes hits[b] ≥ 1.
            de = W_INTERFERE * (hits[b] - hits[a] - (1 if hits[b] and b in adj[a] else 0))
            cga, ra, la = c[ga], rc[ga], lim[ga]
            x, y, z = xyz[a]
            ov = 0.0
            for t in members[ga]:
                u, v, w = xyz[t]
                d2 = (x - u) ** 2 + (y - v) ** 2 + (z - w) ** 2
                if d2 < la and t != a:
                    h = ra - 0.5 * sqrt(d2)
                    ov += h * h
            ca = cga - cover[ga] + pi2 * ov if len(members[ga]) > 1 else 0.0
            cgb = ca if ga == gb else c[gb]
            rb, lb = rc[gb], lim[gb]
            x, y, z = xyz[b]
            ov = 0.0
            for t in members[gb]:
                u, v, w = xyz[t]
                d2 = (x - u) ** 2 + (y - v) ** 2 + (z - w) ** 2
                if d2 < lb and t != a:
                    h = rb - 0.5 * sqrt(d2)
                    ov += h * h
            cb = cgb + cover[gb] - pi2 * ov
            aa, ab = area[ga], area[gb]
            if ga == gb:
                de += ((ab / (EPS + cb) if cb > 0 else ab / EPS - cb / ab)
                       - (aa / (EPS + cga) if cga > 0 else aa / EPS - cga / aa))
            else:
                de += ((aa / (EPS + ca) if ca > 0 else aa / EPS - ca / aa)
                       - (aa / (EPS + cga) if cga > 0 else aa / EPS - cga / aa)
                       + (ab / (EPS + cb) if cb > 0 else ab / EPS - cb / ab)
                       - (ab / (EPS + cgb) if cgb > 0 else ab / EPS - cgb / ab))
            if de > 0 and (t0 <= 0 or rnd() >= exp(-de * iterations / (t0 * (iterations - k)))):
                continue
            st.remove(a, ca)
            st.add(b, cb)
        e += de
        if e < best_e:
            best_e, snap = e, st.snapshot()
    return best_e, snap


def _start_temperature(st, positions, component):
    """Median |ΔE| of shifting one chosen connector of st to one of the nearest free sites of its
    component, over those shifts that leave the interference count unchanged."""
    tree = cKDTree(positions)
    changes = []
    for a in sorted(st.on):
        g = st.comp[a]
        _, near = tree.query(positions[a], k=min(NUDGE_SITES + 1, len(positions)))
        ca = st.c[g] - st.cover[g] + st.overlap(a, g, skip=a) if len(st.members[g]) > 1 else 0.0
        for b in np.atleast_1d(near).tolist():
            if component[b] != g or st.slot[b] >= 0 or st.hits[b] - (b in st.adj[a]) != st.hits[a]:
                continue
            cb = ca + st.cover[g] - st.overlap(b, g, skip=a)
            changes.append(abs(_term(cb, st.area[g]) - _term(st.c[g], st.area[g])))
    return float(np.median(changes)) if changes else 0.0


def _anneal(positions, component, radius, area, interferes, seed=0, zero_iterations=15000,
            cooling_iterations=300000):
    """place() plus the energy tracked incrementally for the result: (sorted indices, E)."""
    positions, component, area, rc, pairs = _inputs(positions, component, radius, area,
                                                    interferes)
    st = _State(positions, component, area, rc, pairs)
    if not len(positions):
        return np.zeros(0, int), st.energy()
    rng = random.Random(seed)
    best = _run(st, rng, zero_iterations, 0.0, (st.energy(), st.snapshot()))
    # E is a sum of dimensionless per-component ratios, so the cost of the finest rearrangement
    # (nudging one connector) at the zero-temperature result sets a start temperature independent
    # of model size and component count; hotter starts only scrambled the placement in trials.
    best = _run(st, rng, cooling_iterations, _start_temperature(st, positions, component), best)
    st.restore(best[1])
    # Interference costs w_I, but C/ε of a huge empty component can exceed it: never keep a pair.
    while st.pairs:
        _, s = min((st.removal(s)[0], s) for s in sorted(st.on) if st.hits[s])
        st.remove(s, st.removal(s)[1])
    return np.array(sorted(st.on), int), st.energy()


def place(positions, component, radius, area, interferes, seed=0,
          zero_iterations=15000, cooling_iterations=300000):
    """positions (n, 3) float mm site centres; component (n,) int in [0, g) the component of each
    site; radius (g,) float connector circumradius used on each component (mm); area (g,) float C_g
    mm²; interferes (p, 2) int pairs of site indices that interfere (order/duplicates arbitrary).
    Returns the chosen site indices, sorted, as a numpy int array."""
    return _anneal(positions, component, radius, area, interferes, seed, zero_iterations,
                   cooling_iterations)[0]


def greedy(positions, component, radius, area, interferes):
    """A baseline: for each component, the site nearest its sites' centroid, then keep adding the
    single site that lowers E most (never an interfering one) until no addition lowers E.
    Returns sorted indices."""
    positions, component, area, rc, pairs = _inputs(positions, component, radius, area,
                                                    interferes)
    st = _State(positions, component, area, rc, pairs)
    for g in range(len(area)):
        sites = np.flatnonzero(component == g)
        sites = sites[[st.hits[s] == 0 for s in sites]]
        if len(sites):
            d = np.linalg.norm(positions[sites] - positions[sites].mean(axis=0), axis=1)
            s = int(sites[np.argmin(d)])
            st.add(s, st.addition(s)[1])
    while True:
        best = min(((st.addition(s)[0], s) for s in st.off if not st.hits[s]), default=(0.0, -1))
        if best[0] >= 0:
            return np.array(sorted(st.on), int)
        st.add(best[1], st.addition(best[1])[1])

