"""Fast controller: agreement with the exact path, incremental drift, regions, tasks, simulation."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from discs import Discs
from guard_spy import count_obstacle_queries

from descswarm_geo import ConfigError, Grid
from descswarm_geo.controller import CollisionTerm, Controller, ObstacleTerm, Weight
from descswarm_geo.descriptors import Gaussian, Sigmoid, SigmoidFOV
from descswarm_geo.fast import FastController, NaiveController
from descswarm_geo.region import Region
from descswarm_geo.task_target import TaskTarget
from descswarm_geo.tasks import EffectiveTask, StaticTask

#: the ROS maps the realmap benchmark scenario is built from in the tests
REALMAPS = Path(__file__).resolve().parent / "data" / "realmaps"

TERMS = ("u_task", "u_obs", "u_ca", "u")
COSTS = ("J_df", "J_ca", "J")
FIELDS = ("D", "e", "d_obs", "dstar")

GRID2 = Grid.from_bounds([[0, 0], [12, 8]], 0.2)
GRID3 = Grid.from_bounds([[0, 0, 0], [6, 5, 4]], 0.25)
DESCS2 = [
    Gaussian(peak=1.0, sigma=0.9),
    Sigmoid(peak=1.0, range=1.2, steepness=4.0),
    SigmoidFOV(peak=1.0, range=2.0, steepness=4.0, fov=math.radians(90), angular_steepness=6.0),
    Gaussian(peak=1.5, sigma=0.6),
]
DESCS3 = [
    Gaussian(peak=1.0, sigma=0.6),
    Sigmoid(peak=1.0, range=0.9, steepness=5.0),
    SigmoidFOV(peak=1.0, range=1.2, steepness=5.0, fov=math.radians(100), angular_steepness=5.0),
]
OBST2 = Discs([[6.0, 4.0], [9.5, 2.0], [2.5, 6.0]], [1.2, 0.8, 0.7])
OBST3 = Discs([[3.0, 2.5, 2.0], [1.2, 1.0, 1.0]], [0.8, 0.5])


def rel_err(x, y, floor=1e-300):
    """max |x - y| relative to max |y| (or to ``floor`` if that is larger)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(np.abs(x - y).max() / max(np.abs(y).max(), floor)) if y.size else 0.0


def assert_terms_close(a, b, tol, fields=False, what="", floor=1e-300):
    for name in TERMS + COSTS + (FIELDS if fields else ()):
        err = rel_err(getattr(a, name), getattr(b, name), floor if name in FIELDS else 1e-300)
        assert err <= tol, f"{what}{name}: relative difference {err:.3g} > {tol:g}"


def setup(dim, weight="clipped", importance=1.0, law="paper"):
    grid, descs, obst = (GRID2, DESCS2, OBST2) if dim == 2 else (GRID3, DESCS3, OBST3)
    rng = np.random.default_rng(7 + dim)
    hi = grid.hi
    N = len(descs)
    p = np.column_stack([rng.uniform(0.15 * hi[a], 0.85 * hi[a], N) for a in range(dim)]
                        + [rng.uniform(-3, 3, N)])
    # agent 0 within R of obstacle 0, where the barrier is below the clipped weight's floor
    p[0, :dim] = obst.centers[0] + np.array([obst.radii[0] + 1.1] + [0.0] * (dim - 1))
    if dim == 3:  # keep the others from capping H_0 in the small box
        p[1:, :3] = [[1.5, 3.8, 2.5], [4.5, 1.0, 1.0]]
    col = CollisionTerm(omega=0.5, r=0.1, R=0.4, D=1.5, d=4.0, M=50.0, barrier=law)
    if callable(importance):
        importance = importance(grid)
    kw = {"beta": 0.8, "weight": Weight(weight, floor=3.0),
          "obstacle": ObstacleTerm(0.2, 1.5, 2.5, barrier=law),
              "collision": col, "obstacles": obst, "importance": importance}
    return grid, descs, p, kw


def moving(p, terms, dt=0.05, vmax=1.5):
    """Euler step with a speed cap (headings move too), so agents really move."""
    u = terms.u.copy()
    speed = np.linalg.norm(u, axis=1, keepdims=True)
    u *= np.minimum(1.0, vmax / np.maximum(speed, 1e-300))
    return p + dt * u


def varying_importance(grid):
    c = grid.centres()
    return 1.0 + 0.5 * np.sin(c[:, 0]) ** 2


