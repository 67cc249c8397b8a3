"""The objectives that rank BSP trees (paper §3.2). Total f(T) = Σ_k α_k f_k(T).

Each objective scores a tree two ways, from one formula:
- ``batch``: every candidate made by one cut of the tree's target part along one normal (m
  offsets at once), from the CandidateBatch measurements; returns (m,); +inf rejects a candidate
  and the objectives after it are not evaluated for it;
- ``tree``: one materialised tree, from the state it carries (Tree.state)."""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

# Paper §4 weights; α_structure is off unless the user gives an upright direction.
DEFAULT_WEIGHTS = {"part": 1.0, "util": 0.05, "connector": 1.0, "fragility": 1.0, "seam": 0.1,
                   "symmetry": 0.25, "structure": 0.0, "support": 2.0}
CONNECTOR_RATIO_LIMIT = 10.0        # T_c of eq. 4
# What a cross-section component too thin for any connector costs, in parts, when the search
# may leave it glued (else ∞): half a part. The part count comes first, as in the paper; among
# trees of as many parts, those that glue less win. Much more made the beam shave thin shells
# into many parts to put off glue seams it met later anyway (a housing at the peer's settings:
# 21 parts at 100 per glued section, 8 at 100 once for any, 6 at 1 part each, 4 at ½).
MISSING_CONNECTOR_PARTS = 0.5
# What a component with room for no peg but sampled (material more than a field pitch deep
# there: a wall, not a sliver) costs when thin-wall joints (keys) will join it: a tie-break
# toward pegs. Charged as glue, every wall of a hollow box a cut crosses cost half a part, and
# the beam shaved the box one wall piece per step to cross fewer walls.
KEYED_CONNECTOR_PARTS = 0.05
# What a sliver costs: a piece of a section too narrow for any joint (narrower than
# Problem.sliver_width), where a cut passes just beside another cut's line on an earlier
# section (two sides of a cut chopped at nearly the same place). A fragility violation, but
# finite, so that a tree with no other cut still grows: one more part's worth, more than glue.
SLIVER_PARTS = 1.0


def missing_connector_cost(problem):
    """f_connector of one glued component: MISSING_CONNECTOR_PARTS in f_part's units."""
    return MISSING_CONNECTOR_PARTS / problem.theta0


def default_weights(connector=True, upright=False):
    """The paper's weights, with connector feasibility off when no connectors will be made
    (glue only) and the structure term on only with an upright direction."""
    return dict(DEFAULT_WEIGHTS, connector=1.0 if connector else 0.0,
                structure=1.0 if upright else 0.0)
SYMMETRY_SAMPLES_PER_CUT = 48       # points of each cut plane kept for eq. 9


@dataclass
class Leaves:
    theta: np.ndarray       # (m, L) Θ of each leaf of each candidate tree
    volume: np.ndarray      # (m, L) mm³

    def __len__(self):
        return len(self.theta)

    def take(self, rows):
        return Leaves(self.theta[rows], self.volume[rows])


@dataclass
class Batch:
    """What ``batch`` sees: the parent tree, the part being cut, the measurements, the leaves of
    the m candidate trees (the parent's other leaves, then below, then above) and the rows still
    alive (not rejected by an earlier objective)."""
    tree: object
    target: int
    cuts: object            # candidates.CandidateBatch
    leaves: Leaves
    rows: np.ndarray        # (r,) indices into the m candidates

    @property
    def m(self):
        return len(self.rows)


class Objective:
    name = ""
    # True when ``batch`` needs the cross-section samples (CandidateBatch.sections). Without them
    # it must return a lower bound of its value: the search ranks candidates by the cheap lower
    # bound and measures sections only for those that can still reach the beam.
    uses_sections = False

    def batch(self, problem, b):
        raise NotImplementedError

    def tree(self, problem, tree):
        raise NotImplementedError


class PartCount(Objective):
    """f_part = (1/Θ0) Σ_P Θ(P)   (eq. 2), where a part that fits counts once per separate body
    it is (Part.lumps: each is an object to print). A candidate's lumps are known once it is
    cut: before, its value is the paper's, a lower bound."""
    name = "part"

    def batch(self, problem, b):
        return b.leaves.theta[b.rows].sum(axis=1) / problem.theta0

    def tree(self, problem, tree):
        return sum(p.theta + (max(p.lumps(), 1) - 1 if p.fits else 0)
                   for p in map(tree.parts.get, tree.leaves)) / problem.theta0


class Utilization(Objective):
    """f_util = max_P (1 − V_P / (Θ(P) V))   (eq. 3): penalises parts that waste the printer."""
    name = "util"

    def batch(self, problem, b):
        leaves = b.leaves.take(b.rows)
        return (1.0 - leaves.volume / (leaves.theta * problem.printer_volume)).max(axis=1)

    def tree(self, problem, tree):
        return max(1.0 - tree.parts[i].volume / (tree.parts[i].theta * problem.printer_volume)
                   for i in tree.leaves)


