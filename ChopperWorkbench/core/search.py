"""Beam search over BSP trees of planar cuts (paper §3.1, Algorithm 1)."""

import copy
import heapq
import logging
import os
import pickle
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace

import numpy as np
import shapely

from . import objectives
from .candidates import (clip_region, evaluate_normal, middle_seam, narrower_than, plane_axes,
                         polygons_of, section_region)
from .normals import candidate_normals
from .part import Part, cut_mesh
from .plan import BELOW, ABOVE, Cut, Plan
from .problem import Problem, SearchSettings  # noqa: F401  (SearchSettings is public here)

logger = logging.getLogger(__name__)


class SearchError(RuntimeError):
    """The search cannot produce a plan; the message says why and what to try."""


class Cancelled(RuntimeError):
    """The caller asked the search to stop."""


@dataclass
class Record:
    """Connector sites of one connected component of one cross-section, as later cuts left it."""
    normal: np.ndarray      # (3,) of the cut it lies on
    points: np.ndarray      # (K, 3) grid samples of the component
    feasible: np.ndarray    # (K,) still a valid connector site
    cell_area: float        # mm² per sample
    ratio: float            # A_G / a_G
    radius: float           # connector radius the ratio was measured with
    offset: float = 0.0     # the plane n·x = offset it lies on
    shape: object = None    # its exact region (shapely, plane_axes(normal) coordinates) or None
    key_core: object = None  # of a wall known by its shape: where in it the thinnest key can be
                             # centred (candidates._thin_planes; None: wherever it has sites)

    def centre(self):
        """A point of the component (made once: records_on asks on every candidate)."""
        if not hasattr(self, "_centre"):
            if len(self.points) or self.shape is None:
                self._centre = self.points.mean(axis=0)
            else:
                self._centre = self._in_space(shapely.get_coordinates(
                    self.shape.representative_point()))[0]
        return self._centre

    def corners(self):
        """(k, 3) the vertices of the exact region, in space (made once)."""
        if not hasattr(self, "_corners"):
            self._corners = self._in_space(shapely.get_coordinates(self.shape))
        return self._corners

    def _in_space(self, flat):
        return self.offset * self.normal + flat @ plane_axes(self.normal)

    def grown_area(self):
        """a_G of the whole component: its feasible sites' hull grown by the connector radius
        (made once; it bounds the a_G of any part of it)."""
        if not hasattr(self, "_grown_area"):
            self._grown_area = (objectives.grown_hull_area(self.points[self.feasible],
                                                           self.radius, self.normal)
                                if self.feasible.any() else 0.0)
        return self._grown_area

    def joinable(self):
        """Whether a joint can join it: it has a site, or, a wall, room for a key somewhere
        (a wall whose keyable part a later cut took away is glued: MISSING_CONNECTOR_PARTS)."""
        return self.key_core is None or not self.key_core.is_empty

    def split(self, normal, offset, clear, sliver_width):
        """The component cut by a later plane n·x = offset: ([Record] of what lies below and
        above it, the number of slivers: pieces narrower than ``sliver_width``, which no joint
        can join and which are left out). Sites nearer the plane than ``clear`` lose their
        wall; a wall's key core is clipped too, by the plane moved ``sliver_width`` / 2 away
        (eroding an intersection erodes each: no buffer here), so a strip a plane slanting
        across a wall leaves, too short in depth for a groove, is glued once a later cut parts
        it from the floor where the section was keyable. Without the exact shape, the samples
        alone tell the two sides."""
        h = self.points @ normal
        feasible = self.feasible & (np.abs(h - offset) >= clear)
        if self.shape is not None:
            heights = self.corners() @ normal
            if heights.min() >= offset or heights.max() <= offset:    # not split: thinned
                if np.array_equal(feasible, self.feasible):
                    return [self], 0
                return [_record(self.normal, self.points, feasible, self.cell_area,
                                self.radius, self.offset, self.shape, self.key_core)], 0
        pieces, slivers = [], 0
        for side, mask in ((BELOW, h < offset), (ABOVE, h >= offset)):
            shape = core = None
            if self.shape is not None:
                extent = 2.0 * float(np.max(np.abs(self.shape.bounds))) + abs(offset) + 1.0
                kept = []
                for polygon in polygons_of(self._clip(self.shape, normal, offset, side, extent)):
                    if polygon.area <= 1e-9 * self.shape.area:
                        continue
                    if narrower_than(polygon, sliver_width):
                        slivers += 1
                    else:
                        kept.append(polygon)
                if not kept:
                    continue
                shape = shapely.union_all(kept)
                if self.key_core is not None:
                    inward = 0.5 * sliver_width * np.sqrt(max(1.0 - (normal @ self.normal) ** 2,
                                                              0.0))
                    core = self._clip(self.key_core, normal, offset + side * inward, side, extent)
            elif not mask.any():
                continue
            pieces.append(_record(self.normal, self.points[mask], feasible[mask], self.cell_area,
                                  self.radius, self.offset, shape, core))
        return pieces, slivers

    def _clip(self, region, normal, offset, side, extent):
        return clip_region(region, [(normal, offset, side)], self.normal, self.offset, extent)


