"""TaskTarget: Z and d* kept step by step, incrementally or on the whole grid (eq. 7)."""

import numpy as np

from descswarm_geo import Grid
from descswarm_geo.region import Region
from descswarm_geo.task_target import TaskTarget
from descswarm_geo.tasks import DynamicTask, EffectiveTask, StaticTask


def test_task_target_matches_the_task():
    """TaskTarget keeps Z and d* as task.advance / task.target would (eq. 7, persistent
    coverage)."""
    g = Grid.from_bounds([[0, 0], [3, 2]], 0.5)
    rng = np.random.default_rng(0)
    D = np.zeros(g.size)
    idx = np.array([1, 2, 3, 8, 9])
    D[idx] = rng.uniform(0, 2, idx.size)
    region = Region.from_indices(g.size, idx)
    tasks = [(StaticTask(1.0), True), (EffectiveTask(demand=np.linspace(0, 2, g.size)), True),
             (DynamicTask(1.0, decay=0.0), True), (DynamicTask(1.0, decay=0.3), False)]
    for incremental in (True, False):  # False: the exact path's rule, the whole grid every step
        for task, local in tasks:
            t = TaskTarget(task, g, incremental=incremental)
            z = task.initial_state(g)
            for _ in range(3):
                changed = t.advance(D, 0.4, region)
                z = task.advance(z, D, 0.4)
                assert np.allclose(t.dstar, task.target(g, z), rtol=0, atol=1e-15)
                assert (changed is not None) == (local if incremental else not task.stateful)
                if z is not None:
                    assert np.allclose(t.state, z, rtol=0, atol=1e-15)