# ------------------------------------------------------------- agreement
@pytest.mark.parametrize("law", ["paper", "capped"])
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("task", ["static", "effective"])
@pytest.mark.parametrize("weight", ["clipped", "quadratic"])
def test_fast_agrees_with_full_grid_controller_over_moving_steps(dim, task, weight, law):
    """Every term within 1e-6 relative of the full-grid exact path (window_tol = 0), step after
    step."""
    grid, descs, p, kw = setup(dim, weight, law=law)
    full = Controller(grid, descs, window_tol=0.0, **kw)
    fast = FastController(grid, descs, resync=4, **kw)
    tk = StaticTask(1.2) if task == "static" else EffectiveTask(1.2)
    target = TaskTarget(tk, grid)
    z = tk.initial_state(grid)
    changed = None
    moved = 0.0
    seen = np.zeros(2)
    for step in range(9):
        a = fast.evaluate(p, target.dstar, changed=changed)
        b = full.evaluate(p, tk.target(grid, z))
        assert_terms_close(a, b, 1e-6, what=f"step {step}: ")
        seen = np.maximum(seen, [np.abs(b.u_obs).max(), np.abs(b.u_ca).max()])
        assert rel_err(a.dstar, b.dstar) <= 1e-6
        if tk.stateful:
            z = tk.advance(z, b.D, 0.05)
            changed = target.advance(a, 0.05, fast.support)
        q = moving(p, b)
        moved += float(np.abs(q - p)[:, :dim].max())
        p = q
    assert moved > 0.05  # the agents did move
    assert np.all(seen > 0)  # and the obstacle and collision terms were on


@pytest.mark.parametrize("law", ["paper", "capped"])
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("weight", ["positive", "clipped"])
def test_fast_matches_exact_path_with_the_same_windows(dim, weight, law):
    """Same window_tol: the fast terms are the exact path's up to rounding, with an importance
    field."""
    grid, descs, p, kw = setup(dim, weight, importance=varying_importance, law=law)
    exact = Controller(grid, descs, **kw)
    fast = FastController(grid, descs, **kw)
    dstar = np.full(grid.size, 1.3)
    for step in range(6):
        a, b = fast.evaluate(p, dstar, changed=()), exact.evaluate(p, dstar)
        assert_terms_close(a, b, 1e-12, fields=True, what=f"step {step}: ")
        p = moving(p, b)


@pytest.mark.parametrize("dim", [2, 3])
def test_fast_windows_are_exactly_the_exact_paths_balls(dim):
    """The kernels touch exactly the cells of Controller.windows (Grid.ball), from scratch and
    after moves, and those are the cells within the support radius, not the bounding box."""
    grid, descs, p, kw = setup(dim)
    kw = {k: v for k, v in kw.items() if k not in ("obstacle", "collision", "obstacles")}
    fast = FastController(grid, descs, resync=10**6, **kw)
    rng = np.random.default_rng(11)
    for step in range(5):
        D = np.asarray(fast.evaluate(p, np.zeros(grid.size), changed=()).D)
        wins = fast.windows(p)
        inside = np.zeros(grid.size, dtype=bool)
        for w in wins:
            inside[w.index] = True
        if step == 0:  # from scratch, every agent at once: D > 0 exactly on the union
            assert np.array_equal(D != 0.0, inside)
        assert np.all(D[~inside] == 0.0) or step > 0 and np.abs(D[~inside]).max() < 1e-15
        assert np.all(D[inside] > 0.0)
        centres = grid.centres()
        for w, q, r in zip(wins, p, fast._radius):
            dist = np.linalg.norm(centres - q[:dim], axis=1)
            mine = np.zeros(grid.size, dtype=bool)
            mine[w.index] = True
            # the cells within r, up to rounding on the circle itself
            assert np.all((mine == (dist <= r)) | (np.abs(dist - r) < 1e-9 * grid.step.min()))
        p = p + np.concatenate(
            [rng.normal(0, 0.3, (p.shape[0], dim)), rng.normal(0, 0.3, (p.shape[0], 1))], axis=1
        )


