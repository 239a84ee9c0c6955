"""Task descriptor functions: static, effective (eq. 7) and dynamic coverage."""

import numpy as np
import pytest

from descswarm_geo import ConfigError, Grid
from descswarm_geo.tasks import DynamicTask, EffectiveTask, StaticTask, make_task

G = Grid.from_bounds([[0, 0], [2, 2]], 0.5)


def test_static_is_time_invariant():
    t = StaticTask(demand=2.0)
    s = t.initial_state(G)
    assert s is None and np.all(t.target(G, t.advance(s, np.ones(G.size), 0.1)) == 2.0)


def test_effective_euler_eq7():
    t = EffectiveTask(demand=1.0)
    z = t.initial_state(G)
    D = np.linspace(0, 3, G.size)
    for _ in range(4):
        z = t.advance(z, D, 0.1)
    assert np.allclose(z, 0.4 * D)
    assert np.allclose(t.target(G, z), np.maximum(0, 1 - 0.4 * D))


def test_dynamic_decays():
    t = DynamicTask(demand=1.0, decay=0.5)
    z = np.full(G.size, 2.0)
    z1 = t.advance(z, np.zeros(G.size), 0.1)
    assert np.allclose(z1, 2.0 - 0.1 * 0.5 * 2.0)
    assert np.all(t.target(G, z1) == 0)


def test_field_demand_and_errors():
    field = np.arange(G.size, dtype=float)
    assert np.all(StaticTask(demand=field).target(G, None) == field)
    with pytest.raises(ConfigError, match="demand: must be a finite number >= 0"):
        StaticTask(demand=-1)
    with pytest.raises(ConfigError, match="decay: must be >= 0"):
        DynamicTask(decay=-0.1)
    with pytest.raises(ConfigError, match="task type: must be one of"):
        make_task("roaming")
    with pytest.raises(ConfigError, match="only the dynamic task"):
        make_task("static", decay=0.1)
    with pytest.raises(ConfigError, match="field has 3 cells"):
        StaticTask(demand=np.ones(3)).target(G, None)
