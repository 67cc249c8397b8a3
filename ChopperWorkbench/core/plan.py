"""A Plan: the result of a search as plain data, so it can be saved in a document, written to JSON,
compared in tests and re-applied to the real solid.

Parts are numbered: 0 is the input; the k-th cut splits part ``cuts[k].part`` into two new parts,
``below`` (n·x <= d) and ``above`` (n·x >= d). The leaves are the pieces to print."""

from dataclasses import dataclass, field

import numpy as np

BELOW, ABOVE = -1, 1


@dataclass
class Cut:
    part: int               # the part this cut splits
    normal: tuple           # unit normal (3,)
    offset: float           # plane n·x = offset, mm
    below: int              # part number of the side n·x <= offset
    above: int              # part number of the side n·x >= offset

    def to_dict(self):
        return {"part": self.part, "normal": [float(c) for c in self.normal],
                "offset_mm": float(self.offset), "below": self.below, "above": self.above}

    @classmethod
    def from_dict(cls, d):
        return cls(d["part"], tuple(d["normal"]), d["offset_mm"], d["below"], d["above"])


@dataclass
class Plan:
    cuts: list = field(default_factory=list)          # [Cut] in the order they were made
    leaves: list = field(default_factory=lambda: [0])  # part numbers of the pieces
    objective: dict = field(default_factory=dict)      # {"total": f, name: f_k ...}
    print_frames: dict = field(default_factory=dict)   # leaf -> (3, 3) frame the search fitted it in
    stopped: str = ""         # why the beam search was cut short ("time limit", "asked"), or ""
    first_plan_s: float = None  # s from the search's start to its first complete plan: a fact
                                # of the search, not of the plan (to_dict leaves it out)

    def path(self, leaf):
        """[(cut index, BELOW|ABOVE)] from the root down to ``leaf``."""
        parent_of = {}
        for k, cut in enumerate(self.cuts):
            parent_of[cut.below] = (k, BELOW)
            parent_of[cut.above] = (k, ABOVE)
        steps = []
        while leaf in parent_of:
            k, side = parent_of[leaf]
            steps.append((k, side))
            leaf = self.cuts[k].part
        return steps[::-1]

    def to_dict(self):
        return {"cuts": [c.to_dict() for c in self.cuts], "leaves": list(self.leaves),
                "objective": {k: float(v) for k, v in self.objective.items()},
                "print_frames": {str(k): np.asarray(v, float).tolist()
                                 for k, v in self.print_frames.items()},
                "stopped": self.stopped}

    @classmethod
    def from_dict(cls, d):
        return cls([Cut.from_dict(c) for c in d["cuts"]], list(d["leaves"]), dict(d["objective"]),
                   {int(k): np.asarray(v, float) for k, v in d.get("print_frames", {}).items()},
                   d.get("stopped", ""))