@dataclass
class TreeState:
    """What the objectives carry from a tree to its children (paper: most objectives are updated
    incrementally from the parent BSP)."""
    seam_sum: float = 0.0                                   # Σ_C ε(C)
    structure_sum: float = 0.0                              # Σ_C of eq. 5
    symmetry_points: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    records: tuple = ()                                     # (Record, ...)
    missed_sections: int = 0        # cross-section components too thin for any site sample
    slivers: int = 0                # pieces of sections too narrow for any joint

    def records_on(self, part):
        """The records lying on the boundary of ``part`` (inside its cell, on one of its planes)."""
        return [r for r in self.records if _in_cell(r.centre(), part.cell)]

    def connector_outside(self, target, tree):
        """Among the records not on part ``target`` (all records when target is None): (the worst
        finite A/a, how many components have no site, how many were too thin to sample, how
        many slivers were left: no later cut gives those room)."""
        skip = set()
        if target is not None:
            skip = {id(r) for r in self.records_on(tree.parts[target])}
        counted = [r for r in self.records if id(r) not in skip]
        ratios = np.array([r.ratio for r in counted if r.joinable()] + [0.0])
        finite = np.isfinite(ratios)
        glued = sum(not r.joinable() for r in counted)
        return (float(ratios[finite].max()), int((~finite).sum()),
                self.missed_sections + glued, self.slivers)


def _in_cell(point, cell, tolerance=1e-6):
    return all(side * (point @ np.asarray(n) - d) >= -tolerance * (1 + abs(d))
               for n, d, side in cell)


@dataclass
class Tree:
    """One BSP tree of the beam: its parts by number, its leaves and cuts, and its score."""
    parts: dict
    leaves: list
    cuts: list
    state: TreeState = field(default_factory=TreeState)
    score: float = 0.0
    scores: dict = field(default_factory=dict)

    @property
    def done(self):
        return all(self.parts[i].fits for i in self.leaves)

    def largest_leaf(self):
        """The leaf with the largest Θ, ties broken by volume: the one to cut next."""
        return max(self.leaves, key=lambda i: (self.parts[i].theta, self.parts[i].volume))


@dataclass
class Progress:
    step: int                 # beam step, from 1
    beam: list                # [(score, leaves, fitting leaves)] of the trees now in the beam
    candidates: int           # cut candidates evaluated so far
    elapsed_s: float
    cuts: list = ()           # [((3,) normal, offset mm)] of the best tree's cuts, for a preview


TIME_LIMIT, ASKED = "time limit", "asked"      # Plan.stopped: why the beam was cut short


# The quick plan's uniform directions (the octahedron's 9, plus each part's 3 box axes, against
# the beam's 129 + 3), cut greedily (one tree): a complete plan in seconds, before the beam.
QUICK_NORMALS = 9


