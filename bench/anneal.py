"""`make bench-connectors` (its second half): the connector annealer alone on 3,000 synthetic
sites, the paper's 315,000 iterations, three seeds; prints the time and energy of each.

Usage: python bench/anneal.py"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from ChopperWorkbench.core.anneal import energy, greedy, place  # noqa: E402


def synthetic(components=10, rows=15, cols=20, spacing=3.0, radius=3.0):
    """The benchmark case: components grids of rows × cols sites spacing mm apart, one plane each,
    sites within 2 × radius + 0.5 mm interfering (12 neighbours inside a grid)."""
    j, i = np.meshgrid(np.arange(cols), np.arange(rows))
    grid = np.column_stack([j.ravel() * spacing, i.ravel() * spacing, np.zeros(i.size)])
    positions = np.concatenate([grid + [0, 0, 50.0 * g] for g in range(components)])
    component = np.repeat(np.arange(components), len(grid))
    d = np.linalg.norm(grid[:, None] - grid[None], axis=2)
    a, b = np.nonzero(np.triu(d < 2 * radius + 0.5, 1))
    pairs = np.concatenate([np.column_stack([a, b]) + g * len(grid) for g in range(components)])
    area = np.full(components, rows * cols * spacing ** 2)
    return positions, component, np.full(components, radius), area, pairs


def main():
    case = synthetic()
    times = []
    for seed in range(3):
        start = time.perf_counter()
        chosen = place(*case, seed=seed)
        times.append(time.perf_counter() - start)
        print(f"seed {seed}: {times[-1]:.3f} s, {len(chosen)} connectors, "
              f"E = {energy(chosen, *case):.6g} (greedy {energy(greedy(*case), *case):.6g})")
    print(f"{len(case[0])} sites, {len(case[4])} interfering pairs: median "
          f"{sorted(times)[1]:.3f} s for 315,000 iterations")


if __name__ == "__main__":
    main()
