"""Region: sets of grid cells as disjoint, sorted runs of flat indices."""

import numpy as np
import pytest

from descswarm_geo import ConfigError, Grid
from descswarm_geo.region import Region

GRID2 = Grid.from_bounds([[0, 0], [12, 8]], 0.2)
GRID3 = Grid.from_bounds([[0, 0, 0], [6, 5, 4]], 0.25)


def test_region_from_boxes_is_the_union_of_the_boxes():
    for grid in (GRID2, GRID3):
        rng = np.random.default_rng(grid.dim)
        n = np.asarray(grid.shape)
        start = rng.integers(0, n, (6, grid.dim))
        stop = np.minimum(n, start + rng.integers(0, 9, (6, grid.dim)))
        r = Region.from_boxes(grid, start, stop)
        want = np.unique(np.concatenate([grid.box(s, e).index for s, e in zip(start, stop)]))
        assert np.array_equal(r.indices(), want)
        assert np.all(r.stops[:-1] < r.starts[1:])  # disjoint, sorted, not touching
        s, e = r.pieces(5)
        assert np.array_equal(Region(grid.size, s, e).indices(), want) and np.all(e - s <= 5)


def test_region_errors_and_empty():
    assert Region.from_indices(5, []).size == 0
    with pytest.raises(ConfigError, match=r"in \[0, 5\)"):
        Region.from_indices(5, [0, 5])
    with pytest.raises(ConfigError, match="integers"):
        Region.from_indices(5, [0.5])
