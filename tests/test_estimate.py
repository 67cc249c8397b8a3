"""The Chop panel's figures before OK (core.estimate): the fewest pieces, the printer volumes
the box spans and the search time, which grows with the cuts the model needs, the beam and the
triangles, and shrinks with the cores."""

import itertools

import numpy as np

from ChopperWorkbench.core.estimate import SECONDS_FIXED, ModelSize


def _box(size, triangles=12):
    corners = np.array(list(itertools.product(*[(0.0, s) for s in size])))
    return ModelSize(corners, float(np.prod(size)), triangles)


def test_a_bar_needs_one_piece_by_volume_and_two_by_its_box():
    bar = _box((300.0, 100.0, 50.0))
    assert bar.least((180.0, 180.0, 180.0)) == 1
    assert bar.theta0((180.0, 180.0, 180.0)) == 2
    assert bar.least((100.0, 100.0, 100.0)) == 2


def test_the_search_time_grows_with_the_work_it_has():
    bar, printer = _box((300.0, 100.0, 50.0)), (180.0, 180.0, 180.0)
    seconds = bar.search_seconds(printer, 4, 5.0, cores=2)
    assert _box((100.0, 100.0, 50.0)).search_seconds(printer, 4, 5.0, cores=2) == SECONDS_FIXED
    assert seconds > SECONDS_FIXED
    assert bar.search_seconds(printer, 8, 5.0, cores=2) > seconds            # a wider beam
    assert bar.search_seconds(printer, 4, 2.5, cores=2) > seconds            # finer offsets
    assert bar.search_seconds(printer, 4, 5.0, cores=1) > seconds            # fewer cores
    assert _box((300.0, 100.0, 50.0), 100000).search_seconds(printer, 4, 5.0, cores=2) > seconds
    assert _box((900.0, 300.0, 150.0)).search_seconds(printer, 4, 5.0, cores=2) > seconds