@pytest.mark.parametrize("dim", [2, 3])
def test_a_gaussian_swarm_gets_the_same_bits_from_the_kernel_without_the_sigmoid_rows(dim):
    """A Gaussian-only swarm runs window_pass compiled without the sigmoid code (its
    ``sigmoid`` argument None); the kernel with that code gives the same bits."""
    from types import SimpleNamespace

    grid, descs, p, kw = setup(dim)
    gauss = [Gaussian(peak=1.0 + 0.1 * i, sigma=0.5 + 0.2 * i) for i in range(len(descs))]
    runs = []
    for force in (False, True):
        ctl = FastController(grid, gauss, resync=10**6, **kw)
        if force:  # the same kernel module, window_pass always given the sigmoid code
            k = ctl._k
            ctl._k = SimpleNamespace(**{n: getattr(k, n) for n in k.__all__})
            ctl._k.window_pass = lambda *a, _k=k: _k.window_pass(*a[:-2], True, None)
        q, out = p.copy(), []
        for _ in range(4):
            t = ctl.evaluate(q, np.ones(grid.size), changed=())
            out.append((t.u.copy(), t.J, np.asarray(t.e).copy()))
            q = moving(q, t)
        runs.append(out)
    for (ua, Ja, ea), (ub, Jb, eb) in zip(*runs):
        assert ua.tobytes() == ub.tobytes() and Ja == Jb and ea.tobytes() == eb.tobytes()


@pytest.mark.parametrize("rows", [3, 8])
@pytest.mark.parametrize("dim", [2, 3])
def test_sub_blocks_give_the_bits_of_the_row_by_row_pass(dim, rows, monkeypatch):
    """A Gaussian swarm's window pass in sub-blocks of rows (entry by entry over a sub-block,
    for swarms whose tables overflow the caches), with its tables computed on all threads,
    gives the bits of the row-by-row pass with serial tables:
    overlapping windows, varying importance, known obstacles, agents that do not move
    (entries that only add their task term), a far jump (an agent with two entries),
    sub-blocks cut short by a block's end."""
    from descswarm_geo import fast

    monkeypatch.setattr(fast, "BLOCK_ROWS", rows)
    grid, _, _, kw = setup(dim, importance=varying_importance)
    rng = np.random.default_rng(11 + dim)
    N = 14
    lo, hi = 0.1 * grid.hi, 0.9 * grid.hi
    p = np.column_stack([rng.uniform(lo[a], hi[a], N) for a in range(dim)]
                        + [rng.uniform(-3, 3, N)])
    gauss = [Gaussian(peak=1.0 + 0.05 * i, sigma=0.4 + 0.03 * i) for i in range(N)]
    gauss[5] = Gaussian(peak=1.2, sigma=0.15)  # a narrow window, for the far jump below
    runs, blocks = [], []
    for limit in (math.inf, 0):
        ctl = FastController(grid, gauss, resync=10**6, **kw)
        ctl._block_bytes = limit
        ctl._parallel_tables = limit  # and the tables on all threads, or on one
        k = ctl._k
        seen, entries = [], []

        def spy(*a, _k=k, _seen=seen, _entries=entries):
            _seen.append(a[-1])
            _entries.append(len(a[3]))
            return _k.window_pass(*a)

        ctl._k = type("K", (), {n: staticmethod(getattr(k, n)) for n in k.__all__})
        ctl._k.window_pass = staticmethod(spy)
        q, out = p.copy(), []
        for step in range(5):
            t = ctl.evaluate(q, np.ones(grid.size), changed=())
            out.append((t.u.copy(), t.J, np.asarray(t.e).copy()))
            q2 = moving(q, t)
            q2[: 3 + step % 2] = q[: 3 + step % 2]  # these agents stay where they are
            if step == 2:  # a far jump: the old and the new window do not meet (two entries)
                far = np.where(q2[5, :dim] > 0.5 * (grid.lo + grid.hi)[:dim], 0.1, 0.9)
                q2[5, :dim] = grid.lo[:dim] + far * (grid.hi - grid.lo)[:dim]
            q = q2
        runs.append(out)
        blocks.append(seen)
    assert set(blocks[0]) == {None} and set(blocks[1]) == {rows}
    assert max(entries) > N  # the far jump was one
    for (ua, Ja, ea), (ub, Jb, eb) in zip(*runs):
        assert ua.tobytes() == ub.tobytes() and Ja == Jb and ea.tobytes() == eb.tobytes()


