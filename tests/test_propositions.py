"""What Propositions 1-4 guarantee, measured (docs/theory.md, "What the propositions guarantee").

Each test names the proposition and the side of its condition it checks.
"""

import math

import numpy as np
import pytest
from discs import Discs
from hypothesis import assume, example, given
from hypothesis import strategies as st
from strategies import agent_states
from test_controller import DESCS, GRID, OBST  # the controller tests' grid, swarm and discs

from descswarm_geo import Grid
from descswarm_geo.controller import CollisionTerm, Controller, ObstacleTerm, Weight
from descswarm_geo.descriptors import Gaussian
from descswarm_geo.geometry.planar import PolygonObstacles, box
from descswarm_geo.scenario import Scenario, SimulationSettings
from descswarm_geo.simulation import Simulation
from descswarm_geo.tasks import EffectiveTask, StaticTask


# ------------------------------------------------------- Proposition 1
@pytest.mark.parametrize("law", ["paper", "capped"])
@given(states=agent_states(3, [0, 0], [12, 8], margin=0.5))
@example(states=[(1.54, 1.37, 0.0), (1.65, 1.51, 0.0), (0.5, 0.5, 3.12413936106985)])
# agents inside the capped law's dead band (0.3, 0.897] m, where eq. 9 pushes hardest
@example(states=[(7.8, 4.0, 0.5), (6.0, 5.65, 1.0), (9.5, 3.3, -2.0)])
def test_proposition1_small_step_does_not_increase_J(law, states):
    """Static task, alpha = omega beta: a small Euler step of u does not increase J (eqs. 5-6)."""
    p = np.array(states) + [0.0037, 0.0041, 0.0]
    assume(np.all(OBST.signed_distance(p[:, :2]) > 0.4))
    col = CollisionTerm(omega=0.5, r=0.1, R=0.5, D=4.0, d=20.0, M=100.0, barrier=law)
    # pair distances away from the points where f (eq. 20) has no derivative: at r it jumps
    # between M and its barrier branch, so a step across r is no first-order change (agents at
    # the same point and a third 0.1 m away, found by hypothesis: J 387 -> 2.3e5)
    i, j = np.triu_indices(len(p), 1)
    dist = np.linalg.norm(p[i, :2] - p[j, :2], axis=1)
    assume(all(np.all(np.abs(dist - v) > 1e-3) for v in (col.r, col.R, col.D, col.d)))
    c = Controller(GRID, DESCS, beta=0.7, weight=Weight("quadratic"),
                   obstacle=ObstacleTerm(r=0.3, R=2.0, M=20.0, barrier=law), collision=col,
                   obstacles=OBST)
    dstar = np.ones(GRID.size)
    t = c.evaluate(p, dstar)
    speed2 = float(np.sum(t.u**2))
    # a step of 1e-5 m: the field-of-view descriptor curves J strongly near its agent (angular
    # gradient ~ 1/rho), so at 1e-4 m the second-order term reached 5 % (agent on a grid corner,
    # found by hypothesis; the gap shrank 10x with the step, as a second-order term does)
    dt = 1e-5 / max(1.0, math.sqrt(speed2))
    J1 = c.evaluate(p + dt * t.u, dstar).J
    # first order: J1 - J0 = -dt |u|^2 / beta + O(dt^2)
    assert J1 <= t.J + 1e-12 * abs(t.J)
    assert J1 - t.J == pytest.approx(-dt * speed2 / c.beta, rel=0.05, abs=1e-9)


# ------------------------------------------------------- Proposition 2
def _held_still(kind, demand, steps=5, dt=0.05):
    """J of one Gaussian (peak 1, sigma 1) held at the centre of a 10 m square, effective
    coverage."""
    g = Grid.from_bounds([[0, 0], [10, 10]], 0.1)
    c = Controller(g, [Gaussian(peak=1.0, sigma=1.0)], weight=Weight(kind))
    task = EffectiveTask(demand=demand)
    z = task.initial_state(g)
    p = np.array([[5.0, 5.0, 0.0]])
    J = []
    for _ in range(steps + 1):
        t = c.evaluate(p, task.target(g, z))
        J.append(t.J)
        z = task.advance(z, t.D, dt)
    return np.array(J)


