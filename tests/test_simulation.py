"""Mission runner: recording, guard, speed cap, early stop, deadlock, interrupts, run files."""

import copy
import gc
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from guard_spy import count_obstacle_queries
from test_mapfile import BASE

from descswarm_geo.errors import DivergenceError
from descswarm_geo.fileio import atomic_write
from descswarm_geo.mapfile import apply_overrides, load_map
from descswarm_geo.rundir import load_run, save_run
from descswarm_geo.simulation import Simulation, frozen_heap

QUICK = apply_overrides(
    BASE, {"simulation.steps": 30, "simulation.dt": 0.05, "domain.resolution": 0.25}
)


def scenario(tmp_path, data=QUICK, **over):
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(apply_overrides(data, over)))
    return load_map(p)


def test_recorded_terms_match_fresh_evaluation(tmp_path):
    """Terms at index k are those of a fresh controller evaluation at state k."""
    sc = scenario(tmp_path)
    res = Simulation(sc).run(progress=False)
    T = res.steps + 1
    assert res.p.shape == (T, sc.n_agents, 3) and res.J.shape == (T,)
    ctrl = sc.controller(sc.obstacles)
    z = sc.task.initial_state(sc.grid)
    for k in range(T):
        t = ctrl.evaluate(res.p[k], sc.task.target(sc.grid, z))
        for name in ("u_task", "u_obs", "u_ca"):
            assert np.allclose(getattr(res, name)[k], getattr(t, name),
                               rtol=1e-10, atol=1e-12), (k, name)
        assert res.J[k] == pytest.approx(t.J, rel=1e-12)
        if k + 1 < T:  # explicit Euler with the applied velocity
            z = sc.task.advance(z, t.D, sc.simulation.dt)
            nxt = res.p[k] + sc.simulation.dt * res.u[k]
            assert np.allclose(res.p[k + 1][:, :2], nxt[:, :2])
    assert np.allclose(res.task_state, z)
    # the final fields are those of the last state, and stay so when the simulation goes on
    final = res.final_coverage.copy()
    assert np.allclose(final, t.D, rtol=1e-10, atol=1e-12) and np.allclose(res.final_dstar, t.dstar)
    sim = Simulation(sc)
    res2 = sim.run(steps=3, progress=False)
    kept = res2.final_coverage.copy(), res2.final_dstar.copy()
    sim.run(steps=3, progress=False)
    assert (np.array_equal(res2.final_coverage, kept[0])
            and np.array_equal(res2.final_dstar, kept[1]))


def test_guard_keeps_agents_r_away_even_when_dt_is_huge(tmp_path):
    """With a large dt an unguarded agent jumps into the obstacle; the guard stops it at r."""
    data = copy.deepcopy(QUICK)
    data["obstacles"] = [{"box": {"min": [6, 0], "max": [7, 10]}}]
    data["agents"] = [{"position": [4.0, 5.0], "descriptor": {"type": "gaussian", "sigma": 1.0}}]
    data["task"] = {
        "type": "static",
        "demand": [{"box": {"min": [7, 0], "max": [20, 10]}, "value": 5.0}],
    }
    data["controller"]["collision"] = None
    data["controller"]["obstacle"] = {"r": 0.5, "R": 1.0, "M": 5.0}
    data["simulation"].update(dt=2.0, steps=40)
    res_off = Simulation(scenario(tmp_path, data, **{"simulation.guard": False})).run(
        progress=False
    )
    res_on = Simulation(scenario(tmp_path, data)).run(progress=False)
    assert res_off.metrics["min_obstacle_distance"] < 0.5
    assert res_on.metrics["min_obstacle_distance"] >= 0.5 - 1e-12
    assert res_on.metrics["guard_interventions"] > 0
    step = np.linalg.norm(np.diff(res_on.p[:, 0, :2], axis=0), axis=1)
    assert step.max() <= 0.5 + 1e-12  # no step longer than r