def search(mesh, settings, progress=None, should_stop=None, should_hurry=None):
    """Find a BSP of planar cuts after which every part of ``mesh`` fits the printer.

    mesh: closed outward trimesh in mm (see part.prepare_mesh). A quick greedy plan comes first
    (Progress step 0), then the beam search; the better-scoring complete plan is returned.
    progress(Progress) is called after each step; should_stop() returning True raises
    Cancelled. Past settings.time_limit, or once should_hurry() returns True (checked between
    steps), the beam's best tree is finished greedily like the quick plan, and the better of
    it and the plans already complete is returned; Plan.stopped then says why. Returns a
    Plan."""
    started = time.perf_counter()
    problem = Problem(mesh, settings)
    root = Part.from_mesh(mesh, problem)
    root.seam_estimate = middle_seam(root, problem)
    first = Tree({0: root}, [0], [])
    first.score, first.scores = objectives.score_tree(problem, first)
    max_steps = 4 * root.theta + 50  # each step adds a part; far past any sensible count
    logger.debug("%d triangles spanning %d printer volumes; beam width %d, %d normals, "
                 "workers %s", len(mesh.faces), root.theta, settings.beam_width,
                 settings.normal_count, settings.workers)
    quick = _QuickFinisher(problem, should_stop, max_steps)
    complete = [] if first.done else [t for t in [quick.finish(first)] if t is not None]
    first_plan_s = time.perf_counter() - started if complete else None
    if progress and complete:
        progress(_progress(0, complete, 0, started, complete[0]))
    beam = [first]
    evaluated = 0
    step = 0
    evaluator = _Evaluator(problem, should_stop)
    stopped = ""
    try:
        while not all(tree.done for tree in beam):
            stopped = _hurry(settings, started, should_hurry)
            if stopped:
                leader = min(beam, key=lambda t: (not t.done, t.score))
                if leader is not first:     # the root's greedy finish is the quick plan
                    complete += [t for t in [quick.finish(leader)] if t is not None]
                if complete:
                    beam = []
                    break
            step += 1
            if step > max_steps:
                raise SearchError(f"no plan after {max_steps} cuts; try a larger printer volume")
            if should_stop and should_stop():
                raise Cancelled("search cancelled")
            jobs = [(tree, tree.largest_leaf()) for tree in beam if not tree.done]
            children, rejections = [], {}
            for grown, count, rejected in evaluator.step(jobs):
                children += grown
                evaluated += count
                for name, n in rejected.items():
                    rejections[name] = rejections.get(name, 0) + n
            finished = [tree for tree in beam if tree.done]
            children.sort(key=lambda t: t.score)
            beam = finished + children[:max(settings.beam_width - len(finished), 0)]
            if not beam:
                if complete:        # the quick plan's cuts were allowed: keep them
                    break
                raise SearchError(_rejection_advice(problem, rejections))
            if first_plan_s is None and any(t.done for t in beam):
                first_plan_s = time.perf_counter() - started
            if progress:
                progress(_progress(step, beam, evaluated, started,
                                   min(beam, key=lambda t: t.score)))
    finally:
        evaluator.close()
    best = min(complete + [t for t in beam if t.done], key=lambda t: t.score)
    logger.debug("plan: %d cuts, %d parts, f = %.4f after %d steps and %d cuts evaluated, "
                 "%.1f s%s", len(best.cuts), len(best.leaves), best.score, step, evaluated,
                 time.perf_counter() - started, f" (stopped: {stopped})" if stopped else "")
    return Plan(cuts=list(best.cuts), leaves=list(best.leaves),
                objective={"total": best.score, **best.scores},
                print_frames={i: best.parts[i].frame for i in best.leaves}, stopped=stopped,
                first_plan_s=first_plan_s)


def _progress(step, beam, evaluated, started, leader):
    return Progress(step, [(t.score, len(t.leaves), sum(t.parts[i].fits for i in t.leaves))
                           for t in beam], evaluated, time.perf_counter() - started,
                    [(tuple(float(v) for v in c.normal), float(c.offset)) for c in leader.cuts])