def test_sub_blocks_are_chosen_by_the_tables_a_row_reads():
    """table_bytes_per_row: the new windows' axis-2 table bytes, twice (old and new side),
    over the rows visited; a dense Gaussian swarm's pass goes to sub-blocks from its first
    pass on (one build compiled), a sparse one or a swarm with a sigmoid agent row by row."""
    from descswarm_geo._kernel_args import Windows
    from descswarm_geo.fast import BLOCK_MIN_BYTES, table_bytes_per_row

    def windows(lo, hi):
        lo, hi = np.array(lo, np.int64), np.array(hi, np.int64)
        return Windows(lo, hi, None, None, None, None, None, None)

    new = windows([[0, 2, 0], [0, 5, 5], [0, 1, 1]], [[1, 12, 30], [1, 6, 6], [0, 9, 9]])
    assert table_bytes_per_row(new, 12) == 16.0 * 301 / 12  # 300 + 1 cells, an empty box
    assert table_bytes_per_row(new, 0) == 16.0 * 301

    def block_of(descs, n):
        grid = Grid.from_bounds([[0, 0], [60, 60]], 0.1)
        rng = np.random.default_rng(2)
        p = np.column_stack([rng.uniform(5, 55, (n * len(descs), 2)), np.zeros(n * len(descs))])
        ctl = FastController(grid, descs * n)
        k, seen = ctl._k, []
        ctl._k = type("K", (), {n: staticmethod(getattr(k, n)) for n in k.__all__})
        ctl._k.window_pass = staticmethod(lambda *a: seen.append(a[-1]) or k.window_pass(*a))
        ctl.evaluate(p, np.ones(grid.size))  # the first pass: no old windows
        ctl.evaluate(p + 0.01, np.ones(grid.size))  # an incremental step
        assert len(set(seen)) == 1
        return seen[-1]

    # sigma 2 m at 0.1 m cells: windows of ~280 cells, ~2.2 KB of tables a side and row
    assert block_of([Gaussian(sigma=2.0)], 4) is None
    assert block_of([Gaussian(sigma=2.0)], 80) == 8
    assert block_of([Gaussian(sigma=2.0), SigmoidFOV(range=1.0)], 80) is None
    assert BLOCK_MIN_BYTES > 0


@pytest.mark.parametrize("tol", [None, 1e-7])
def test_fast_window_truncation_within_1e6_of_full_grid(tol):
    """As test_window_truncation_within_1e6_of_full_grid, for the fast path (default windows,
    and windows tightened to window_tol = 1e-7)."""
    rng = np.random.default_rng(3)
    grid = Grid.from_bounds([[0, 0], [30, 20]], 0.1)
    descs = DESCS2[:3] * 3
    p = np.column_stack([rng.uniform(2, 28, 9), rng.uniform(2, 18, 9), rng.uniform(-3, 3, 9)])
    obst = Discs([[15.0, 10.0], [5.0, 5.0]], [2.0, 1.0])
    col = CollisionTerm(omega=1.0, r=0.2, R=1.0, D=4.0, d=12.0)
    kw = {"weight": Weight("clipped", floor=2.0), "obstacle": ObstacleTerm(0.2, 3.0, 1.5),
          "collision": col, "obstacles": obst}
    fast = FastController(grid, descs, **kw, **({} if tol is None else {"window_tol": tol}))
    full = Controller(grid, descs, window_tol=0.0, **kw)
    dstar = np.full(grid.size, 1.5)
    assert max(w.size for w in fast.windows(p)) < grid.size / 2
    assert_terms_close(fast.evaluate(p, dstar), full.evaluate(p, dstar), 1e-6)


# ------------------------------------------------------------------ drift
@pytest.mark.parametrize("dim", [2, 3])
def test_incremental_drift_below_1e9_and_resync_is_a_fresh_start(dim):
    """Between restarts the incremental state stays within 1e-9 of a from-scratch
    evaluation of the same windows; a restart reproduces it exactly."""
    grid, descs, p, kw = setup(dim, "quadratic")
    inc = FastController(grid, descs, resync=10**6, **kw)
    rs = FastController(grid, descs, resync=7, **kw)
    dstar = np.full(grid.size, 1.1)
    for step in range(30):
        a = inc.evaluate(p, dstar, changed=())
        c = rs.evaluate(p, dstar, changed=())
        fresh = FastController(grid, descs, **kw).evaluate(p, dstar)
        # fields relative to their scale (at least 1): d_obs is 0 when no agent is within R
        assert_terms_close(
            a, fresh, 1e-9, fields=True, what=f"incremental, step {step}: ", floor=1.0
        )
        if step % 7 == 0:  # rs restarted on this call
            assert_terms_close(c, fresh, 0.0, fields=True, what=f"restart, step {step}: ")
        p = moving(p, fresh, dt=0.1)