class Fragility(Objective):
    """f_fragility = ∞ when the cut leaves a thin fin or bridge, else 0   (eq. 6)."""
    name = "fragility"

    def batch(self, problem, b):
        return np.where(b.cuts.fragile[b.rows], np.inf, 0.0)

    def tree(self, problem, tree):
        return 0.0  # a rejected cut never becomes a tree


class Seam(Objective):
    """f_seam = (1/Θ0) (Σ_C ε(C) + Σ_{P: Θ(P)>1} (Θ(P) − 1) ε̂(P)), ε(C) = (1/d0) ∫_{∂C} p dx,
    ε̂(P) = ε of P's latest cut   (eqs. 7–8)."""
    name = "seam"

    def batch(self, problem, b):
        tree = b.tree
        epsilon = b.cuts.seam[b.rows] / problem.d0
        others = sum((tree.parts[i].theta - 1) * tree.parts[i].seam_estimate
                     for i in tree.leaves if i != b.target)
        theta = b.leaves.theta[b.rows]
        parent = tree.parts[b.target]
        children = sum((theta[:, k] - 1) * seam_estimate(theta[:, k], parent, epsilon)
                       for k in (-2, -1))
        return (tree.state.seam_sum + epsilon + others + children) / problem.theta0

    def tree(self, problem, tree):
        future = sum((tree.parts[i].theta - 1) * tree.parts[i].seam_estimate
                     for i in tree.leaves)
        return (tree.state.seam_sum + future) / problem.theta0


def seam_estimate(theta, parent, epsilon):
    """ε̂ of eq. 8 for a part of Θ ``theta`` cut from ``parent`` by a cut of seam cost
    ``epsilon``: the paper takes the most recent seam on the part. That seam says how big the
    part's cuts are only when the cut made the part smaller in Θ; a cut that shaves a corner
    off leaves as many cuts to make, each as big as before, so the part keeps its parent's
    estimate. (With the most recent seam, shaving a tiny corner made every future cut of a big
    part look free: on a thin-walled box, where utilization cannot object, the search spent its
    first steps cutting off 40 mm³ corners.)"""
    return np.where(theta < parent.theta, epsilon, parent.seam_estimate)


class Symmetry(Objective):
    """f_symmetry = (1/d0) RMS_p min_q ‖p − reflect(q)‖ over points on all cut planes (eq. 9)."""
    name = "symmetry"

    def batch(self, problem, b):
        from .symmetry import symmetry_objective
        points, index = symmetry_samples(b.cuts, b.rows)
        return symmetry_objective(problem.symmetry, problem.d0, b.tree.state.symmetry_points,
                                  points, index, b.m)

    def tree(self, problem, tree):
        from .symmetry import symmetry_of_points
        return symmetry_of_points(problem.symmetry, problem.d0, tree.state.symmetry_points)


class Structure(Objective):
    """f_structure = Σ_C (1/A_C) ∫_C (α_t T_t + α_s T_s) dA   (eq. 5)."""
    name = "structure"
    uses_sections = True

    def batch(self, problem, b):
        from .structure import structure_objective
        sections = b.cuts.sections
        if sections is None:    # lower bound: the new section adds a non-negative term
            return np.full(b.m, b.tree.state.structure_sum)
        position = _positions(sections.index, b.rows)
        keep = position >= 0
        new = structure_objective(problem.stress, b.cuts.normal, sections.points[keep],
                                  np.full(keep.sum(), sections.cell_area), position[keep], b.m)
        return b.tree.state.structure_sum + new

    def tree(self, problem, tree):
        return tree.state.structure_sum