def test_proposition2_fails_with_overcoverage_and_the_quadratic_weight():
    """f = e^2 (eq. 12) and C-bar = 0.5 < peak: where D > d*, f_e = 2e < 0, and J rises
    with the agents held still (the proposition's claim dJ/dt|_{u=0} <= 0 is false)."""
    J = _held_still("quadratic", 0.5)
    assert J[0] == pytest.approx(21.858, abs=5e-4)
    assert J[-1] == pytest.approx(22.055, abs=5e-4)
    assert np.all(np.diff(J) > 0)


@pytest.mark.parametrize("kind", ["positive", "clipped"])
def test_proposition2_holds_with_eq13_and_eq15(kind):
    """With f = max(0, e)^2 (eq. 13) or eq. 15 (g = 0 off obstacles) f_e >= 0 wherever d*
    still decreases, so J never rises with the agents held still, over-covered or not."""
    for demand in (0.5, 5.0):
        assert np.all(np.diff(_held_still(kind, demand, steps=20)) <= 0)


def test_proposition2_holds_for_the_quadratic_weight_without_overcoverage():
    """f = e^2 and e >= 0 wherever d* > 0 and D > 0 (C-bar = 5 > peak over these steps)."""
    J = _held_still("quadratic", 5.0, steps=20)
    assert np.all(np.diff(J) < 0)


# ------------------------------------------------------- Proposition 3
def _J_near(kind, law, gap):
    c = Controller(GRID, [Gaussian(sigma=0.5)], weight=Weight(kind, floor=10.0),
                   obstacle=ObstacleTerm(r=0.3, R=2.0, M=5.0, barrier=law),
                   obstacles=Discs([[6.0, 4.0]], [1.2]))
    p = np.array([[6.0 + 1.2 + 0.3 + gap, 4.0, 0.0]])
    return c.evaluate(p, np.ones(GRID.size)).J


def test_proposition3_paper_barrier_with_quadratic_weight_is_unbounded():
    """Eq. 9 and f = e^2: J >= area(Q_obs) h(x)^2 -> infinity as the agent nears r, the premise
    of Proposition 3 (J non-increasing then keeps the agent off the obstacle)."""
    J = [_J_near("quadratic", "paper", gap) for gap in (1e-1, 1e-2, 1e-3, 1e-4)]
    assert np.all(np.diff(J) > 0)
    area = np.count_nonzero(Discs([[6.0, 4.0]], [1.2]).masks(GRID).toarray()) * GRID.dV
    h = (2.0 - 0.3 - 1e-4) ** 3 / 1e-4
    assert J[-1] >= area * h**2


@pytest.mark.parametrize("kind, law", [("clipped", "paper"), ("positive", "paper"),
                                       ("quadratic", "capped"), ("clipped", "capped")])
def test_proposition3_premise_fails_for_bounded_combinations(kind, law):
    """Eq. 15 bounds f by floor^2 on obstacle cells, eq. 13 by 0, the capped barrier bounds h by
    M: J stays bounded as the agent nears r, so Proposition 3 cannot be invoked."""
    J = [_J_near(kind, law, gap) for gap in (1e-1, 1e-3, 1e-6, 1e-9)]
    free = _J_near(kind, law, 5.0)
    area = np.count_nonzero(Discs([[6.0, 4.0]], [1.2]).masks(GRID).toarray()) * GRID.dV
    bound = {"clipped": 10.0**2, "positive": 0.0, "quadratic": (1.0 + 5.0) ** 2}[kind]
    assert max(J) <= free + area * bound + 1e-9
    assert J[-1] == pytest.approx(J[-2], rel=1e-3)  # saturated, not growing


def _wall_mission(*, demand, dt, steps, guard, law="paper", kind="quadratic"):
    g = Grid.from_bounds([[0, 0], [10, 6]], 0.1)
    wall = PolygonObstacles([box([6.0, 0.0], [6.5, 6.0])], ["wall"])
    c = g.centres()
    d_star = np.where(np.hypot(c[:, 0] - 7.5, c[:, 1] - 3.0) < 1.0, demand, 0.0)
    sc = Scenario(g, wall, [Gaussian(peak=1.0, sigma=1.0)], np.array([[4.0, 3.0, 0.0]]),
                  StaticTask(d_star), weight=Weight(kind, floor=10.0),
                  obstacle_term=ObstacleTerm(0.2, 2.0, 5.0, barrier=law),
                  simulation=SimulationSettings(dt=dt, steps=steps, guard=guard))
    res = Simulation(sc).run(progress=False)
    return res, wall.signed_distance(res.p[:, 0, :2])