class _QuickFinisher:
    """Finishes a tree greedily: its largest part cut by the best candidate over QUICK_NORMALS
    directions, until every part fits. In this process: a dozen normals cost less than
    starting workers."""

    def __init__(self, problem, should_stop, max_steps):
        self.problem = copy.copy(problem)
        self.problem.settings = replace(problem.settings, normal_count=QUICK_NORMALS,
                                        beam_width=1, workers=1)
        self.evaluator = _Evaluator(self.problem, should_stop)
        self.max_steps = max_steps

    def finish(self, tree):
        """The finished tree, or None when every candidate of some part is rejected."""
        for _ in range(self.max_steps):
            if tree.done:
                return tree
            (grown, _, _), = self.evaluator.step([(tree, tree.largest_leaf())])
            if not grown:
                return None
            tree = grown[0]
        return None


def _hurry(settings, started, should_hurry):
    """Why the beam search should finish its best tree now ("" to go on)."""
    if settings.time_limit is not None and time.perf_counter() - started > settings.time_limit:
        return TIME_LIMIT
    return ASKED if should_hurry and should_hurry() else ""


def _rejection_advice(problem, rejections):
    """One line: which objectives rejected the cuts, and what to change."""
    counted = ", ".join(f"{count} by {name}" for name, count in
                        sorted(rejections.items(), key=lambda kv: -kv[1]) if count)
    hints = []
    if rejections.get("connector") or rejections.get("fragility"):
        hints.append(f"a smaller --min-connector-radius (a socket {problem.connector_radius:.2f} "
                     f"mm in radius with {problem.min_wall:g} mm walls must fit every "
                     f"cross-section, and fins thinner than {problem.fragility_tau:g} mm are "
                     "refused)")
    if rejections.get("connector"):
        hints.append("--allow-missing-connectors (glue where no connector fits) or "
                     "--connector none")
    hints.append("a finer --plane-spacing")
    return (f"every candidate cut was rejected ({counted or 'no plane cuts the part'}); try "
            + ", or ".join(hints))


def _candidates(tree, target, batch):
    """The leaves of the m trees a batch makes: the other leaves, then below and above."""
    others = [tree.parts[i] for i in tree.leaves if i != target]
    m = len(batch)
    theta = np.array([p.theta for p in others], float)
    volume = np.array([p.volume for p in others], float)
    return objectives.Leaves(
        np.hstack([np.broadcast_to(theta, (m, len(others))), batch.theta.T]),
        np.hstack([np.broadcast_to(volume, (m, len(others))), batch.volume.T]))


def normals_for(problem, part):
    """The directions tried on a part: the uniform set and the axes of its minimum box."""
    return np.vstack([candidate_normals(problem.settings.normal_count), part.obb_frame])


def score_batch(problem, tree, target, batch, chosen=None):
    """Score one batch for one tree over the objectives ``chosen`` (default all). Returns
    (total (m,), {objective: candidates rejected}, settled (m,)): ``settled`` is the part of the
    total that the cross-section samples cannot change (the objectives that do not read them),
    so that a candidate measured later needs only the others scored again."""
    if batch is None:
        return np.empty(0), {}, np.empty(0)
    part = tree.parts[target]
    total, values = objectives.score_batch(problem, tree, target, batch,
                                           _candidates(tree, target, batch), chosen)
    # A plane that leaves (almost) nothing on one side is no cut at all.
    total[batch.volume.min(axis=0) <= 1e-6 * part.volume] = np.inf
    settled = np.zeros(len(total))
    for objective in problem.objectives if chosen is None else chosen:
        if not objective.uses_sections:
            settled += problem.weights.get(objective.name, 0.0) * values[objective.name]
    return total, {name: int(np.isinf(v).sum()) for name, v in values.items()}, settled