def test_changed_region_equals_full_compare():
    """Passing where d* changed gives the terms of letting the controller compare every cell;
    a restart with a changed target is a fresh start."""
    grid, descs, p, kw = setup(2)
    a_ctl = FastController(grid, descs, resync=4, **kw)
    b_ctl = FastController(grid, descs, resync=1000, **kw)
    rng = np.random.default_rng(1)
    dstar = np.full(grid.size, 1.0)
    for step in range(9):
        idx = rng.choice(grid.size, 300, replace=False)
        dstar = dstar.copy()
        dstar[idx] = rng.uniform(0, 2, idx.size)
        a = a_ctl.evaluate(p, dstar, changed=idx)
        b = b_ctl.evaluate(p, dstar)
        assert_terms_close(a, b, 1e-13, fields=True, floor=1.0)
        if step % 4 == 0:  # a_ctl restarted on this call
            fresh = FastController(grid, descs, **kw).evaluate(p, dstar)
            assert_terms_close(a, fresh, 0.0, fields=True)
        p = moving(p, a)


def test_far_jumps_and_agents_leaving_the_grid():
    """Windows that do not overlap their previous ones, or are empty, are handled."""
    grid, descs, p, kw = setup(2)
    fast = FastController(grid, descs, resync=1000, **kw)
    full = Controller(grid, descs, **kw)
    dstar = np.full(grid.size, 1.0)
    jumps = [p, p + [5.0, 3.0, 1.0], p - [20.0, 0.0, 0.0], p + [0.0, 40.0, 0.0], p]
    for q in jumps:
        # fields relative to the peak: with every window off the grid D is 0 up to rounding
        assert_terms_close(
            fast.evaluate(q, dstar, changed=()),
            full.evaluate(q, dstar),
            1e-11,
            fields=True,
            floor=1.0,
        )


# -------------------------------------------------------------- obstacles
def test_set_obstacles_when_the_known_set_grows():
    """A new known set (sensing) restarts the state; terms follow the exact path."""
    grid, descs, p, kw = setup(2)
    kw_part = dict(kw, obstacles=Discs(OBST2.centers[:1], OBST2.radii[:1]))
    fast = FastController(grid, descs, **kw_part)
    exact = Controller(grid, descs, **kw_part)
    dstar = np.full(grid.size, 1.0)
    zeros = []
    for step in range(8):
        if step == 4:
            fast.set_obstacles(OBST2)
            exact.set_obstacles(OBST2)
        a, b = fast.evaluate(p, dstar, changed=()), exact.evaluate(p, dstar)
        assert_terms_close(a, b, 1e-12, fields=True, what=f"step {step}: ")
        zeros.append(int(np.count_nonzero(a.dstar == 0)))
        p = moving(p, b)
    assert zeros[3] < zeros[4]  # the new obstacles' cells left the target


def test_agent_near_obstacles_gets_obstacle_term():
    """The obstacle term is exercised: an agent inside R of a disc, both paths agree on it."""
    grid, descs, p, kw = setup(2, "quadratic")
    p = p.copy()
    p[0, :2] = [6.0 + 1.2 + 1.0, 4.0]  # inside R, below the barrier's cap
    fast = FastController(grid, descs, **kw)
    exact = Controller(grid, descs, window_tol=0.0, **kw)
    a, b = fast.evaluate(p, np.ones(grid.size)), exact.evaluate(p, np.ones(grid.size))
    assert np.abs(b.u_obs[0]).max() > 0
    assert_terms_close(a, b, 1e-6)


# ------------------------------------------------------ mission, reference
def test_simulation_fast_and_exact_runs_agree(tmp_path):
    """The mission runner gives the same run with the fast path (default) and the exact one."""
    from test_simulation import QUICK, scenario

    from descswarm_geo.mapfile import apply_overrides
    from descswarm_geo.simulation import Simulation

    for data in (QUICK, apply_overrides(QUICK, {"task": {"type": "effective", "demand": 1.0}})):
        sc = scenario(tmp_path, data)
        a = Simulation(sc, fast=True).run(progress=False)
        b = Simulation(sc, fast=False).run(progress=False)
        assert type(Simulation(sc, fast=True).controller) is FastController
        for name in ("p", "u_task", "u_obs", "u_ca", "u", "J"):
            assert rel_err(getattr(a, name), getattr(b, name)) <= 1e-9, name
        if b.task_state is not None:
            assert rel_err(a.task_state, b.task_state) <= 1e-9