class Connector(Objective):
    """f_connector = max(max_G A_G / a_G − T_c, 0), ∞ when a component has no feasible site
    (eq. 4). A_G: area of cross-section component G; a_G: area of the convex hull of its feasible
    connector sites grown by the connector radius. Sites of earlier cuts that the new plane
    passes within a connector radius and a wall of are lost, and their components split by it.
    When connectors may be missing, each component without a site costs missing_connector_cost
    instead of ∞: counted, so that one glued section does not make more of them free."""
    name = "connector"
    uses_sections = True

    def batch(self, problem, b):
        """Without the batch's sections: a lower bound, from the earlier components alone."""
        radius = problem.connector_radius
        clear = radius + problem.min_wall     # a site this near the new plane loses its wall
        offsets = b.cuts.offsets[b.rows]
        normal = b.cuts.normal
        outside = b.tree.state.connector_outside(b.target, b.tree)
        worst, unsited, missing = (np.full(b.m, v) for v in outside[:3])

        def add(rows, ratio):
            ratio = np.broadcast_to(ratio, np.shape(rows))
            glued = np.isinf(ratio)
            np.add.at(unsited, rows[glued], 1)
            np.maximum.at(worst, rows[~glued], ratio[~glued])

        sections = b.cuts.sections
        every_row = np.arange(b.m)
        # Earlier components on the part's boundary: thinned and split by the new plane.
        slivers = np.full(b.m, outside[3])
        for record in b.tree.state.records_on(b.tree.parts[b.target]):
            if sections is None and not len(record.points):
                # A wall known by its shape alone stays at least one unsited piece or sliver
                # (a sliver costs more): without this the bound ignores every wall so far, and
                # on a thin shell the search measured 4× more candidates (vase: 7,692 / 1,803).
                # One with no room for a key stays glued, or slivers.
                if record.joinable():
                    unsited += 1
                else:
                    missing += 1
                continue
            if sections is None:
                for side_ratio in _split_ratio_bounds(record, normal, offsets, clear):
                    add(every_row, side_ratio)
                continue
            for row, d in enumerate(offsets):
                pieces, thin = record.split(normal, d, clear, problem.sliver_width)
                for piece in pieces:
                    if piece.joinable():
                        add(np.array([row]), piece.ratio)
                    else:
                        missing[row] += 1
                slivers[row] += thin
        if sections is None:        # (no sliver counted: a lower bound)
            return _connector_value(problem, worst, unsited, missing, slivers)
        # The new cut's own components: labels are unique across the batch's planes.
        position = _positions(sections.index, b.rows)
        mine = position >= 0
        labels, first, inverse = np.unique(sections.component[mine], return_index=True,
                                           return_inverse=True)
        rows = position[mine][first]
        order = np.argsort(inverse, kind="stable")
        points, feasible = sections.points[mine][order], sections.feasible[mine][order]
        ends = np.cumsum(np.bincount(inverse, minlength=len(labels)))
        for k, (start, end) in enumerate(zip(ends - np.diff(ends, prepend=0), ends)):
            add(rows[k:k + 1], component_ratio(points[start:end], feasible[start:end],
                                               sections.cell_area, radius, normal))
        missing += sections.missed[b.rows]          # components too thin to sample
        unsited += [len(sections.walls[row]) for row in b.rows]    # walls known exactly
        return _connector_value(problem, worst, unsited, missing, slivers)

    def tree(self, problem, tree):
        counts = tree.state.connector_outside(None, tree)
        return float(_connector_value(problem, *(np.array([c]) for c in counts))[0])


def _split_ratio_bounds(record, normal, offsets, clear):
    """Below and above: (m,) lower bounds of the A/a of each side of an earlier component split by
    planes n·x = offsets
    (the exact values: Connector.batch with sections). Each side's area is exact, by counting;
    its grown hull is at most the whole component's, which is measured once per record. A side
    with no site left is ∞: sites are counted with a little slack, so never wrongly."""
    heights = record.points @ normal
    h, sites = np.sort(heights), np.sort(heights[record.feasible])
    below = np.searchsorted(h, offsets, side="left")         # h < d, as in the exact count
    slack = 1e-9 * (1.0 + np.abs(offsets) + clear)
    sites_below = np.searchsorted(sites, offsets - clear + slack, side="right")
    sites_above = len(sites) - np.searchsorted(sites, offsets + clear - slack, side="left")
    full = record.grown_area()
    sides = []
    for count, left in ((below, sites_below), (len(h) - below, sites_above)):
        ratio = np.where(left > 0, count * record.cell_area / full if full > 0 else np.inf,
                         np.inf)
        sides.append(np.where(count > 0, ratio, 0.0))
    return sides


def _connector_value(problem, worst, unsited, missing, slivers):
    """max(A/a − T_c, 0) from the worst finite ratio (m,), plus for the components without a
    feasible peg site — ``unsited`` (m,) counts those with samples, ``missing`` (m,) those too
    thin for any — ∞ (the cut is rejected), or, when connectors may be missing,
    missing_connector_cost each; where thin-wall joints will join them, the unsited cost only
    KEYED_CONNECTOR_PARTS each (and are allowed even when connectors are required). Each of
    ``slivers`` (m,) costs SLIVER_PARTS (∞ when connectors are required)."""
    glue = np.inf if problem.connectors_required else missing_connector_cost(problem)
    keyed = KEYED_CONNECTOR_PARTS / problem.theta0 if problem.thin_wall_joints else glue
    sliver = np.inf if problem.connectors_required else SLIVER_PARTS / problem.theta0
    value = np.maximum(worst - CONNECTOR_RATIO_LIMIT, 0.0)
    with np.errstate(invalid="ignore"):     # ∞ × 0 where nothing is unsited
        for count, cost in ((unsited, keyed), (missing, glue), (slivers, sliver)):
            value = value + np.where(count > 0, cost * count, 0.0)
    return value


