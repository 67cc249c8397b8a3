"""Beam search over BSP trees of planar cuts (paper §3.1, Algorithm 1)."""

import time
from dataclasses import dataclass, field

import numpy as np

from . import objectives
from .candidates import evaluate_normal
from .normals import uniform_normals
from .part import Part, cut_mesh
from .plan import Cut, Plan


class SearchError(RuntimeError):
    """The search cannot produce a plan; the message says why and what to try."""


class Cancelled(RuntimeError):
    """The caller asked the search to stop."""


@dataclass
class SearchSettings:
    printer: tuple                          # (x, y, z) mm the parts must fit
    beam_width: int = 4
    plane_spacing: float = 5.0              # mm between candidate offsets
    weights: dict = field(default_factory=lambda: dict(objectives.DEFAULT_WEIGHTS))
    diversity: float = 0.1                  # × printer diagonal: closer trees are pruned
    normal_subdivisions: int = 3            # 129 uniform normals

    def validate(self):
        if len(self.printer) != 3 or min(self.printer) <= 0:
            raise ValueError("printer size must be three positive lengths in mm")
        if self.beam_width < 1:
            raise ValueError("beam width must be at least 1")
        if not self.plane_spacing > 0:
            raise ValueError("plane spacing must be a positive length in mm")


@dataclass
class Tree:
    """One BSP tree of the beam: its parts by number, its leaves and cuts, and its score."""
    parts: dict
    leaves: list
    cuts: list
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


def search(mesh, settings, progress=None, should_stop=None):
    """Find a BSP of planar cuts after which every part of ``mesh`` fits the printer.

    mesh: closed outward trimesh in mm (see part.prepare_mesh). progress(Progress) is called after
    each beam step; should_stop() returning True raises Cancelled. Returns a Plan."""
    settings.validate()
    printer = np.asarray(settings.printer, float)
    started = time.perf_counter()
    root = Part.from_mesh(mesh, printer)
    context = objectives.Context(printer=printer, theta0=root.theta)
    first = Tree({0: root}, [0], [])
    _rescore(first, context, settings)
    beam = [first]
    evaluated = 0
    max_steps = 4 * root.theta + 50  # each step adds a part; far past any sensible count
    step = 0
    while not all(tree.done for tree in beam):
        step += 1
        if step > max_steps:
            raise SearchError(f"no plan after {max_steps} cuts; try a larger printer volume")
        children = []
        for tree in beam:
            if tree.done:
                continue
            if should_stop and should_stop():
                raise Cancelled("search cancelled")
            grown, count = _extend(tree, context, settings)
            children += grown
            evaluated += count
        finished = [tree for tree in beam if tree.done]
        children.sort(key=lambda t: t.score)
        beam = finished + children[:max(settings.beam_width - len(finished), 0)]
        if not beam:
            raise SearchError("every candidate cut was rejected; try a finer plane spacing")
        if progress:
            progress(Progress(step, [(t.score, len(t.leaves),
                                      sum(t.parts[i].fits for i in t.leaves)) for t in beam],
                              evaluated, time.perf_counter() - started))
    best = min(beam, key=lambda t: t.score)
    return Plan(cuts=list(best.cuts), leaves=list(best.leaves),
                objective={"total": best.score, **best.scores},
                print_frames={i: best.parts[i].frame for i in best.leaves})


def _rescore(tree, context, settings):
    leaves = objectives.Leaves(np.array([[tree.parts[i].theta for i in tree.leaves]]),
                               np.array([[tree.parts[i].volume for i in tree.leaves]]))
    total, parts = objectives.score(context, leaves, settings.weights)
    tree.score = float(total[0])
    tree.scores = {k: float(v[0]) for k, v in parts.items()}


def _extend(tree, context, settings):
    """The best, mutually different trees made by cutting the tree's largest part once.
    Returns ([Tree], number of candidates evaluated)."""
    target = tree.largest_leaf()
    part = tree.parts[target]
    others = [tree.parts[i] for i in tree.leaves if i != target]
    other_theta = np.array([p.theta for p in others], float)
    other_volume = np.array([p.volume for p in others], float)

    normals = np.vstack([uniform_normals(settings.normal_subdivisions), part.obb_frame])
    batches, totals = [], []
    for normal in normals:
        batch = evaluate_normal(part, normal, settings.plane_spacing, context.printer)
        if batch is None:
            continue
        m = len(batch.offsets)
        leaves = objectives.Leaves(
            np.hstack([np.broadcast_to(other_theta, (m, len(others))), batch.theta.T]),
            np.hstack([np.broadcast_to(other_volume, (m, len(others))), batch.volume.T]))
        total, _ = objectives.score(context, leaves, settings.weights)
        # A plane that leaves (almost) nothing on one side is no cut at all.
        total[batch.volume.min(axis=0) <= 1e-6 * part.volume] = np.inf
        batches.append(batch)
        totals.append(total)
    if not batches:
        return [], 0
    which = np.concatenate([np.full(len(t), k) for k, t in enumerate(totals)])
    offset_index = np.concatenate([np.arange(len(t)) for t in totals])
    total = np.concatenate(totals)
    order = np.argsort(total, kind="stable")

    samples = _samples(part.mesh.vertices)
    threshold = settings.diversity * float(np.linalg.norm(context.printer))
    kept_values = []
    grown = []
    for k in order:
        if not np.isfinite(total[k]) or len(grown) >= settings.beam_width:
            break
        batch = batches[which[k]]
        j = offset_index[k]
        values = samples @ batch.normal - batch.offsets[j]
        if any(_rms_apart(values, v) < threshold for v in kept_values):
            continue
        child = _cut(tree, target, batch, j, context, settings)
        if child is None:
            continue
        kept_values.append(values)
        grown.append(child)
    return grown, len(total)


def _cut(tree, target, batch, j, context, settings):
    """The tree with part ``target`` split by candidate j of the batch, measured exactly."""
    part = tree.parts[target]
    halves = cut_mesh(part.mesh, batch.normal, batch.offsets[j])
    if any(h is None for h in halves):
        return None
    below_id, above_id = max(tree.parts) + 1, max(tree.parts) + 2
    parts = dict(tree.parts)
    for side, (half, number) in enumerate(zip(halves, (below_id, above_id))):
        scored_frame = batch.frames[batch.frame[side, j]]
        parts[number] = Part.from_mesh(half, context.printer, (part.frame, scored_frame))
    leaves = [i for i in tree.leaves if i != target] + [below_id, above_id]
    cut = Cut(target, tuple(batch.normal), float(batch.offsets[j]), below_id, above_id)
    child = Tree(parts, leaves, tree.cuts + [cut])
    _rescore(child, context, settings)
    return child


def _samples(vertices, count=256):
    """A fixed subset of the part's vertices on which two cut planes are compared."""
    if len(vertices) <= count:
        return vertices
    return vertices[np.random.default_rng(0).choice(len(vertices), count, replace=False)]


def _rms_apart(a, b):
    """RMS distance between two planes over the sample points, either orientation of the second."""
    return min(np.sqrt(np.mean((a - b) ** 2)), np.sqrt(np.mean((a + b) ** 2)))