def test_guard_keeps_agents_apart(tmp_path):
    data = copy.deepcopy(QUICK)
    data["obstacles"] = []
    data["agents"] = [
        {"position": [4.0, 5.0], "descriptor": {"type": "gaussian", "sigma": 1.0}},
        {"position": [6.0, 5.0], "descriptor": {"type": "gaussian", "sigma": 1.0}},
    ]
    data["task"] = {
        "type": "static",
        "demand": [{"circle": {"center": [5, 5], "radius": 0.6}, "value": 30.0}],
    }
    data["controller"]["collision"] = {"omega": 1e-6, "r": 0.8, "R": 0.9, "D": 10.0, "d": 30.0,
                                       "M": 1.0}
    data["simulation"].update(dt=0.2, steps=60)
    res = Simulation(scenario(tmp_path, data)).run(progress=False)
    assert res.metrics["min_pair_distance"] >= 0.8 - 1e-12
    assert res.metrics["guard_interventions"] > 0


def test_max_speed_caps_position_velocity(tmp_path):
    res = Simulation(scenario(tmp_path, **{"simulation.max_speed": 0.05})).run(progress=False)
    assert np.linalg.norm(res.u[:, :, :2], axis=2).max() <= 0.05 * (1 + 1e-12)


def test_stop_when_cost_below_stops_early(tmp_path):
    sc = scenario(tmp_path)
    J0 = Simulation(sc).run(steps=0, progress=False).J[0]
    res = Simulation(
        scenario(tmp_path, **{"simulation.stop_when": {"cost_below": float(J0 * 0.999)}})
    ).run(progress=False)
    assert res.metrics["stopped"] == "cost_below" and res.steps < 30


def test_deadlock_reported_when_still_and_cost_high(tmp_path):
    """One agent pressed against a wall with the demand behind it: still, J high (Fig. 5)."""
    data = copy.deepcopy(QUICK)
    data["obstacles"] = [{"box": {"min": [6, 0], "max": [7, 10]}}]
    data["agents"] = [{"position": [5.0, 5.0], "descriptor": {"type": "gaussian", "sigma": 1.0}}]
    data["task"] = {
        "type": "static",
        "demand": [{"box": {"min": [7, 0], "max": [20, 10]}, "value": 1.0}],
    }
    data["controller"]["collision"] = None
    data["controller"]["weight"] = {"kind": "quadratic"}
    data["controller"]["obstacle"] = {"r": 0.3, "R": 1.5, "M": 100.0}
    data["simulation"].update(dt=0.05, steps=400, stop_when={"speed_below": 1e-4, "patience": 20})
    res = Simulation(scenario(tmp_path, data)).run(progress=False)
    assert res.metrics["deadlock"] is True and res.metrics["stopped"] == "speed_below"
    assert res.J[-1] > 0.5 * res.J[0]


def test_keyboard_interrupt_keeps_what_was_simulated(tmp_path, monkeypatch):
    sc = scenario(tmp_path)
    sim = Simulation(sc)
    real = sim.step
    calls = {"n": 0}

    def flaky(u=None):
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt
        return real(u)

    monkeypatch.setattr(sim, "step", flaky)
    res = sim.run(progress=False)
    assert res.interrupted and res.steps == 6 and res.metrics["stopped"] == "interrupted"
    out = tmp_path / "run"
    save_run(res, out, plots=False)
    run = load_run(out)
    assert run.arrays["p"].shape[0] == 7 and run.metrics["interrupted"] is True


def test_frozen_heap_freezes_what_is_alive_and_thaws_only_its_own_freeze():
    """Objects alive at entry are out of the collector's passes inside, back after; a heap
    the caller froze stays frozen, and a disabled collector is left alone."""
    assert gc.get_freeze_count() == 0
    with frozen_heap():
        assert gc.get_freeze_count() > 0
        gc.collect()  # collects young objects only; what was alive at entry stays frozen
        assert gc.get_freeze_count() > 0
    assert gc.get_freeze_count() == 0
    with pytest.raises(RuntimeError), frozen_heap():  # an exception thaws too
        raise RuntimeError
    assert gc.get_freeze_count() == 0
    gc.freeze()
    try:
        before = gc.get_freeze_count()
        with frozen_heap():
            pass
        assert gc.get_freeze_count() == before  # the caller's freeze is its own
    finally:
        gc.unfreeze()
    gc.disable()
    try:
        with frozen_heap():
            assert gc.get_freeze_count() == 0
    finally:
        gc.enable()