def _grow(tree, target, scored, problem, rejections, measured):
    """The best, mutually different trees made by cutting the tree's part ``target`` once, from
    its scored candidates [(total, counts, settled)] per normal (score_batch). Returns ([Tree],
    number of candidates evaluated); adds to ``rejections`` how many candidates each objective
    rejected.

    When an objective needs the cross-section samples (connector feasibility, structure), the
    workers skip them and ``total`` is a lower bound. Candidates are then taken in the order of
    their exact scores, measuring a candidate's section only when its lower bound comes before
    the best exact score known (only the objectives that read them are scored again): the same
    trees as measuring every candidate, at the cost of the few that can reach the beam.
    ``measured``: this beam step's measurements, shared by the trees cutting the same part."""
    part = tree.parts[target]
    normals = normals_for(problem, part)
    bounds = [t for t, _, _ in scored]
    for _, counts, _ in scored:
        for name, count in counts.items():
            rejections[name] = rejections.get(name, 0) + count
    if not any(len(t) for t in bounds):
        return [], 0
    which = np.concatenate([np.full(len(t), k) for k, t in enumerate(bounds)])
    offset_index = np.concatenate([np.arange(len(t)) for t in bounds])
    bound = np.concatenate(bounds)
    settled = np.concatenate([s for _, _, s in scored])
    reading = [o for o in problem.objectives if o.uses_sections]
    order = [c for c in np.argsort(bound, kind="stable") if np.isfinite(bound[c])]
    exact = []         # heap of (exact total, normal, offset)
    samples = _samples(part.mesh.vertices)
    threshold = problem.settings.diversity * float(np.linalg.norm(problem.printer))
    kept_values, grown = [], []
    position = 0
    while len(grown) < problem.settings.beam_width:
        # Measure candidates while a lower bound comes before the best exact score known.
        while position < len(order):
            c = order[position]
            key = (bound[c], which[c], offset_index[c])
            if exact and exact[0] < key:
                break
            total = key[0]
            if problem.needs_sections:
                one = _measured(measured, part, which[c], offset_index[c], normals, problem)
                totals, counts, _ = score_batch(problem, tree, target, one, reading)
                total = settled[c] + totals[0]
                for objective in reading:
                    if counts.get(objective.name):
                        rejections[objective.name] = rejections.get(objective.name, 0) + 1
            if np.isfinite(total):
                heapq.heappush(exact, (total, *key[1:]))
            position += 1
        if not exact:
            break
        _, k, j = heapq.heappop(exact)
        one = _measured(measured, part, k, j, normals, problem)
        values = samples @ one.normal - one.offsets[0]
        if any(_rms_apart(values, v) < threshold for v in kept_values):
            continue
        child = _cut(tree, target, one, 0, problem)
        if child is None:
            continue
        kept_values.append(values)
        grown.append(child)
    return grown, len(bound)


# A candidate's section alone costs a projection of the whole part; once this many of one
# normal's candidates are wanted, that normal's sections are measured all at once.
ROWS_BEFORE_WHOLE_NORMAL = 3


def _measured(measured, part, k, j, normals, problem):
    """Candidate j of ``part``'s normal k as a batch of one, with its section, made once per
    step (the scoring keeps only scores: the normal is measured again where it is grown,
    without sections).
    A normal many of whose candidates are wanted (loose bounds: sparse connector sites) gets
    its sections measured at once."""
    key = (id(part), int(k), int(j))
    if key not in measured:
        whole = (id(part), int(k))
        if whole not in measured:
            measured[whole] = [evaluate_normal(part, normals[k], problem, sections=False), 0]
        entry = measured[whole]
        entry[1] += 1
        if entry[1] == ROWS_BEFORE_WHOLE_NORMAL:
            entry[0].measure_sections(part, problem)
        measured[key] = entry[0].row(int(j), part, problem)
    return measured[key]


def _cut(tree, target, batch, j, problem):
    """The tree with part ``target`` split by candidate j of the batch, measured exactly."""
    part = tree.parts[target]
    normal, offset = batch.normal, float(batch.offsets[j])
    halves = cut_mesh(part.mesh, normal, offset)
    if any(h is None for h in halves):
        return None
    epsilon = batch.seam[j] / problem.d0
    below_id, above_id = max(tree.parts) + 1, max(tree.parts) + 2
    parts = {}
    for side, (half, number, sign) in enumerate(zip(halves, (below_id, above_id), (BELOW, ABOVE))):
        scored_frame = batch.frames[batch.frame[side, j]]
        cell = part.cell + ((tuple(normal), offset, sign),)
        estimate = float(objectives.seam_estimate(batch.theta[side, j], part, epsilon))
        parts[number] = Part.from_mesh(half, problem, (part.frame, scored_frame), cell, estimate)
    cut = Cut(target, tuple(normal), offset, below_id, above_id)
    child = _child(tree, cut, parts[below_id], parts[above_id],
                   _next_state(tree, target, batch, j, problem))
    child.score, child.scores = objectives.score_tree(problem, child)
    return child


