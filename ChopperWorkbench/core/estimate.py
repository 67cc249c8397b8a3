"""What a model means for a printer before any search: the fewest pieces it can take, how many
printer volumes its box spans, and roughly how long the search will run. The Chop panel says
this as the sizes are typed; bench/corpus.py sets it beside the real search time."""

import math
import os

import numpy as np

from . import obb

# The search's seconds on one core: SECONDS_FIXED + per candidate row (one normal's offsets
# across one part of one tree of the beam) SECONDS_PER_ROW + SECONDS_PER_ROW_TRIANGLE × the
# model's triangles. Fitted to the 26 corpus cases that chop (`make corpus`, 2 cores): within
# 2× on 24; under are models that need more pieces than their box says (a shoe rack: 16 where
# the box spans 4 printers), over the smallest. A fit to an earlier run of the same cases was
# within 2× of this run on 18: the same machine ran the same search up to 2× slower that day.
SECONDS_FIXED = 0.4
SECONDS_PER_ROW = 0.0226
SECONDS_PER_ROW_TRIANGLE = 3.85e-7


class ModelSize:
    """The model's volume (mm³), its box about the minimum one (as the search's Θ0 uses) from
    points (n, 3) on its surface (a coarse tessellation is enough), and the triangles of that
    tessellation (of the mesh itself, for a mesh)."""

    def __init__(self, points, volume, triangles=0):
        points = np.asarray(points, float).reshape(-1, 3)
        frame = obb.minimum_obb_frame(points)
        self.extents, _ = obb.extents_in_frame(points, frame)
        self.volume = abs(float(volume))
        self.triangles = int(triangles)
        low, high = points.min(axis=0), points.max(axis=0)
        self.centre, self.diagonal = (low + high) / 2, float(math.dist(low, high))

    def least(self, printer):
        """The fewest pieces any chop can give: the volume over the printer's."""
        return max(1, math.ceil(self.volume / math.prod(printer) - 1e-9))

    def theta0(self, printer):
        """Printer volumes the model's box spans (the search's Θ of the whole)."""
        return int(obb.theta(self.extents, printer)[0])

    def search_seconds(self, printer, beam_width, spacing, cores=None):
        """A rough search time: one step per cut, each scoring the beam's trees over the
        normals × the offsets across the part, on ``cores`` (default: every core)."""
        least = self.least(printer)
        cuts = max(least, min(self.theta0(printer), 4 * least)) - 1
        offsets = float(np.linalg.norm(self.extents)) / max(spacing, 1e-3) if cuts else 0.0
        rows = beam_width * offsets * max(cuts, 0) / (cores or os.cpu_count() or 1)
        return SECONDS_FIXED + rows * (SECONDS_PER_ROW + SECONDS_PER_ROW_TRIANGLE * self.triangles)
