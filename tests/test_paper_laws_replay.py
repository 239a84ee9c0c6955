"""Replay of recorded missions against eqs. 8-10 and 19-21 written out here from the paper.

Nothing of the controller is used: h (eq. 9), f (eq. 20), d_obs (eq. 8), e (eq. 3), the clipped
weight (eqs. 14-15), u_obs (eq. 10), J_ca (eq. 19) and u_ca (eq. 21) are evaluated below with
shapely for the nearest points and cell-centre membership for Q_obs. The descriptors' values come
from the package (they are tested on their own in test_descriptors.py).
"""

from pathlib import Path

import numpy as np
import pytest
import shapely

from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

MAPS = Path(__file__).resolve().parents[1] / "maps"


def h_eq9(x, r, R, M):
    out = np.full_like(x, M)
    above = x > r
    out[above] = np.maximum(0.0, -((x[above] - R) ** 3) / (x[above] - r))
    return out


def dh_eq9(x, r, R):
    # derivative of -(x - R)^3 / (x - r) on (r, R), 0 elsewhere
    out = np.zeros_like(x)
    mid = (x > r) & (x < R)
    xm = x[mid]
    out[mid] = (-3 * (xm - R) ** 2 * (xm - r) + (xm - R) ** 3) / (xm - r) ** 2
    return out


def f_eq20(x, r, R, D, d, M):
    out = np.full_like(x, M)
    band = (x > r) & (x < d)
    xb = x[band]
    out[band] = np.maximum(0.0, (R - xb) ** 3 * (xb - D) ** 3 / ((xb - r) * (xb - d)))
    return out


def df_eq20(x, r, R, D, d):
    out = np.zeros_like(x)
    band = ((x > r) & (x < R)) | ((x > D) & (x < d))
    xb = x[band]
    num = (R - xb) ** 3 * (xb - D) ** 3
    den = (xb - r) * (xb - d)
    dnum = -3 * (R - xb) ** 2 * (xb - D) ** 3 + 3 * (R - xb) ** 3 * (xb - D) ** 2
    dden = 2 * xb - r - d
    out[band] = (dnum * den - num * dden) / den**2
    return out


def replay(sc, p, dstar_free):
    """(u_task, u_obs, u_ca, J_df, J_ca) at states p from the paper's formulas."""
    grid, m = sc.grid, sc.grid.dim
    q = grid.centres()
    dV = grid.dV
    polys = list(sc.obstacles.geoms) if sc.obstacles is not None else []
    inside = [shapely.contains_xy(poly, q[:, 0], q[:, 1]) | shapely.touches(poly, shapely.points(q))
              for poly in polys]
    on_obs = np.any(inside, axis=0) if inside else np.zeros(len(q), dtype=bool)
    N = p.shape[0]
    D = np.zeros(len(q))
    grads = []
    for i, desc in enumerate(sc.descriptors):
        v, g = desc.value_grad(p[i], q)
        D += v
        grads.append(g)
    ob = sc.obstacle_term
    d_obs = np.zeros(len(q))
    pairs = []  # (i, k, x, c)
    if ob is not None:
        for k, poly in enumerate(polys):
            H = 0.0
            for i in range(N):
                pt = shapely.Point(p[i, :m])
                if poly.covers(pt):
                    x, c = 0.0, p[i, :m].copy()
                else:
                    c = np.array(shapely.shortest_line(pt, poly.boundary).coords[1])
                    x = float(np.linalg.norm(p[i, :m] - c))
                if x < ob.R:
                    pairs.append((i, k, x, c))
                H += h_eq9(np.array([x]), ob.r, ob.R, ob.M)[0]
            d_obs[inside[k]] += H
    dstar = np.where(on_obs, 0.0, dstar_free)
    e = dstar - D - d_obs
    g = np.where(on_obs, -sc.weight.floor, 0.0)
    assert sc.weight.kind == "clipped"
    f = np.maximum(g, e) ** 2
    fe = np.where(e > g, 2 * e, 0.0)
    J_df = float(np.sum(f) * dV)
    u_task = np.array([fe @ grads[i] * dV for i in range(N)])
    u_obs = np.zeros_like(u_task)
    for i, k, x, c in pairs:
        if x > 0:
            w = float(np.sum(fe[inside[k]]) * dV)
            u_obs[i, :m] += (p[i, :m] - c) * dh_eq9(np.array([x]), ob.r, ob.R)[0] / x * w
    u_ca = np.zeros_like(u_task)
    J_ca = 0.0
    col = sc.collision_term
    if col is not None:
        alpha = col.omega * sc.beta if col.alpha is None else col.alpha
        for i in range(N):
            for j in range(N):
                if i == j:
                    continue
                diff = p[i, :m] - p[j, :m]
                x = np.array([np.linalg.norm(diff)])
                J_ca += f_eq20(x, col.r, col.R, col.D, col.d, col.M)[0]
                u_ca[i, :m] += -2 * alpha * df_eq20(x, col.r, col.R, col.D, col.d)[0] / x[0] * diff
    return u_task, u_obs, u_ca, J_df, J_ca


def _close(a, b, rel=1e-5):
    scale = max(np.abs(b).max(), 1e-12)
    return np.abs(np.asarray(a) - np.asarray(b)).max() <= rel * scale


@pytest.mark.parametrize("name, steps, every", [("fig3.yaml", 160, 20), ("fig8.yaml", 120, 20)])
def test_recorded_terms_follow_eqs_8_10_and_19_21(name, steps, every):
    sc = load_map(MAPS / name)
    assert sc.task.kind == "static"
    res = Simulation(sc).run(steps=steps, progress=False)
    dstar_free = sc.task.target(sc.grid, None)
    active = {"u_obs": 0, "u_ca": 0}
    for k in range(0, steps + 1, every):
        u_task, u_obs, u_ca, J_df, J_ca = replay(sc, res.p[k], dstar_free)
        assert _close(res.u_task[k], u_task), k
        assert (
            _close(res.u_obs[k], u_obs) if np.abs(u_obs).max() > 0 else np.all(res.u_obs[k] == 0)
        ), k
        assert _close(res.u_ca[k], u_ca) if np.abs(u_ca).max() > 0 else np.all(res.u_ca[k] == 0), k
        assert res.J_df[k] == pytest.approx(J_df, rel=1e-5)
        assert res.J_ca[k] == pytest.approx(J_ca, rel=1e-5, abs=1e-12)
        active["u_obs"] += int(np.abs(u_obs).max() > 0)
        active["u_ca"] += int(np.abs(u_ca).max() > 0)
    # the laws were exercised, not just zero
    assert active["u_obs" if name == "fig3.yaml" else "u_ca"] > 0
    # every step the guard did not shorten is an Euler step of beta (u_task + u_obs) + u_ca
    law = sc.beta * (res.u_task + res.u_obs) + res.u_ca
    step = (res.p[1:] - res.p[:-1]) / sc.simulation.dt
    m = sc.grid.dim
    unguarded = np.all(
        np.isclose(res.u[:-1, :, :m], law[:-1, :, :m], rtol=1e-12, atol=1e-12), axis=(1, 2)
    )
    assert unguarded.sum() > steps // 2
    for k in np.flatnonzero(unguarded):
        assert np.allclose(step[k, :, :m], law[k, :, :m], rtol=1e-9, atol=1e-9), k