def component_ratio(points, feasible, cell_area, radius, normal):
    """A_G / a_G for one component: (K, 3) samples, which of them are feasible sites, the area
    each sample stands for, the connector radius. ∞ when no site is feasible."""
    count = int(feasible.sum())
    if count == 0:
        return np.inf
    area = len(points) * cell_area
    spacing = np.sqrt(cell_area)
    # Discs of radius min(r, h/2) around distinct grid sites are disjoint and lie inside the
    # grown hull: when even that lower bound of a_G is large enough the hull is not needed.
    lower = count * np.pi * min(radius, 0.5 * spacing) ** 2
    if area / lower <= CONNECTOR_RATIO_LIMIT:
        return area / lower
    return area / grown_hull_area(points[feasible], radius, normal)


def grown_hull_area(points, radius, normal):
    """Area of the convex hull of coplanar points grown outward by ``radius``:
    hull area + perimeter × r + π r²."""
    from .candidates import plane_axes
    flat = points @ plane_axes(normal).T
    area = perimeter = 0.0
    if len(flat) >= 3:
        try:
            hull = ConvexHull(flat)
            area, perimeter = hull.volume, hull.area     # in 2-D: volume is area, area perimeter
        except QhullError:                                # collinear sites
            perimeter = 2 * float(np.ptp(flat @ _main_direction(flat)))
    elif len(flat) == 2:
        perimeter = 2 * float(np.linalg.norm(flat[1] - flat[0]))
    return area + perimeter * radius + np.pi * radius ** 2


def _main_direction(flat):
    centred = flat - flat.mean(axis=0)
    return np.linalg.svd(centred, full_matrices=False)[2][0]


def _positions(index, rows):
    """For each sample with offset index ``index``, its row in ``rows``, or -1."""
    lookup = np.full(int(max(index.max(initial=-1), rows.max(initial=-1))) + 1, -1)
    lookup[rows] = np.arange(len(rows))
    return lookup[index] if len(index) else np.empty(0, int)


def symmetry_samples(cuts, rows):
    """Points on each listed candidate's cut plane for eq. 9: evenly spaced along the section's
    boundary, which describes its shape at any size (a coarse interior grid can miss it)."""
    from .candidates import boundary_samples
    return boundary_samples(cuts.seams, rows, SYMMETRY_SAMPLES_PER_CUT)


class Support(Objective):
    """f_support = Σ_P S(P) / V over the parts, S(P) the support volume (mm³) P needs on the best
    face of its box or a cut face (Part.support), V the model's volume: support as much as an
    average piece's volume costs α_support parts. Not ours but the slicer's judgement: a piece
    that fits the printer only tilted stands on an edge with half its faces overhanging. A part
    that does not fit yet counts what it would need whole: counting only the parts that fit
    made trees that leave parts too big look cheap, and the beam shaved slivers off one
    part for 18 steps (a rocker arm: 149 s, where 3 steps and 25 s did before the support
    term). Unknown before the cut is made, so
    a candidate's lower bound is 0: it ranks the trees the beam grows."""
    name = "support"

    def batch(self, problem, b):
        return np.zeros(b.m)

    def tree(self, problem, tree):
        return sum(tree.parts[i].support(problem) for i in tree.leaves) / problem.volume


ALL_OBJECTIVES = (PartCount(), Utilization(), Fragility(), Connector(), Seam(), Symmetry(),
                  Structure(), Support())


def score_batch(problem, tree, target, cuts, leaves, chosen=None):
    """Total and per-objective scores of the m candidates of one batch, over the objectives
    ``chosen`` (default: all the problem's). Returns (total (m,), {name: (m,)}); rejected
    candidates have total +inf and NaN in the objectives that were skipped for them."""
    m = len(leaves)
    total = np.zeros(m)
    values = {}
    alive = np.ones(m, bool)
    for objective in problem.objectives if chosen is None else chosen:
        weight = problem.weights.get(objective.name, 0.0)
        column = np.full(m, np.nan)
        rows = np.nonzero(alive)[0]
        if len(rows):
            column[rows] = objective.batch(problem, Batch(tree, target, cuts, leaves, rows))
            rejected = alive & ~np.isfinite(column)
            total[rejected] = np.inf
            alive &= ~rejected
            total[alive] += weight * column[alive]
        values[objective.name] = column
    return total, values


def score_tree(problem, tree):
    """(total, {name: value}) of one materialised tree."""
    values = {o.name: float(o.tree(problem, tree)) for o in problem.objectives}
    total = sum(problem.weights.get(name, 0.0) * v for name, v in values.items())
    return float(total), values