def test_naive_controller_is_the_full_grid_exact_path():
    """The naive baseline computes the same formulas as Controller(window_tol=0)."""
    grid = Grid.from_bounds([[0, 0], [6, 4]], 0.2)
    descs = [Gaussian(sigma=0.7), Sigmoid(range=0.8, steepness=5.0),
             SigmoidFOV(range=1.0, steepness=5.0, fov=math.radians(120), angular_steepness=5.0)]
    kw = {
        "weight": Weight("clipped", floor=3.0),
        "obstacle": ObstacleTerm(0.1, 1.0, 2.0),
        "collision": CollisionTerm(r=0.1, R=0.3, D=1.0, d=3.0),
        "obstacles": Discs([[3.0, 2.0]], [0.6]),
        "importance": np.linspace(0.5, 1.5, grid.size),
    }
    p = np.array([[1.5, 1.5, 0.3], [4.2, 2.2, 2.0], [2.0, 3.0, -1.0]])
    dstar = np.full(grid.size, 1.2)
    a = NaiveController(grid, descs, **kw).evaluate(p, dstar)
    b = Controller(grid, descs, window_tol=0.0, **kw).evaluate(p, dstar)
    for name in ("u_task", "u_obs", "u_ca", "u", "J_df", "J_ca", "J", "e", "D", "d_obs", "dstar"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12), name


# ---------------------------------------------------------------- windows
def _ball_cases(grid, rng):
    """Centres and radii where the window rule is decided by rounding: centres on cell centres
    and cell edges, radii that put cell centres exactly on the circle or sphere, and random ones."""
    step = grid.step
    for _ in range(40):
        k = rng.integers(2, np.asarray(grid.shape) - 2)
        on_centre = grid.lo + (k + 0.5) * step
        on_edge = grid.lo + k * step
        for c in (on_centre, on_edge, rng.uniform(grid.lo, grid.hi)):
            for r in (float(rng.integers(1, 9)) * step.min(), 5.0 * step[0],
                      float(rng.uniform(0.1, 2.5))):
                yield c, r


@pytest.mark.parametrize("dim", [2, 3])
def test_kernel_window_rule_is_grid_ball_cell_for_cell(dim):
    """The two declarations of the window rule agree on every cell: the kernels' boxes
    (FastController._boxes) are Grid.window's, on every row of the box the kernels' run
    (_row_kernels._span) holds exactly the cells Grid.ball keeps (Controller.windows), and the
    fused pass covers exactly those cells."""
    from descswarm_geo import _row_kernels

    grid = GRID2 if dim == 2 else GRID3
    fast = FastController(grid, [Gaussian()])
    lay = fast._layout
    rng = np.random.default_rng(20 + dim)
    checked = on_circle = 0
    for n, (c, r) in enumerate(_ball_cases(grid, rng)):
        ball = grid.ball(c, r)
        if n % 3 == 0:  # inside the fused pass too: from scratch, D != 0 exactly on the window
            one = FastController(grid, [Gaussian(sigma=1.0)], resync=1)
            one._radii = np.array([[r]])
            one._agents = one._agents._replace(radius=np.array([r]))
            D = np.asarray(one.evaluate(np.append(c, 0.0)[None, :], np.zeros(grid.size)).D)
            assert np.array_equal(np.flatnonzero(D), np.sort(ball.index)), (c.tolist(), r)
        box = grid.window(c, r)
        fast._radii = np.array([[r]])
        lo3, hi3 = fast._boxes(c[None, :])
        assert (lo3[0, 3 - dim:].tolist() == list(box.start)
                and hi3[0, 3 - dim:].tolist() == list(box.stop))
        st = fast._states3(np.append(c, 0.0)[None, :])[0]
        multi = np.stack(np.unravel_index(ball.index, grid.shape), axis=1)
        multi3 = (
            multi if dim == 3 else np.column_stack([np.zeros(len(multi), dtype=np.int64), multi])
        )
        for a0 in range(lo3[0, 0], hi3[0, 0]):
            for a1 in range(lo3[0, 1], hi3[0, 1]):
                c0, c1 = _row_kernels._span(st, r, a0, a1, lo3[0, 2], hi3[0, 2], lay.lo,
                                            lay.step, dim)
                mine = multi3[(multi3[:, 0] == a0) & (multi3[:, 1] == a1), 2]
                assert mine.tolist() == list(range(c0, c1)), (c.tolist(), r, a0, a1)
                checked += 1
        dist = np.linalg.norm(ball.points - c, axis=1)
        on_circle += int(np.count_nonzero(np.abs(dist - r) < 1e-9 * grid.step.min()))
    assert checked > 1000 and on_circle > 0  # the rounding cases did occur