def _child(tree, cut, below, above, state, score=0.0, scores=None):
    """The tree made by ``cut`` of one of the tree's leaves into the parts below and above."""
    parts = {**tree.parts, cut.below: below, cut.above: above}
    leaves = [i for i in tree.leaves if i != cut.part] + [cut.below, cut.above]
    return Tree(parts, leaves, tree.cuts + [cut], state, score, dict(scores or {}))


def _next_state(tree, target, batch, j, problem):
    """The state after candidate j: the objectives' running sums and the connector records."""
    state = tree.state
    new = replace(state, seam_sum=state.seam_sum + batch.seam[j] / problem.d0)
    rows = np.array([j])
    names = {o.name for o in problem.objectives}
    if "symmetry" in names:
        points, _ = objectives.symmetry_samples(batch, rows)
        new.symmetry_points = np.vstack([state.symmetry_points, points])
    if "structure" in names:
        b = objectives.Batch(tree, target, batch, _candidates(tree, target, batch), rows)
        new.structure_sum = float(objectives.Structure().batch(problem, b)[0])
    if "connector" in names:
        new.records, slivers = _next_records(tree, target, batch, j, problem)
        new.missed_sections = state.missed_sections + int(batch.sections.missed[j])
        new.slivers = state.slivers + slivers
    return new


def _next_records(tree, target, batch, j, problem):
    """Connector records after the cut, and how many slivers it left: the records on the cut
    part lose the sites the plane passes near and split in two by it (Record.split); the new
    cross-section adds one record per component, with its exact region."""
    normal, offset = batch.normal, float(batch.offsets[j])
    part = tree.parts[target]
    on_part = {id(r) for r in tree.state.records_on(part)}
    records = [r for r in tree.state.records if id(r) not in on_part]
    clear = problem.connector_radius + problem.min_wall    # nearer, the socket loses its wall
    slivers = 0
    for record in tree.state.records:
        if id(record) in on_part:
            pieces, thin = record.split(normal, offset, clear, problem.sliver_width)
            records += pieces
            slivers += thin
    sections = batch.sections
    for wall, core in sections.walls[j]:    # a plane whose every component is too thin for a peg
        records.append(_record(normal, np.empty((0, 3)), np.empty(0, bool), sections.cell_area,
                               problem.connector_radius, offset, wall, core))
    mine = sections.index == j
    if not mine.any():
        return tuple(records), slivers
    region = polygons_of(section_region(part, normal, offset))
    axes = plane_axes(normal)
    for label in np.unique(sections.component[mine]):
        g = mine & (sections.component == label)
        flat = sections.points[g] @ axes.T
        holding = [p for p in region if shapely.contains_xy(p, flat[:, 0], flat[:, 1]).any()]
        records.append(_record(normal, sections.points[g], sections.feasible[g],
                               sections.cell_area, problem.connector_radius, offset,
                               shapely.union_all(holding) if holding else None))
    return tuple(records), slivers


def _record(normal, points, feasible, cell_area, radius, offset=0.0, shape=None, key_core=None):
    ratio = objectives.component_ratio(points, feasible, cell_area, radius, normal)
    return Record(np.asarray(normal, float), points, feasible, cell_area, ratio, radius, offset,
                  shape, key_core)


