"""The objectives that rank BSP trees (paper §3.2). Total f(T) = Σ_k α_k f_k(T).

Every objective scores a batch of candidate trees at once: ``Leaves`` holds, for m candidates
that share all leaves but the two halves of one cut, the Θ and volume of every leaf. An objective
returns an (m,) array; +inf rejects a candidate, and the objectives after it are not evaluated for
that candidate. A materialised tree is scored the same way, as a batch of one."""

from dataclasses import dataclass

import numpy as np


@dataclass
class Leaves:
    theta: np.ndarray       # (m, L) Θ of each leaf of each candidate tree
    volume: np.ndarray      # (m, L) mm³

    def __len__(self):
        return len(self.theta)

    def take(self, rows):
        return Leaves(self.theta[rows], self.volume[rows])


@dataclass
class Context:
    """What every objective may need about the whole problem."""
    printer: np.ndarray     # (3,) mm, as searched (already less the fit margin)
    theta0: int             # Θ of the input

    @property
    def printer_volume(self):
        return float(np.prod(self.printer))


class Objective:
    name = ""

    def evaluate(self, context, leaves):
        raise NotImplementedError


class PartCount(Objective):
    """f_part = (1/Θ0) Σ_P Θ(P)   (eq. 2)."""
    name = "part"

    def evaluate(self, context, leaves):
        return leaves.theta.sum(axis=1) / context.theta0


class Utilization(Objective):
    """f_util = max_P (1 − V_P / (Θ(P) V))   (eq. 3): penalises parts that waste the printer."""
    name = "util"

    def evaluate(self, context, leaves):
        return (1.0 - leaves.volume / (leaves.theta * context.printer_volume)).max(axis=1)


DEFAULT_WEIGHTS = {"part": 1.0, "util": 0.05}
ALL_OBJECTIVES = (PartCount(), Utilization())


def score(context, leaves, weights, objectives=ALL_OBJECTIVES):
    """Total and per-objective scores of a batch. Returns (total (m,), {name: (m,)}); rejected
    candidates have total +inf and NaN in the objectives that were skipped for them."""
    m = len(leaves)
    total = np.zeros(m)
    parts = {}
    alive = np.ones(m, bool)
    for objective in objectives:
        weight = weights.get(objective.name, 0.0)
        values = np.full(m, np.nan)
        if weight and alive.any():
            values[alive] = objective.evaluate(context, leaves.take(alive))
            rejected = alive & ~np.isfinite(values)
            total[rejected] = np.inf
            alive &= ~rejected
            total[alive] += weight * values[alive]
        parts[objective.name] = values
    return total, parts