def test_proposition3_in_discrete_time_with_a_small_step():
    """Eq. 9 + eq. 12, guard off, dt = 5e-4: an agent pulled at a wall by demand behind it stops
    short of r (Proposition 3 realised by the Euler scheme when the step resolves the barrier)."""
    res, dist = _wall_mission(demand=200.0, dt=5e-4, steps=3000, guard=False)
    assert res.metrics["guard_interventions"] == 0
    assert np.all(np.isfinite(res.p))
    assert dist.min() > 0.2
    assert abs(dist[-1] - dist[-2]) < 1e-6  # at rest in front of the wall


def test_explicit_euler_with_the_paper_law_and_the_guard_keeps_r():
    """Eq. 9 + eq. 12 at the shipped dt: the slope (R - r)^3 / (x - r)^2 makes Euler overshoot;
    the guard shortens steps, so every recorded state stays >= r, with no crash and no NaN.
    (Without the guard the same drive, 10x stronger, crosses the wall even at dt = 5e-4.)"""
    for demand in (200.0, 2000.0):
        res, dist = _wall_mission(demand=demand, dt=0.05, steps=300, guard=True)
        assert np.all(np.isfinite(res.p)) and np.all(np.isfinite(res.u))
        assert dist.min() >= 0.2
        assert res.metrics["collisions"] == 0
        # the guard acted: the step-length rule (|step| <= r) holds the stiff oscillation
        assert res.metrics["guard_interventions"] > 0
    res, dist = _wall_mission(demand=2000.0, dt=5e-4, steps=3000, guard=False)
    assert dist.min() < 0.2  # what the guard is for


# ------------------------------------------------------- Proposition 4
def _clipping_floor(term, gap, D_on):
    # above the barrier h(gap) by half the largest coverage on the obstacle's cells: eq. 15 then
    # clips the cells where D exceeds that half (the ones nearest the agent) and keeps the others
    return float(term.law(np.array([gap]))[0][0]) + 0.5 * float(D_on.max())


@pytest.mark.parametrize("law", ["paper", "capped"])
@pytest.mark.parametrize("kind", ["quadratic", "clipped"])
@given(angle=st.integers(0, 359), gap=st.integers(35, 195).map(lambda c: c / 100.0),
       demand=st.sampled_from([0.0, 0.5]))
@example(angle=0, gap=0.6, demand=0.0)  # inside the capped law's dead band (0.3, 0.897]
@example(angle=90, gap=0.4, demand=0.0)
def test_proposition4_obstacle_term_points_away(law, kind, angle, gap, demand):
    """f_e <= 0 on Q_obs (eq. 12, and eq. 15 with a floor that clips some of its cells):
    u_obs is gamma (S p - c) / |S p - c| with gamma >= 0 (eq. 11)."""
    disc = Discs([[6.0, 4.0]], [1.2])
    on = disc.masks(GRID).toarray()[0] > 0
    a = math.radians(angle)
    p = np.array([[6.0 + (1.2 + gap) * math.cos(a), 4.0 + (1.2 + gap) * math.sin(a), 0.0]])
    assume(0.5 <= p[0, 0] <= 11.5 and 0.5 <= p[0, 1] <= 7.5)
    desc = Gaussian(sigma=0.5)
    term = ObstacleTerm(r=0.3, R=2.0, M=5.0, barrier=law)
    floor = (
        _clipping_floor(term, gap, desc.value(p[0], GRID.centres()[on]))
        if kind == "clipped"
        else 10.0
    )
    c = Controller(GRID, [desc], weight=Weight(kind, floor=floor), obstacle=term, obstacles=disc)
    t = c.evaluate(p, np.full(GRID.size, demand))
    fe = 2.0 * np.where(t.e > c.g, t.e, 0.0) if kind == "clipped" else 2.0 * t.e
    assert np.all(fe[on] <= 0)
    if kind == "clipped":  # the floor really clips: some cells, not all
        assert 0 < np.count_nonzero(fe[on] == 0) < np.count_nonzero(on)
    away = p[0, :2] - t.pairs.point[0]
    v = t.u_obs[0, :2]
    if np.linalg.norm(v) == 0:
        # gamma = 0 only where h' = 0 (capped plateau) or f_e = 0 on every obstacle cell
        _, slope = c.obstacle.law(np.array([gap]))
        assert slope[0] == 0 or np.all(fe[on] == 0)
        return
    cosang = v @ away / (np.linalg.norm(v) * np.linalg.norm(away))
    assert cosang == pytest.approx(1.0, abs=1e-9)