class _Evaluator:
    """Runs one beam step: scores the candidate cuts of each tree's target part, then grows the
    best of them into trees. A part that several trees of the beam must cut (siblings share the
    parts their parent left alone) is measured once per normal and scored for each of them, and
    its candidates' exact measurements are shared as they are grown. With several cores, the
    normals, then the parts, are spread over worker processes (default_start_method): forked
    for the step, they see the trees and the problem without pickling; spawned, they are given
    the problem once per search and read each step from a file. Grown trees come back as their
    new parts."""

    def __init__(self, problem, should_stop=None):
        self.problem = problem
        self.should_stop = should_stop
        self.workers = max(1, int(problem.settings.workers or os.cpu_count() or 1))
        if not _plain_python():
            self.workers = 1
        self.start_method = problem.settings.start_method or default_start_method()
        self._pool = None           # spawned workers, kept for the whole search

    def close(self):
        if self._pool is not None:
            self._pool.terminate()
            self._pool = None

    def step(self, jobs):
        """jobs: [(tree, target)]. Returns, per job, ([Tree] grown from it, candidates
        evaluated, {objective: candidates it rejected})."""
        global _STEP
        groups = {}
        for index, (tree, target) in enumerate(jobs):
            groups.setdefault(id(tree.parts[target]), []).append(index)
        groups = list(groups.values())
        counts = [len(normals_for(self.problem, tree.parts[target])) for tree, target in jobs]
        tasks = [(members, k) for members in groups for k in range(counts[members[0]])]
        _STEP = (self.problem, jobs, tasks)
        try:
            if self.workers == 1:
                scored = self._assemble(counts, tasks, [_score_task(i) for i in range(len(tasks))])
                grown = [_grow_group(m, scored) for m in groups]
            else:
                grown = self._in_workers(jobs, counts, tasks, groups)
        finally:
            _STEP = None
        per_job = [None] * len(jobs)
        for members, results in zip(groups, grown):
            for member, result in zip(members, results):
                per_job[member] = result
        return per_job

    @staticmethod
    def _assemble(counts, tasks, done):
        """Per job of the tasks, [(total, counts, settled)] per normal of its part, from their
        results: {job: [...]}."""
        per_job = {}
        for (members, k), scored in zip(tasks, done):
            for member, value in zip(members, scored):
                per_job.setdefault(member, [None] * counts[member])[k] = value
        return per_job

    def _in_workers(self, jobs, counts, tasks, groups):
        """The step in worker processes, group by group: a group's normals are scored in
        chunks; once they all are, its growing is queued behind the next group's scoring, so
        that it runs while the other workers still score (the pool takes tasks in order)."""
        if self.start_method == "fork":
            # workers forked for the step inherit it (_STEP) without pickling
            with self._new_pool(initializer=_ignore_interrupt) as pool:
                return self._run_groups(pool, None, jobs, counts, tasks, groups)
        if self._pool is None:      # spawned once per search, each given the problem once
            self._pool = self._new_pool(initializer=_start_worker, initargs=(self.problem,))
        handle, path = tempfile.mkstemp(prefix="chopper-step-", suffix=".pickle")
        try:
            with os.fdopen(handle, "wb") as f:    # the step, read once by each worker
                pickle.dump((jobs, tasks), f, protocol=pickle.HIGHEST_PROTOCOL)
            return self._run_groups(self._pool, path, jobs, counts, tasks, groups)
        finally:
            os.remove(path)

    def _new_pool(self, **kwargs):
        import multiprocessing
        return multiprocessing.get_context(self.start_method).Pool(self.workers, **kwargs)

    def _run_groups(self, pool, step_file, jobs, counts, tasks, groups):
        first = np.cumsum([0] + [counts[m[0]] for m in groups])   # group g: first[g:g + 2]
        per_group = self.workers * 4                               # chunks per group

        def score(g):
            indices = np.arange(first[g], first[g + 1])
            return [pool.apply_async(_in_step, (step_file, _score_chunk, c))
                    for c in np.array_split(indices, per_group) if len(c)]

        scoring = {0: score(0)}
        growing = []
        for g, members in enumerate(groups):
            if g + 1 < len(groups):
                scoring[g + 1] = score(g + 1)
            done = [value for chunk in scoring.pop(g) for value in self._wait(pool, chunk)]
            scored = self._assemble(counts, tasks[first[g]:first[g + 1]], done)
            growing.append(pool.apply_async(_in_step, (step_file, _grow_shipped,
                                                       (members, scored))))
        grown = []
        for members, result in zip(groups, growing):
            grown.append([([_child(jobs[member][0], *c) for c in children], count, rejected)
                          for member, (children, count, rejected)
                          in zip(members, self._wait(pool, result))])
        return grown

    def _wait(self, pool, result):
        """An AsyncResult's value, checking every 0.1 s whether the caller wants to stop."""
        while not result.ready():
            result.wait(0.1)
            if self.should_stop and self.should_stop():
                pool.terminate()
                self._pool = None
                raise Cancelled("search cancelled")
        return result.get()