# ------------------------------------------------------------------ input
def test_config_errors():
    with pytest.raises(ConfigError, match="resync: must be an integer >= 1"):
        FastController(GRID2, [Gaussian()], resync=0)

    class Odd(Gaussian):
        pass

    with pytest.raises(
        ConfigError, match=r"agents\[0\].descriptor: the fast controller implements"
    ):
        FastController(GRID2, [Odd()])
    fast = FastController(GRID2, [Gaussian()])
    with pytest.raises(ConfigError, match=r"dstar: expected shape"):
        fast.evaluate(np.zeros((1, 3)), np.ones(3))
    with pytest.raises(ConfigError, match="a Region of a grid with 3 cells"):
        fast.evaluate(np.zeros((1, 3)), np.ones(GRID2.size), changed=Region.empty(3))


def test_terms_fields_are_read_only_views():
    fast = FastController(GRID2, [Gaussian()])
    t = fast.evaluate(np.array([[3.0, 3.0, 0.0]]), np.ones(GRID2.size))
    with pytest.raises(ValueError):
        t.D[0] = 1.0


def test_importing_fast_does_not_import_numba():
    code = "import descswarm_geo, descswarm_geo.fast, sys; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ------------------------------------------------------------------ guard
def _reference_guard(sim, u):
    """The guard as first written: one obstacle query (signed_distance) and one collision query
    per halving, every agent halved while it breaks a rule."""
    from scipy.spatial import cKDTree

    sc, dt, m = sim.scenario, sim.settings.dt, sim.m
    scale = np.ones(u.shape[0])
    if sc.obstacle_term is not None and sc.obstacle_term.r > 0:
        step = np.linalg.norm(u[:, :m], axis=1) * dt
        long = step > sc.obstacle_term.r
        scale[long] = sc.obstacle_term.r / step[long]
    halvings = np.zeros(u.shape[0], dtype=int)
    base = sim.state[:, :m]
    known = sim.controller.obstacles
    has_obstacles = sc.obstacle_term is not None and known is not None and len(known)
    if has_obstacles:  # an agent already within r may not come closer
        floor = np.minimum(sc.obstacle_term.r, known.signed_distance(base))
    for _ in range(31 * u.shape[0] + 1):
        pos = base + dt * scale[:, None] * u[:, :m]
        bad = np.zeros(pos.shape[0], dtype=bool)
        if has_obstacles:
            bad |= known.signed_distance(pos) < floor
        if sc.collision_term is not None and pos.shape[0] > 1:
            pairs = cKDTree(pos).query_pairs(sc.collision_term.r, output_type="ndarray")
            if pairs.shape[0]:
                diff = pos[pairs[:, 0]] - pos[pairs[:, 1]]
                d2 = np.einsum("ij,ij->i", diff, diff)
                bdiff = base[pairs[:, 0]] - base[pairs[:, 1]]
                close = (d2 < sc.collision_term.r ** 2) & (d2 < np.einsum("ij,ij->i", bdiff, bdiff))
                bad[pairs[close].reshape(-1)] = True
        if not np.any(bad):
            break
        halvings[bad] += 1
        scale[bad] = np.where(halvings[bad] > 30, 0.0, scale[bad] * 0.5)
    out = u.copy()
    out[:, :m] *= scale[:, None]
    return out


@pytest.mark.parametrize("name", ["realmap", "mesh3d", "agents1000"])
def test_guard_decides_exactly_as_one_query_per_halving(name):
    """The mission runner's guard (obstacle outcomes per halving level, batched) applies the same
    velocities as the original loop, with agents pressed against walls and each other."""
    from descswarm_geo.bench import build
    from descswarm_geo.simulation import Simulation

    sim = Simulation(build(name, quick=True, realmap=REALMAPS))
    rng = np.random.default_rng(11)
    n_checked = 0
    for step in range(12):
        u = sim._cap(sim._terms.u) * 4.0 + rng.normal(0, 2.0, sim._terms.u.shape)  # push into walls
        got = sim._guard(u)
        want = _reference_guard(sim, u)
        assert np.array_equal(got, want), step
        n_checked += int(np.count_nonzero(np.any(got != u, axis=1)))
        sim.step(got)
    assert n_checked > 0  # the guard did shorten steps