# ---------------------------------------------------- the switch-off diagnostic
def test_switch_off_depends_on_the_sum_of_barriers():
    """Finding 2: three agents 1.17 m from one box with the capped law (h = M = 5 each) sum to
    15 > floor = 10 on the box's cells, so f_e = 0 there and u_obs is off for all three, though
    each M < floor; the controller counts those pairs."""
    obst = Discs([[6.0, 4.0]], [1.0])
    c = Controller(GRID, [Gaussian(sigma=0.5)] * 3, weight=Weight("clipped", floor=10.0),
                   obstacle=ObstacleTerm(r=0.2, R=2.0, M=5.0, barrier="capped"), obstacles=obst)
    rho = 1.0 + 1.17
    p = np.array([[6.0 + rho * math.cos(a), 4.0 + rho * math.sin(a), 0.0] for a in (0.0, 2.1, 4.2)])
    t = c.evaluate(p, np.ones(GRID.size))
    assert np.all(t.u_obs == 0) and t.obstacle_switched_off == 3
    one = Controller(GRID, [Gaussian(sigma=0.5)], weight=Weight("clipped", floor=10.0),
                     obstacle=ObstacleTerm(r=0.2, R=2.0, M=5.0, barrier="capped"), obstacles=obst)
    t1 = one.evaluate(p[:1], np.ones(GRID.size))
    # alone, its barrier is M = 5 < floor, but on the capped plateau: slope 0, not counted
    assert t1.obstacle_switched_off == 0
    # the paper's law at 0.45 m: h = 1.75^3 / 0.25 = 21.4 > floor, slope != 0: switched off, counted
    paper = Controller(GRID, [Gaussian(sigma=0.5)], weight=Weight("clipped", floor=10.0),
                       obstacle=ObstacleTerm(r=0.2, R=2.0, M=5.0), obstacles=obst)
    t2 = paper.evaluate(np.array([[6.0 + 1.0 + 0.45, 4.0, 0.0]]), np.ones(GRID.size))
    assert np.all(t2.u_obs == 0) and t2.obstacle_switched_off == 1
    quad = Controller(GRID, [Gaussian(sigma=0.5)], weight=Weight("quadratic"),
                      obstacle=ObstacleTerm(r=0.2, R=2.0, M=5.0), obstacles=obst)
    t3 = quad.evaluate(np.array([[6.0 + 1.0 + 0.45, 4.0, 0.0]]), np.ones(GRID.size))
    assert np.any(t3.u_obs != 0) and t3.obstacle_switched_off == 0


def test_switch_off_is_reported_in_metrics():
    """A mission that drives an agent at the wall with eq. 15 records the switched-off states."""
    res, dist = _wall_mission(demand=2000.0, dt=0.05, steps=100, guard=True, kind="clipped")
    m = res.metrics
    assert m["obstacle_term_switched_off_steps"] > 0
    assert m["obstacle_term_switched_off_pairs"] >= m["obstacle_term_switched_off_steps"]
    assert dist.min() >= 0.2
    res, _ = _wall_mission(demand=2000.0, dt=0.05, steps=100, guard=True, kind="quadratic")
    assert res.metrics["obstacle_term_switched_off_steps"] == 0


def test_quadratic_weight_repulsion_grows_toward_r_clipped_switches_off():
    """Eq. 9: with eq. 12 |u_obs| grows as the agent nears r; with eq. 15 it vanishes once
    h exceeds floor - D (Finding 2)."""
    norms = {}
    for kind in ("clipped", "quadratic"):
        c = Controller(
            GRID,
            [Gaussian(sigma=0.5)],
            weight=Weight(kind, floor=3.0),
            obstacle=ObstacleTerm(r=0.3, R=2.0, M=5.0),
            obstacles=Discs([[6.0, 4.0]], [1.2]),
        )
        norms[kind] = [np.linalg.norm(c.evaluate(np.array([[6.0 + 1.2 + gap, 4.0, 0.0]]),
                                                 np.zeros(GRID.size)).u_obs[0])
                       for gap in (1.5, 1.0, 0.6, 0.45, 0.35)]
    assert np.all(np.diff(norms["quadratic"]) > 0)
    assert norms["clipped"][0] > 0 and norms["clipped"][-1] == 0.0