def test_run_steps_with_the_old_heap_frozen_and_thaws_it_however_it_ends(tmp_path, monkeypatch):
    """Simulation.run keeps the objects alive before it out of the collector's full passes
    (the step loop allocates shapely points every step) and thaws them when it returns, is
    interrupted or diverges."""
    sc = scenario(tmp_path, **{"simulation.steps": 5})
    seen = []

    def stop():
        seen.append(gc.get_freeze_count())
        return False

    Simulation(sc).run(progress=False, stop=stop)
    assert len(seen) == 5 and min(seen) > 0 and gc.get_freeze_count() == 0
    sim = Simulation(sc)
    monkeypatch.setattr(sim, "step", lambda u=None: (_ for _ in ()).throw(KeyboardInterrupt))
    assert sim.run(progress=False).interrupted and gc.get_freeze_count() == 0
    sim = Simulation(sc)

    def diverge(u=None):
        raise DivergenceError("test")

    monkeypatch.setattr(sim, "step", diverge)
    with pytest.raises(DivergenceError):
        sim.run(progress=False)
    assert gc.get_freeze_count() == 0


def test_run_files_and_atomic_write(tmp_path):
    res = Simulation(scenario(tmp_path)).run(progress=False)
    out = tmp_path / "run"
    save_run(res, out, plots=False)
    run = load_run(out)
    assert run.dir == out
    for key in ("t", "p", "u_task", "u_obs", "u_ca", "u", "J_df", "J_ca", "J"):
        assert np.array_equal(run.arrays[key], getattr(res, key))
    assert run.metrics["steps"] == 30 and "versions" in run.metrics
    json.dumps(run.metrics)
    assert load_map(out / "resolved.yaml").n_agents == res.scenario.n_agents
    # an exception while writing leaves the previous file intact and no temp file
    target = out / "metrics.json"
    before = target.read_text()
    with pytest.raises(RuntimeError), atomic_write(target, "w") as fh:
        fh.write("{ half")
        raise RuntimeError("disk on fire")
    assert target.read_text() == before
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_unknown_obstacle_is_ignored_by_controller_but_counted_in_3d(tmp_path):
    """``known: false`` with detection off: the controller never sees it; the metrics do."""
    data = {
        "domain": {"bounds": [[0, 0, 0], [8, 4, 4]], "resolution": 0.5},
        "obstacles": [
            {"box": {"min": [4, 0, 0], "max": [5, 4, 4]}, "known": False},
            {"sphere": {"center": [2, 3, 3], "radius": 0.5}},
        ],
        "task": {
            "type": "static",
            "demand": [{"box": {"min": [5, 0, 0], "max": [8, 4, 4]}, "value": 3.0}],
        },
        "agents": [{"position": [3.0, 2.0, 2.0], "descriptor": {"type": "gaussian", "sigma": 0.8}}],
        "controller": {"obstacle": {"r": 0.2, "R": 1.0, "M": 5.0}},
        "simulation": {"dt": 0.1, "steps": 60, "guard": False},
    }
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(data))
    sim = Simulation(load_map(p))
    assert len(sim.known_obstacles) == 1 and sim.known_obstacles.names == ("obstacle_1",)
    res = sim.run(progress=False)
    assert res.metrics["collisions"] > 0 and res.metrics["min_obstacle_distance"] < 0


def test_animation_of_a_detection_run_shows_detection_growing(tmp_path):
    """--animate on a detection mission draws the known parts as they were at each frame."""
    from PIL import Image

    root = Path(__file__).resolve().parents[1]
    sc = load_map(root / "maps" / "fig6a.yaml", {"simulation.steps": 40})
    res = Simulation(sc).run(progress=False)
    assert res.detected[-1].sum() > res.detected[0].sum()
    save_run(res, tmp_path, plots=False, animate=True)
    with Image.open(tmp_path / "mission.gif") as im:
        frames = []
        for i in (0, im.n_frames - 1):
            im.seek(i)
            rgb = np.asarray(im.convert("RGB")).astype(int)
            green = (rgb[..., 1] > 120) & (rgb[..., 0] < 100) & (rgb[..., 2] < 100)
            frames.append(int(green.sum()))
    assert frames[1] > frames[0]


