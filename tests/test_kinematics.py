"""Robot kinematics (descswarm_geo.kinematics, issue 13): the look-ahead mapping, exact arcs,
the guard on arcs, no sideways motion, mixed swarms, 3-D z limit, the map key, the outputs, and
an independent integrator (solve_ivp; IR-SIM when installed)."""

import copy
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from test_mapfile import BASE

from descswarm_geo import Grid, MapError
from descswarm_geo.descriptors import Gaussian, SigmoidFOV
from descswarm_geo.errors import ConfigError
from descswarm_geo.geometry.planar import PolygonObstacles, box
from descswarm_geo.kinematics import (
    Kinematics,
    SingleIntegrator,
    Unicycle,
    arc,
    arc_displacement,
    sinc,
    unicycle_command,
)
from descswarm_geo.mapfile import apply_overrides
from descswarm_geo.scenario import Scenario, SimulationSettings
from descswarm_geo.simulation import Simulation
from descswarm_geo.spec import validate
from descswarm_geo.tasks import StaticTask

ROOT = Path(__file__).resolve().parents[1]
UNI = {"unicycle": {"v_max": 1.5, "omega_max": 2.0, "lookahead": 0.4}}


def _example():
    path = ROOT / "examples" / "unicycle_compare.py"
    spec = importlib.util.spec_from_file_location("examples_unicycle_compare", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _mission(kinematics, *, states, wall=True, steps=30, dt=0.05, descs=None, guard=True):
    """A small 2-D mission: demand right of x = 4, an optional wall across it at x = 5."""
    from descswarm_geo.controller import ObstacleTerm

    grid = Grid.from_bounds([[0, 0], [10, 6]], 0.25)
    obstacles = PolygonObstacles([box(np.array([5.0, 1.5]), np.array([5.3, 4.5]))] if wall else [])
    demand = np.where(grid.centres()[:, 0] > 4.0, 2.0, 0.0)
    N = len(states)
    return Scenario(
        grid,
        obstacles,
        descs or [Gaussian(sigma=1.0)] * N,
        np.asarray(states, dtype=float),
        StaticTask(demand),
        obstacle_term=ObstacleTerm(r=0.2, R=1.5) if wall else None,
        simulation=SimulationSettings(dt=dt, steps=steps, guard=guard),
        kinematics=kinematics,
    )


# ---------------------------------------------------------------- the mapping
def test_v_is_the_command_along_the_heading_and_omega_its_lateral_part_over_l():
    th = np.array([0.0, 0.7, -2.0, math.pi / 2])
    u = np.array([[0.3, 0.0], [0.2, -0.1], [-0.05, 0.04], [0.1, 0.2]])
    ut = np.array([0.0, 0.05, -0.1, 0.0])
    v, w = unicycle_command(th, u, ut, lookahead=0.5, v_max=10.0, omega_max=10.0)
    e = np.stack([np.cos(th), np.sin(th)], axis=1)
    n = np.stack([-np.sin(th), np.cos(th)], axis=1)
    np.testing.assert_allclose(v, np.einsum("ij,ij->i", e, u), rtol=0, atol=1e-15)
    np.testing.assert_allclose(w, np.einsum("ij,ij->i", n, u) / 0.5 + ut, rtol=0, atol=1e-15)
    # unclipped, the look-ahead point p + l e moves with u_xy + l u_theta n
    q_dot = v[:, None] * e + 0.5 * w[:, None] * n
    np.testing.assert_allclose(q_dot, u + 0.5 * ut[:, None] * n, atol=1e-15)
    # a command straight along the heading gives no turn; straight sideways, no speed
    v, w = unicycle_command(np.array([0.3]), np.array([[math.cos(0.3), math.sin(0.3)]]),
                            np.zeros(1), lookahead=0.2, v_max=5.0, omega_max=5.0)
    assert abs(w[0]) < 1e-15 and v[0] == pytest.approx(1.0, abs=1e-15)
    v, w = unicycle_command(np.array([0.0]), np.array([[0.0, 0.1]]), np.zeros(1),
                            lookahead=0.2, v_max=5.0, omega_max=5.0)
    assert v[0] == 0.0 and w[0] == pytest.approx(0.5)


def test_limits_clip_v_and_omega_and_reverse_false_never_backs_up():
    th = np.zeros(4)
    u = np.array([[5.0, 0.0], [-5.0, 0.0], [0.0, 9.0], [-0.2, -9.0]])
    v, w = unicycle_command(th, u, np.zeros(4), lookahead=0.5, v_max=1.0, omega_max=2.0)
    assert v.tolist() == [1.0, -1.0, 0.0, -0.2] and w.tolist() == [0.0, 0.0, 2.0, -2.0]
    v, _ = unicycle_command(th, u, np.zeros(4), lookahead=0.5, v_max=1.0, omega_max=2.0,
                            reverse=False)
    assert v.tolist() == [1.0, 0.0, 0.0, 0.0]
    # per-agent limits broadcast
    v, w = unicycle_command(th[:2], u[:2], np.array([3.0, -3.0]), lookahead=np.array([1.0, 2.0]),
                            v_max=np.array([2.0, 0.5]), omega_max=np.array([1.0, 0.25]),
                            reverse=np.array([True, False]))
    assert v.tolist() == [2.0, 0.0] and w.tolist() == [1.0, -0.25]


@pytest.mark.parametrize("field, value", [("v_max", 0.0), ("omega_max", -1.0),
                                          ("lookahead", math.inf), ("vz_max", math.nan)])
def test_unicycle_parameters_are_positive_and_finite(field, value):
    params = {"v_max": 1.0, "omega_max": 1.0, "lookahead": 0.3, field: value}
    with pytest.raises(ConfigError, match=f"kinematics.unicycle.{field}: must be"):
        Unicycle(**params)


# --------------------------------------------------------------- exact arcs
def test_arc_is_the_closed_form_and_the_limit_of_fine_euler():
    rng = np.random.default_rng(3)
    K = 20
    th = rng.uniform(-math.pi, math.pi, K)
    v = rng.uniform(-2, 2, K)
    w = rng.uniform(-3, 3, K)
    tau = 0.3
    d = arc_displacement(th, v, w, tau)
    closed = np.stack([v / w * (np.sin(th + w * tau) - np.sin(th)),
                       -v / w * (np.cos(th + w * tau) - np.cos(th))], axis=1)
    np.testing.assert_allclose(d, closed, rtol=0, atol=1e-14)
    # explicit Euler with n substeps converges to it at first order, and its Richardson
    # extrapolation (errors c1 h + c2 h^2 + ..., two levels) is a reference to 1e-9
    def euler(n):
        s, h = np.stack([np.zeros(K), np.zeros(K), th], axis=1), tau / n
        for _ in range(n):
            s = s + h * np.stack([v * np.cos(s[:, 2]), v * np.sin(s[:, 2]), w], axis=1)
        return s[:, :2]

    e1, e2, e4 = euler(500), euler(1000), euler(2000)
    err = [np.abs(e - d).max() for e in (e1, e2, e4)]
    assert 1.8 < err[0] / err[1] < 2.2 and 1.8 < err[1] / err[2] < 2.2
    assert np.abs((8 * e4 - 6 * e2 + e1) / 3 - d).max() < 1e-9
    # heading: exact, wrapped
    s = arc(np.stack([np.zeros(K), np.zeros(K), th], axis=1), v, w, tau)
    np.testing.assert_allclose(np.exp(1j * s[:, 2]), np.exp(1j * (th + w * tau)), atol=1e-15)
    assert np.all((s[:, 2] > -math.pi) & (s[:, 2] <= math.pi))


def test_small_turns_are_accurate_and_zero_turn_is_a_straight_line():
    # across the switch to the series (|a| = 1e-4) and down to 0, against 40-digit values
    a = np.array([0.0, 1e-12, 1e-8, 9.99e-5, 1.001e-4, 1e-3, 0.5])
    exact = np.array([1.0] + [float(_sinc_mp(x)) for x in a[1:]])
    np.testing.assert_allclose(sinc(a), exact, rtol=2e-16, atol=0)
    d = arc_displacement(np.array([0.4]), np.array([2.0]), np.array([0.0]), 0.5)
    np.testing.assert_allclose(d, [[math.cos(0.4), math.sin(0.4)]], atol=1e-15)
    # continuity: omega -> 0 approaches the straight step smoothly
    d2 = arc_displacement(np.array([0.4]), np.array([2.0]), np.array([1e-10]), 0.5)
    assert np.abs(d2 - d).max() < 1e-10


def _sinc_mp(x):
    from decimal import Decimal, getcontext

    getcontext().prec = 40
    x = Decimal(x)
    term, total, k = x, Decimal(0), 1
    while abs(term) > Decimal(10) ** -45:  # sin x by its series, then / x
        total += term
        term = -term * x * x / ((2 * k) * (2 * k + 1))
        k += 1
    return total / x


# ------------------------------------------------------------ in a mission
def test_a_unicycle_never_moves_sideways_and_keeps_its_limits():
    kin = [Unicycle(v_max=0.8, omega_max=1.5, lookahead=0.3)] * 2
    sc = _mission(kin, states=[[1.0, 4.5, 1.0], [1.5, 1.0, -2.5]], steps=40)
    res = Simulation(sc).run(progress=False)
    th = res.p[:-1, :, 2]
    u = res.u[:-1]
    assert np.abs(u[..., 0] * np.sin(th) - u[..., 1] * np.cos(th)).max() < 1e-15
    # the step itself: its chord lies along the heading at mid-arc, its length |v| dt sinc
    mid = th + res.omega[:-1] * 0.05 / 2
    d = np.diff(res.p[:, :, :2], axis=0)
    assert np.abs(d[..., 0] * np.sin(mid) - d[..., 1] * np.cos(mid)).max() < 1e-15
    assert np.abs(res.v).max() <= 0.8 and np.abs(res.omega).max() <= 1.5
    assert np.abs(res.v).max() == 0.8  # the limit is reached in this mission
    assert res.metrics["max_abs_v"] == 0.8 and res.metrics["max_abs_omega"] <= 1.5
    assert res.metrics["collisions"] == 0 and res.J[-1] < res.J[0]
    # the recorded turn rate is the applied heading rate
    np.testing.assert_allclose(res.u[..., 2], res.omega, rtol=0, atol=0)
    # path length: the arcs' lengths
    np.testing.assert_allclose(res.metrics["path_length"],
                               (np.abs(res.v[:-1]) * 0.05).sum(axis=0), rtol=1e-12)


def test_mixed_swarm_single_integrators_are_bit_for_bit_euler():
    kin = [Unicycle(v_max=1.0, omega_max=2.0, lookahead=0.3), SingleIntegrator()]
    states = [[1.0, 4.5, 0.0], [1.5, 1.0, 0.5]]
    res = Simulation(_mission(kin, states=states, wall=False, steps=20)).run(progress=False)
    assert np.isnan(res.v[:, 1]).all() and np.isnan(res.omega[:, 1]).all()
    assert np.isfinite(res.v[:, 0]).all()
    si = res.p[:-1, 1] + 0.05 * res.u[:-1, 1]
    assert np.array_equal(res.p[1:, 1, :2], si[:, :2])
    # and the same single integrator alone (no unicycle in the swarm) moves the same at step 0
    alone = Simulation(_mission(None, states=states, wall=False, steps=1)).run(progress=False)
    assert np.array_equal(alone.u[0, 1], res.u[0, 1]) and alone.v is None
    # without any unicycle nothing new is recorded
    assert "max_abs_v" in alone.metrics and alone.metrics["max_abs_v"] is None


def test_guard_shortens_the_arc_with_the_same_v_omega_ratio():
    # heading straight at the wall, fast: the guard must shorten the step
    kin = [Unicycle(v_max=30.0, omega_max=40.0, lookahead=0.3)]
    sc = _mission(kin, states=[[4.4, 3.4, 0.3]], steps=1, dt=0.05)
    sim = Simulation(sc)
    _, body_cmd = sim.kinematics.apply(sim.state, sim._cap(sim._terms.u))
    u = sim.applied_velocity()
    body = sim._applied[1]
    scale = body[0, 0] / body_cmd[0, 0]
    assert 0 < scale < 1 and sim.guard_interventions == 1
    assert body[0, 1] == pytest.approx(scale * body_cmd[0, 1], rel=1e-15)  # same ratio
    before = sim.state.copy()
    sim.step(u)
    # the guarded state is on the commanded arc, a fraction `scale` of the way along it
    on_arc = arc(before, np.array([body_cmd[0, 0]]), np.array([body_cmd[0, 1]]), 0.05 * scale)
    np.testing.assert_allclose(sim.state, on_arc, atol=1e-13)
    assert sc.obstacles.signed_distance(sim.state[:, :2])[0] >= 0.2
    # and the whole mission stays clear of the wall
    res = Simulation(_mission(kin, states=[[4.4, 3.4, 0.3]], steps=30)).run(progress=False)
    assert res.metrics["min_obstacle_distance"] >= 0.2 and res.metrics["guard_interventions"] > 0


def test_fov_agent_looks_where_its_body_points():
    desc = SigmoidFOV(range=3.0, steepness=2.0, fov=math.radians(90), angular_steepness=6.0)
    kin = [Unicycle(v_max=1.0, omega_max=1.0, lookahead=0.3)]
    sc = _mission(kin, states=[[2.0, 3.0, 2.5]], wall=False, steps=10, descs=[desc])
    sim = Simulation(sc)
    res = sim.run(progress=False)
    # the heading turns only through omega: theta_{k+1} = theta_k + omega_k dt
    dth = np.angle(np.exp(1j * (np.diff(res.p[:, 0, 2]) - res.omega[:-1, 0] * 0.05)))
    assert np.abs(dth).max() < 1e-15 and np.abs(res.omega[:-1, 0]).max() > 0


def test_3d_unicycle_moves_in_the_horizontal_plane_and_z_is_speed_limited():
    grid = Grid.from_bounds([[0, 0, 0], [6, 6, 4]], 0.5)
    demand = np.where(grid.centres()[:, 2] > 3.0, 1.0, 0.0)
    kin = [Unicycle(v_max=0.8, omega_max=1.0, lookahead=0.3, vz_max=0.1), SingleIntegrator()]
    sc = Scenario(grid, None, [Gaussian(sigma=1.0)] * 2,
                  np.array([[2.0, 2.0, 1.0, 0.4], [4.0, 4.0, 1.0, 0.0]]), StaticTask(demand),
                  simulation=SimulationSettings(dt=0.1, steps=10), kinematics=kin)
    res = Simulation(sc).run(progress=False)
    assert np.abs(res.u[:, 0, 2]).max() == pytest.approx(0.1)  # the limit binds
    assert np.abs(res.u[:, 1, 2]).max() > 0.1  # the single integrator is not limited
    np.testing.assert_allclose(np.diff(res.p[:, 0, 2]), 0.1 * res.u[:-1, 0, 2], atol=1e-15)
    th = res.p[:-1, 0, 3]
    assert np.abs(res.u[:-1, 0, 0] * np.sin(th) - res.u[:-1, 0, 1] * np.cos(th)).max() < 1e-15
    with pytest.raises(ConfigError, match="vz_max"):
        Kinematics([Unicycle(v_max=1.0, omega_max=1.0, lookahead=0.3)], 3)


def test_an_outside_velocity_is_read_along_the_heading():
    kin = Kinematics([Unicycle(v_max=1.0, omega_max=1.0, lookahead=0.3)], 2)
    body = kin.body_of(np.array([[0.0, 0.0, 0.0]]), np.array([[0.5, 0.3, 0.2]]))
    assert body[0].tolist() == [0.5, 0.2, 0.0]
    assert Kinematics(None, 2, 3).apply(np.zeros((3, 3)), u := np.ones((3, 3)))[0] is u


# -------------------------------------------------------------- the map key
def _with(kin, *, at="agents[0]"):
    return apply_overrides(copy.deepcopy(BASE), {f"{at}.kinematics": kin})


def test_map_key_builds_each_agents_model(tmp_path):
    from test_mapfile import write

    from descswarm_geo.mapfile import load_map

    raw = _with(UNI)
    raw = apply_overrides(raw, {"agents[2].kinematics": {"unicycle": {
        "v_max": 1.0, "omega_max": 1.0, "lookahead": 0.2, "reverse": False}}})
    sc = load_map(write(tmp_path, raw))
    kinds = [type(k).__name__ for k in sc.kinematics]
    assert kinds == ["Unicycle", "SingleIntegrator"] + ["Unicycle"] * 4
    assert sc.kinematics[0] == Unicycle(v_max=1.5, omega_max=2.0, lookahead=0.4)
    assert sc.kinematics[2].reverse is False
    assert sc.resolved["agents"][1]["kinematics"] == "single_integrator"
    assert sc.resolved["agents"][0]["kinematics"]["unicycle"]["reverse"] is True
    # resolved.yaml loads back to the same models
    again = load_map(write(tmp_path, sc.resolved, "resolved.yaml"))
    assert again.kinematics == sc.kinematics
    # the default: no model list at all (today's runner path)
    assert load_map(write(tmp_path, copy.deepcopy(BASE), "plain.yaml")).kinematics is None


@pytest.mark.parametrize(
    "kin, message",
    [
        ("unicycle", "agents[0].kinematics: a unicycle needs its limits"),
        ("bicycle", ("agents[0].kinematics: expected single_integrator or {unicycle: {...}}, "
                     "got 'bicycle'")),
        (3, "agents[0].kinematics: expected single_integrator or a mapping"),
        ({"unicycle": {"v_max": 1, "omega_max": 1}},
         "agents[0].kinematics.unicycle.lookahead: missing required key"),
        ({"unicycle": {**UNI["unicycle"], "v_max": -1}},
         "agents[0].kinematics.unicycle.v_max: must be > 0, got -1"),
        ({"unicycle": {**UNI["unicycle"], "lookahead": 0}},
         "agents[0].kinematics.unicycle.lookahead: must be > 0, got 0"),
        ({"unicycle": {**UNI["unicycle"], "omega_max": 1e300}},
         "agents[0].kinematics.unicycle.omega_max: must be <="),
        ({"unicycle": {**UNI["unicycle"], "reverse": "no"}},
         "agents[0].kinematics.unicycle.reverse: expected true or false"),
        ({"unicycle": {**UNI["unicycle"], "vz_max": 1.0}},
         "agents[0].kinematics.unicycle.vz_max: only a 3-D unicycle"),
        ({"unicycle": {**UNI["unicycle"], "speed": 1.0}},
         "agents[0].kinematics.unicycle.speed: unknown key"),
    ],
)
def test_kinematics_mistakes_name_the_key_path(kin, message):
    with pytest.raises(MapError) as info:
        validate(_with(kin), file="maps/x.yaml")
    assert str(info.value).startswith(f"maps/x.yaml: {message}"), str(info.value)


def test_random_groups_take_kinematics_and_3d_needs_vz_max():
    spec = validate(_with(UNI, at="agents[2]"), file="m.yaml")
    assert spec.agents[2].kinematics.unicycle.v_max == 1.5
    raw = {"domain": {"bounds": [[0, 0, 0], [4, 4, 4]], "resolution": 0.5},
           "agents": [{"position": [1, 1, 1], "descriptor": {"type": "gaussian", "sigma": 1},
                       "kinematics": UNI}]}
    with pytest.raises(MapError, match=r"agents\[0\]\.kinematics\.unicycle\.vz_max: missing"):
        validate(raw, file="m.yaml")
    raw["agents"][0]["kinematics"] = {"unicycle": {**UNI["unicycle"], "vz_max": 0.2}}
    assert validate(raw, file="m.yaml").agents[0].kinematics.unicycle.vz_max == 0.2


# ------------------------------------------------------------------ outputs
def test_outputs_v_omega_metrics_and_heading_arrows(tmp_path):
    from descswarm_geo.plotting import MissionView
    from descswarm_geo.plotting.mission import mission_figure
    from descswarm_geo.rundir import load_run, mission_view, save_run

    kin = [Unicycle(v_max=1.0, omega_max=2.0, lookahead=0.3), SingleIntegrator()]
    sc = _mission(kin, states=[[1.0, 4.5, 0.0], [1.5, 1.0, 0.5]], wall=False, steps=6)
    res = Simulation(sc).run(progress=False)
    save_run(res, tmp_path / "run", plots=False)
    run = load_run(tmp_path / "run")
    assert run.arrays["v"].shape == run.arrays["omega"].shape == (7, 2)
    assert np.array_equal(run.arrays["v"], res.v, equal_nan=True)
    assert run.metrics["max_abs_v"] == float(np.nanmax(np.abs(res.v)))
    assert len(run.metrics["path_length"]) == 2
    view = mission_view(sc, run.arrays)
    assert view.headings.tolist() == [True, False]
    fig = mission_figure(view, background="none")
    quivers = [c for c in fig.axes[0].collections if type(c).__name__ == "Quiver"]
    assert len(quivers) == 1 and len(quivers[0].U) == 7  # every step of 7 states
    # a damaged v is refused with the file's name, not drawn
    from descswarm_geo.rundir import check_arrays

    with pytest.raises(MapError, match=r"run/trajectory.npz: v: expected floats of shape \(7, 2\)"):
        check_arrays("run/trajectory.npz", {**run.arrays, "v": np.zeros(3)})
    with pytest.raises(ConfigError, match="MissionView.headings"):
        MissionView(sc.grid, None, t=res.t, p=res.p, headings=np.array([1, 0]))


# ------------------------------------------------------- independent checks
def test_poses_match_an_independent_integrator_to_1e_9():
    kin = [Unicycle(v_max=1.2, omega_max=2.5, lookahead=0.25)]
    res = Simulation(_mission(kin, states=[[1.5, 1.0, -2.5]], steps=40)).run(progress=False)
    assert np.abs(res.omega[:-1, 0]).max() > 0.5  # it does turn
    out = _example().independent_check(res, 0, substeps=())
    assert out["solve_ivp"] < 1e-9


def test_ir_sim_euler_converges_to_our_poses():
    if _example()._irsim_kinematics() is None:
        pytest.skip("IR-SIM is not installed (pip install descswarm_geo[irsim])")
    kin = [Unicycle(v_max=1.2, omega_max=2.5, lookahead=0.25)]
    res = Simulation(_mission(kin, states=[[1.5, 1.0, -2.5]], steps=15)).run(progress=False)
    out = _example().independent_check(res, 0, substeps=(1, 10, 100))
    e1, e10, e100 = out["irsim_1"], out["irsim_10"], out["irsim_100"]
    # IR-SIM steps by explicit Euler: first order, so 10 x the substeps, 1/10 the error
    assert 1e-7 < e100 < 1e-4 and 8 < e1 / e10 < 12 and 8 < e10 / e100 < 12


def test_unicycle_compare_example_checks_hold_on_a_short_run():
    out = _example().main(steps=12)
    for name in ("fig3", "fig6a"):
        assert all(out[name]["checks"].values()), out[name]["checks"]
        assert out[name]["unicycle"]["J_final"] < out[name]["unicycle"]["J_initial"]


def test_guard_keeps_unicycles_apart_on_their_arcs():
    from descswarm_geo.controller import CollisionTerm

    grid = Grid.from_bounds([[0, 0], [8, 8]], 0.25)
    spot = np.linalg.norm(grid.centres() - 4.0, axis=1) < 1.0
    kin = [Unicycle(v_max=3.0, omega_max=3.0, lookahead=0.3, reverse=False)] * 2 + [
        SingleIntegrator()]
    sc = Scenario(grid, PolygonObstacles([]), [Gaussian(sigma=0.7)] * 3,
                  np.array([[3.0, 4.1, 0.2], [5.0, 3.9, 3.0], [4.0, 5.2, -1.0]]),
                  StaticTask(np.where(spot, 3.0, 0.0)),
                  collision_term=CollisionTerm(omega=1.0, r=0.6, R=0.8, D=6.0, d=9.0),
                  simulation=SimulationSettings(dt=0.2, steps=25), kinematics=kin)
    res = Simulation(sc).run(progress=False)
    assert res.metrics["guard_interventions"] > 0
    assert res.metrics["min_pair_distance"] >= 0.6
    assert np.nanmin(res.v) >= 0.0 and np.nanmax(res.v) <= 3.0  # reverse: false
    th = res.p[:-1, :2, 2]
    u = res.u[:-1, :2]
    assert np.abs(u[..., 0] * np.sin(th) - u[..., 1] * np.cos(th)).max() < 1e-15
    assert res.J[-1] < res.J[0]