_STEP = None   # (problem, jobs, tasks) of the step being run: inherited by forked workers
_STEP_FILE = None   # in a spawned worker: the file _STEP's jobs and tasks were read from
_PROBLEM = None     # in a spawned worker: the search's problem


def default_start_method():
    """How worker processes start. fork is cheapest (workers inherit the step) and safe on
    Linux before Python 3.12; from 3.12 Python warns, rightly, that forking a process with
    threads (numpy's BLAS threads) may deadlock, and macOS and Windows have no safe fork: there
    workers are spawned, once per search, and read each step from a file."""
    if sys.platform.startswith("linux") and sys.version_info < (3, 12):
        return "fork"
    return "spawn"


def _plain_python():
    """Whether worker processes can be started from here. Inside FreeCAD (its console, a
    macro) sys.executable is FreeCAD itself: spawning would start FreeCAD, and forked workers
    die at start where sys.stdin has no close() (FreeCAD's). There the search runs in one
    process."""
    name = os.path.basename(sys.executable or "").lower()
    return name.startswith("python") and hasattr(sys.stdin, "close")


def _start_worker(problem):
    global _PROBLEM
    _ignore_interrupt()
    _PROBLEM = problem


def _in_step(step_file, function, *args):
    """Run a step's task in a worker; a spawned worker first reads the step if it is new."""
    global _STEP, _STEP_FILE
    if step_file is not None and step_file != _STEP_FILE:
        with open(step_file, "rb") as f:
            _STEP = (_PROBLEM, *pickle.load(f))
        _STEP_FILE = step_file
    return function(*args)


def _ignore_interrupt():
    """In a worker: Ctrl-C reaches the whole process group; the parent handles it (and ends the
    pool), so a worker must not die of it with a traceback of its own."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _score_task(index):
    """Measure one part along one normal, and score the batch for every tree cutting it."""
    problem, jobs, tasks = _STEP
    members, k = tasks[index]
    tree, target = jobs[members[0]]
    part = tree.parts[target]
    batch = evaluate_normal(part, normals_for(problem, part)[k], problem, sections=False)
    return [score_batch(problem, *jobs[m], batch) for m in members]


def _score_chunk(indices):
    return [_score_task(i) for i in indices]


def _grow_group(members, scored):
    """_grow for the jobs ``members`` (all cutting one part) with their scores ({job: [(total,
    counts)] per normal}): per member, (trees, candidates evaluated, rejections); the part's
    measurements are shared."""
    problem, jobs, _ = _STEP
    measured, results = {}, []
    for member in members:
        tree, target = jobs[member]
        rejections = {}
        grown, count = _grow(tree, target, scored[member], problem, rejections, measured)
        results.append((grown, count, rejections))
    return results


def _grow_shipped(task):
    """_grow_group in a worker: each tree goes back as what _child needs to rebuild it from
    its parent, not with all the parent's parts."""
    results = _grow_group(*task)
    return [([(c.cuts[-1], c.parts[c.cuts[-1].below], c.parts[c.cuts[-1].above], c.state,
               c.score, c.scores) for c in grown], count, rejections)
            for grown, count, rejections in results]


def _samples(vertices, count=256):
    """A fixed subset of the part's vertices on which two cut planes are compared."""
    if len(vertices) <= count:
        return vertices
    return vertices[np.random.default_rng(0).choice(len(vertices), count, replace=False)]


def _rms_apart(a, b):
    """RMS distance between two planes over the sample points, either orientation of the second."""
    return min(np.sqrt(np.mean((a - b) ** 2)), np.sqrt(np.mean((a + b) ** 2)))