@pytest.mark.parametrize("name", ["fig3.yaml", "fig3_unicycle.yaml", "mesh_room.yaml"])
def test_guard_skips_the_query_of_candidates_the_pairs_show_far_and_decides_the_same(name):
    """With the controller's pairs at hand the guard answers a candidate no farther from its
    agent than the agent's distance bound minus r without a range query: the same steps as
    with every candidate queried (static 2-D and 3-D obstacles, unicycles), and fewer queries."""
    root = Path(__file__).resolve().parents[1]
    sim = Simulation(load_map(root / "maps" / name, {"simulation.steps": 5}))
    sc = sim.scenario
    known = sim.controller.obstacles
    m = sim.m
    rng = np.random.default_rng(7)
    box = known.bounds()
    calls = count_obstacle_queries(sim)
    queried = {True: 0, False: 0}
    for trial in range(6):
        k = rng.integers(0, len(box), sim.state.shape[0])
        pad = 4.0 * sc.obstacle_term.R if trial % 2 else sc.obstacle_term.r
        base = np.clip(rng.uniform(box[k, 0] - pad, box[k, 1] + pad), sim.grid.lo, sim.grid.hi)
        sim.state[:, :m] = base
        # steps from tiny to longer than r, so that some break the rule and are halved
        u = rng.normal(size=sim.state.shape) * rng.choice([0.01, 0.3, 3.0], (len(base), 1))
        u = u / sim.settings.dt * sc.obstacle_term.r
        pairs = known.nearest(base, within=sc.obstacle_term.R)
        out = {}
        for with_pairs in (True, False):
            v, body = sim.kinematics.apply(sim.state, u)
            calls.clear()
            before = sim.guard_interventions
            out[with_pairs] = (sim._guard(v, copy.deepcopy(body), pairs if with_pairs else None),
                               sim.guard_interventions - before)
            queried[with_pairs] += sum(calls)
        np.testing.assert_array_equal(out[True][0], out[False][0])
        assert out[True][1] == out[False][1]
    assert queried[True] < queried[False]


def test_guard_trusts_the_pairs_only_of_the_obstacles_they_were_evaluated_with():
    """Obstacles replaced between steps (``controller.set_obstacles`` from Python) make the
    last evaluation's pairs stale: the guard then queries the new set itself."""
    root = Path(__file__).resolve().parents[1]
    sim = Simulation(load_map(root / "maps" / "fig3.yaml", {"simulation.steps": 5}))
    seen = []
    real = sim._guard

    def spy(u, body=None, pairs=None):
        seen.append(pairs)
        return real(u, body, pairs)

    sim._guard = spy
    sim.applied_velocity()
    assert seen[-1] is not None
    known = sim.controller.obstacles
    sim.controller.set_obstacles(known.subset(np.arange(len(known))))
    sim.applied_velocity()
    assert seen[-1] is None
    sim.step()  # evaluated with the new set: its pairs are trusted again
    sim.applied_velocity()
    assert seen[-1] is not None


@pytest.mark.parametrize("name", ["fig3.yaml", "corridor_crossing.yaml", "mesh_room.yaml"])
def test_guard_floor_from_the_controllers_pairs_is_the_floor_of_its_own_query(name):
    """The guard takes the agents within r of an obstacle from the controller's pairs within R
    of the same state instead of a range query of its own: the same floor, agents within r
    and inside obstacles included (static, moving and 3-D obstacles)."""
    root = Path(__file__).resolve().parents[1]
    sim = Simulation(load_map(root / "maps" / name, {"simulation.steps": 5}))
    sc = sim.scenario
    known = sim.controller.obstacles
    rng = np.random.default_rng(3)
    lo, hi = sim.grid.lo, sim.grid.hi
    for t in (0.0, 1.3):
        if hasattr(known, "set_time"):  # moving obstacles: at their poses at t
            known.set_time(t)
        # points near the obstacles' boundaries: within r, beyond, and inside
        box = known.bounds()
        k = rng.integers(0, len(box), 60)
        base = rng.uniform(box[k, 0] - 2 * sc.obstacle_term.r, box[k, 1] + 2 * sc.obstacle_term.r)
        base = np.clip(base, lo, hi)
        d = known.signed_distance(base)
        assert np.any(d < sc.obstacle_term.r) and np.any(d >= sc.obstacle_term.r)
        pairs = known.nearest(base, within=sc.obstacle_term.R)
        np.testing.assert_array_equal(sim._obstacle_floor(base, pairs), sim._obstacle_floor(base))