@pytest.mark.parametrize("name", ["grid1024", "mesh3d"])
def test_guard_asks_all_levels_of_an_agent_it_found_stuck_in_one_query(name):
    """An agent the last guard call found stuck against an obstacle gets all its levels in
    the first query: the same velocities as without that hint (and as the reference loop),
    and fewer queries, step after step of an agent driven into an obstacle."""
    from descswarm_geo.bench import build
    from descswarm_geo.simulation import Simulation

    sim = Simulation(build(name, quick=True))
    m, r = sim.m, sim.scenario.obstacle_term.r
    known = sim.controller.obstacles
    state = sim.state.copy()
    near = known.nearest(state[:1, :m], within=np.inf)
    c = near.point[np.argmin(near.distance)]
    out = (state[0, :m] - c) / np.linalg.norm(state[0, :m] - c)
    state[0, :m] = c + 3.0 * r * out  # agent 0 at 3 r from its nearest obstacle
    sim.state = state
    calls = count_obstacle_queries(sim)
    queries = {True: 0, False: 0}
    pressed = 0
    for step in range(8):
        u = np.zeros_like(sim.state)
        u[0, :m] = -out * r / sim.settings.dt  # a full step of r straight at the obstacle
        hint = sim._pressed.copy()
        got = {}
        for with_hint in (False, True):
            sim._pressed = hint if with_hint else np.zeros(0, dtype=bool)
            calls.clear()
            got[with_hint] = sim._guard(u)
            queries[with_hint] += len(calls)
        pressed += bool(hint.any())
        np.testing.assert_array_equal(got[True], got[False])
        np.testing.assert_array_equal(got[True], _reference_guard(sim, u))
        sim.state[:, :m] += sim.settings.dt * got[True][:, :m]
    assert pressed >= 4  # the agent was stuck in most steps
    assert queries[True] < queries[False]


@pytest.mark.parametrize("name", ["grid1024", "agents1000"])
def test_guard_with_agents_already_within_r(name):
    """Agents within r of an obstacle or of each other (a start the loader did not check, an
    obstacle just revealed) are not stuck and do not stop the run: they may move along or away,
    not closer, and the decisions are the reference loop's."""
    from descswarm_geo.bench import build
    from descswarm_geo.simulation import Simulation

    sim = Simulation(build(name, quick=True))
    sc, m = sim.scenario, sim.m
    r, rc = sc.obstacle_term.r, sc.collision_term.r
    known = sim.controller.obstacles
    state = sim.state.copy()
    near = known.nearest(state[:1, :m], within=np.inf)
    c = near.point[np.argmin(near.distance)]
    out = (state[0, :m] - c) / np.linalg.norm(state[0, :m] - c)
    state[0, :m] = c + 0.5 * r * out  # agent 0 at r/2 from its nearest obstacle
    state[2, :m] = state[1, :m] + [0.5 * rc, 0.0]  # agents 1 and 2 at rc/2 apart
    sim.state = state
    dt = sim.settings.dt
    u = np.zeros_like(state)
    cases = {"towards": -out, "away, still within r": 0.1 * r / dt * out}
    for what, v0 in cases.items():
        u[:] = 0.0
        u[0, :m] = v0
        # 1 and 2 towards each other
        u[1, :m], u[2, :m] = [0.1 * rc / dt, 0.0], [-0.1 * rc / dt, 0.0]
        got = sim._guard(u)
        assert np.array_equal(got, _reference_guard(sim, u)), what
        if what == "towards":
            assert np.all(got[:3, :m] == 0.0)  # closer is refused: they stay
        else:
            assert np.allclose(got[0, :m], u[0, :m])  # moving away is allowed, even within r
    u[1, :m], u[2, :m] = [-0.1 * rc / dt, 0.0], [0.1 * rc / dt, 0.0]  # 1 and 2 apart
    got = sim._guard(u)
    assert np.array_equal(got, _reference_guard(sim, u)) and np.allclose(got[1:3], u[1:3])
