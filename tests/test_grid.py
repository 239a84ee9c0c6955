"""Grid.box and Grid.ball: the cells and centres of the exact path's windows."""

import numpy as np
import pytest

from descswarm_geo.grid import Grid, _ball_mask


def _reference_box(g, start, stop):
    multi = np.stack([m.reshape(-1) for m in np.meshgrid(
        *[np.arange(s, e) for s, e in zip(start, stop)], indexing="ij")], axis=1)
    index = np.ravel_multi_index(tuple(multi.T), g.shape) if multi.shape[0] else np.zeros(0, int)
    return index, g.lo + (multi + 0.5) * g.step


@pytest.mark.parametrize("bounds", [[[0, 0], [3, 2]], [[-1, 0, 2], [2, 2, 3]]])
def test_box_is_the_c_order_cells_and_centres_and_is_kept_read_only(bounds):
    g = Grid.from_bounds(bounds, 0.25)
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.integers(0, g.shape)
        b = rng.integers(0, np.asarray(g.shape) + 1)
        start, stop = np.minimum(a, b), np.maximum(a, b)
        w = g.box(start, stop)
        index, points = _reference_box(g, start, stop)
        assert np.array_equal(w.index, index) and np.array_equal(w.points, points)
        assert g.box(tuple(start), tuple(stop)) is w  # kept
        with pytest.raises(ValueError):
            w.points[...] = 0.0


def test_ball_is_the_mask_rule_also_when_it_covers_its_whole_box():
    """The shortcut (every centre inside: the ball is the box) gives the cells of the row rule,
    for radii from inside the box to just past its farthest corner."""
    g = Grid.from_bounds([[0, 0], [5, 3]], 0.2)
    rng = np.random.default_rng(5)
    for _ in range(300):
        c = rng.uniform([-1, -1], [6, 4])
        r = rng.uniform(0.1, 8.0)
        box = g.window(c, r)
        ball = g.ball(c, r)
        if box.size == 0:
            assert ball.size == 0
            continue
        keep = _ball_mask(box.points, c, r, g.lo[-1], g.step[-1], box.index % g.shape[-1])
        assert np.array_equal(ball.index, box.index[keep])
        assert np.array_equal(ball.points, box.points[keep])
    # a ball that holds the whole grid with room to spare is the grid
    whole = g.ball([2.5, 1.5], 10.0)
    assert np.array_equal(whole.index, np.arange(g.size))
