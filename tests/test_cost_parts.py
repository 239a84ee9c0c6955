"""J_obs, the part of J_df on known obstacle cells (descriptor_geo/cost_parts.py)."""

import numpy as np
import pytest
import yaml
from test_cli import QUICK

from descswarm_geo import cost_parts
from descswarm_geo.controller import weight
from descswarm_geo.cost_parts import obstacle_cost
from descswarm_geo.mapfile import apply_overrides, load_map
from descswarm_geo.plotting import cost_figure
from descswarm_geo.rundir import mission_view, trajectory_arrays
from descswarm_geo.simulation import Simulation

# agent 0 (a narrow Gaussian) starts 0.5 from the block (inside R = 2): coverage and barrier
# on its cells, the barrier also on the block's cells beyond its window; agent 1 faces the
# small box from 2.5 away (beyond R): coverage only there
NEAR_WALL = apply_overrides(QUICK, {
    "agents[0].position": [7.5, 5.0], "agents[0].descriptor.sigma": 0.3,
    "agents[1].position": [1.0, 5.5], "agents[1].heading_deg": 90, "simulation.steps": 12,
})


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    p = tmp_path_factory.mktemp("cost") / "near_wall.yaml"
    p.write_text(yaml.safe_dump(NEAR_WALL))
    sc = load_map(p)
    exact = Simulation(sc, fast=False).run(progress=False)
    dense_max = cost_parts.DENSE_MAX
    cost_parts.DENSE_MAX = 0  # the fast path's search for the cells that can be non-zero
    try:
        fast = Simulation(sc).run(progress=False)
    finally:
        cost_parts.DENSE_MAX = dense_max
    return sc, fast, exact


def test_exact_path_sums_f_on_the_obstacle_cells(runs):
    """The split of eq. 12's sum by cell: J_obs on obstacle cells, the rest on free cells."""
    sc, _, _ = runs
    sim = Simulation(sc, fast=False)
    c, terms = sim.controller, sim._terms
    f, _ = weight(terms.e, c.g, c.weight.kind)
    on = c.on_obstacle
    J_obs = obstacle_cost(c, terms)
    assert J_obs == pytest.approx(np.sum(f[on] * c.importance) * c.grid.dV, rel=1e-12)
    assert J_obs + np.sum(f[~on] * c.importance) * c.grid.dV == pytest.approx(terms.J_df,
                                                                               rel=1e-12)
    assert J_obs > 0


def test_fast_path_records_the_same_obstacle_part(runs):
    """Past DENSE_MAX obstacle cells the fast path looks only at window and near-obstacle
    cells; it misses no cost."""
    _, fast, exact = runs
    assert fast.J_obs.shape == exact.J_obs.shape == (13,)
    np.testing.assert_allclose(fast.J_obs, exact.J_obs, rtol=1e-9, atol=1e-12)
    assert np.all(fast.J_obs > 0) and np.all(fast.J_obs <= fast.J_df * (1 + 1e-12))
    assert fast.J_obs[-1] < fast.J_obs[0]  # the agent near the wall moves off it


def test_cost_figure_draws_the_parts_and_old_runs_still_plot(runs):
    sc, fast, _ = runs
    arrays = trajectory_arrays(fast)
    assert "J_obs" in arrays
    ax = cost_figure(mission_view(sc, arrays)).axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0] == "J (total)" and "free cells" in labels[1]
    assert "J_{obs}" in labels[2] and "obstacle cells" in labels[2] and "omega J_{ca}" in labels[3]
    np.testing.assert_allclose(ax.lines[1].get_ydata(), fast.J_df - fast.J_obs, atol=1e-12)
    np.testing.assert_allclose(ax.lines[2].get_ydata(), fast.J_obs)
    parts = sum(np.asarray(line.get_ydata()) for line in ax.lines[1:])
    np.testing.assert_allclose(parts, fast.J, rtol=1e-9)  # the three parts add up to J
    del arrays["J_obs"]  # a run saved before J_obs was recorded: J_df as one line
    ax = cost_figure(mission_view(sc, arrays)).axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0] == "J" and labels[1] == "$J_{df}$" and len(labels) == 3
