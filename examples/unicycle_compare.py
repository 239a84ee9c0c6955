"""Fig. 3 and Fig. 6(a) with unicycle agents, side by side with the paper's single integrators.

``maps/fig3_unicycle.yaml`` and ``maps/fig6a_unicycle.yaml`` are ``fig3.yaml`` and
``fig6a.yaml`` with every agent a unicycle (``kinematics: {unicycle: ...}``,
``docs/theory.md``, "Robot kinematics").  Each pair is run and compared:

* what changes: path length, time to cover (the time J takes to make 50 % and 90 % of
  the single-integrator run's decrease), coverage (effective task), detection time
  (the time the known obstacle area takes to reach 50 % and 90 % of the
  single-integrator run's final);
* the checks of the unicycle run: no sideways motion (``|u_xy x heading|`` and
  ``|chord x mid-arc heading|`` at rounding level in every step), the limits, no
  collision, J lower at the end than at the start;
* the Lyapunov measurement: along the run, ``dJ/dt`` predicted from the recorded
  gradient (``u = -beta grad J``, alpha = omega beta) and the applied velocities,
  split into the translation part, the heading-descent part and the term that the
  look-ahead mapping adds, ``-(1/beta) sum_i u_theta,i (omega_i - u_theta,i)``
  (``-(1/(beta l)) u_theta (n . u_xy)`` unclipped);
* an independent check: the recorded ``(v, omega)`` of the unicycle that travels furthest
  driven through ``scipy.integrate.solve_ivp`` (rtol 1e-12) and, if installed, IR-SIM's
  ``differential_kinematics`` (explicit Euler: with k substeps its error falls as 1/k).

Run ``python examples/unicycle_compare.py``; :func:`main` prints the tables and returns
the numbers (``main(steps=40)`` for a short run).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from descswarm_geo.kinematics import Unicycle
from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

MAPS = Path(__file__).resolve().parent.parent / "maps"
PAIRS = (
    ("fig3", "fig3.yaml", "fig3_unicycle.yaml"),
    ("fig6a", "fig6a.yaml", "fig6a_unicycle.yaml"),
)
#: "time to cover": the time J takes to make these shares of the reference run's decrease
#: ("detection time": the known obstacle area to reach these shares of the reference run's)
SHARES = (0.5, 0.9)


def _run(name, steps):
    sc = load_map(MAPS / name)
    return sc, Simulation(sc).run(steps=steps, progress=False)


def _first_time(t, reached):
    k = np.flatnonzero(reached)
    return float(t[k[0]]) if k.size else None


def sideways_residuals(sc, res):
    """Largest ``|u_xy x e(theta_k)|`` and ``|(p_{k+1} - p_k) x e(theta_k + omega_k dt / 2)|``
    over the unicycle agents and the steps taken (both 0 up to rounding)."""
    m = sc.dim
    uni = [i for i, k in enumerate(sc.kinematics or ()) if isinstance(k, Unicycle)]
    if not uni or res.p.shape[0] < 2:
        return 0.0, 0.0
    th = res.p[:-1, uni, m]
    u = res.u[:-1, uni]
    vel = np.abs(u[..., 0] * np.sin(th) - u[..., 1] * np.cos(th))
    dt = np.diff(res.t)[:, None]
    mid = th + res.omega[:-1, uni] * dt / 2
    d = res.p[1:, uni, :2] - res.p[:-1, uni, :2]
    chord = np.abs(d[..., 0] * np.sin(mid) - d[..., 1] * np.cos(mid))
    return float(vel.max()), float(chord.max())


def lyapunov_terms(sc, res):
    """``dJ/dt`` predicted from the recorded gradient and applied velocities, integrated.

    With alpha = omega beta the command is ``u = -beta grad J`` (``docs/theory.md``),
    so ``dJ/dt = -(1/beta) sum_i (u_xy . x_i' + u_theta theta_i') + dJ/dt|_task``.
    Returns the integrals over the run of the translation part, the heading-descent
    part ``-(1/beta) u_theta^2``, the look-ahead term ``-(1/beta) u_theta (omega -
    u_theta)`` (unicycles; for a single integrator theta' = u_theta), the largest
    value of the look-ahead term at one step, and the measured change of J.
    """
    m, beta = sc.dim, sc.beta
    T = res.p.shape[0]
    if T < 2:
        return {}
    cmd = beta * (res.u_task + res.u_obs) + res.u_ca
    dt = np.diff(res.t)
    applied = res.u[:-1]
    c = cmd[:-1]
    trans = -np.einsum("tij,tij->t", c[..., :m], applied[..., :m]) / beta
    descent = -np.sum(c[..., m] ** 2, axis=1) / beta
    extra = -np.sum(c[..., m] * (applied[..., m] - c[..., m]), axis=1) / beta
    return {
        "translation": float(dt @ trans),
        "heading_descent": float(dt @ descent),
        "lookahead_term": float(dt @ extra),
        "lookahead_term_max": float(extra.max()),
        "lookahead_term_positive_steps": int(np.count_nonzero(extra > 0)),
        "J_change": float(res.J[-1] - res.J[0]),
    }


def _irsim_kinematics():
    """IR-SIM's ``differential_kinematics``, or None when IR-SIM is not installed.

    Importing IR-SIM switches matplotlib's backend (it tries interactive ones first) and
    prints what failed; both are undone here."""
    import contextlib
    import io

    import matplotlib

    backend = matplotlib.get_backend()
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            from irsim.lib.algorithm.kinematics import differential_kinematics
    except ImportError:
        return None
    finally:
        matplotlib.use(backend)
    return differential_kinematics


def independent_check(res, agent, *, substeps=(1, 10, 100)):
    """Drive ``agent``'s recorded ``(v, omega)`` through integrators nobody here wrote.

    Returns the largest pose difference (position and heading) between our recorded
    states and ``scipy.integrate.solve_ivp`` (DOP853, rtol = atol = 1e-12) chained
    from the first state, and, when IR-SIM is importable, the same for IR-SIM's
    ``differential_kinematics`` (explicit Euler) with each number of substeps.
    """
    from scipy.integrate import solve_ivp

    p = res.p[:, agent, [0, 1, -1]]
    v, omega, t = res.v[:, agent], res.omega[:, agent], res.t

    def field(_, s, vk, wk):
        return [vk * math.cos(s[2]), vk * math.sin(s[2]), wk]

    def err(poses):
        d = poses - p
        d[:, 2] = np.angle(np.exp(1j * d[:, 2]))
        return float(np.abs(d).max())

    poses = [p[0]]
    s = p[0].copy()
    for k in range(len(t) - 1):
        sol = solve_ivp(field, (t[k], t[k + 1]), s, method="DOP853", rtol=1e-12, atol=1e-12,
                        args=(v[k], omega[k]))
        s = sol.y[:, -1]
        poses.append(s.copy())
    out = {"solve_ivp": err(np.array(poses))}
    differential_kinematics = _irsim_kinematics()
    if differential_kinematics is None:
        return out
    for n in substeps:
        s = p[0].reshape(3, 1).copy()
        poses = [p[0]]
        for k in range(len(t) - 1):
            h = (t[k + 1] - t[k]) / n
            for _ in range(n):
                s = differential_kinematics(s, np.array([[v[k]], [omega[k]]]), h)
            poses.append(s[:, 0].copy())
        out[f"irsim_{n}"] = err(np.array(poses))
    return out


def _compare(key, si_map, uni_map, steps):
    sc0, r0 = _run(si_map, steps)
    sc1, r1 = _run(uni_map, steps)
    m0, m1 = r0.metrics, r1.metrics
    row = {}
    for label, sc, r, mm in (("single_integrator", sc0, r0, m0), ("unicycle", sc1, r1, m1)):
        times = {}
        for share in SHARES:
            pct = round(100 * share)
            target = r0.J[0] - share * (r0.J[0] - r0.J[-1])
            times[f"time_to_cover_{pct}"] = _first_time(r.t, r.J <= target)
            goal = 0.0 if r0.detected is None else share * float(r0.detected[-1].sum())
            times[f"detection_time_{pct}"] = (
                _first_time(r.t, r.detected.sum(axis=1) >= goal) if goal > 0 else None
            )
        row[label] = {
            "path_length_total": float(sum(mm["path_length"])),
            "path_length": mm["path_length"],
            **times,
            "detected_final": None if r.detected is None else float(r.detected[-1].mean()),
            "coverage_fraction": mm["coverage_fraction"],
            "J_initial": mm["J_initial"],
            "J_final": mm["J_final"],
            "J_increases": int(np.count_nonzero(np.diff(r.J) > 0)),
            "J_largest_increase": float(max(0.0, np.diff(r.J).max())) if r.J.size > 1 else 0.0,
            "collisions": mm["collisions"],
            "min_obstacle_distance": mm["min_obstacle_distance"],
            "min_pair_distance": mm["min_pair_distance"],
            "guard_interventions": mm["guard_interventions"],
            "lyapunov": lyapunov_terms(sc, r),
        }
    lim = sc1.kinematics
    vel, chord = sideways_residuals(sc1, r1)
    v_ok = all(
        np.all(np.abs(r1.v[:, i]) <= k.v_max) and np.all(np.abs(r1.omega[:, i]) <= k.omega_max)
        for i, k in enumerate(lim)
    )
    # the unicycle that travels furthest
    agent = int(np.argmax(m1["path_length"]))
    ind = independent_check(r1, agent)
    u = row["unicycle"]
    row["checks"] = {
        "no sideways motion (velocity)": vel < 1e-12,
        "no sideways motion (chord vs mid-arc heading)": chord < 1e-12,
        "|v| <= v_max and |omega| <= omega_max": bool(v_ok),
        "no collision": u["collisions"] == 0,
        "J decreases over the mission": u["J_final"] < u["J_initial"],
        "poses match solve_ivp to 1e-9": ind["solve_ivp"] < 1e-9,
    }
    row["residuals"] = {"velocity": vel, "chord": chord}
    row["independent"] = ind
    row["independent_agent"] = agent
    return row


def _fmt(x, spec=".4g"):
    return "-" if x is None else format(x, spec)


def main(steps=None):
    """Run both pairs; print and return ``{name: {single_integrator, unicycle, checks, ...}}``."""
    out = {}
    for key, si_map, uni_map in PAIRS:
        row = out[key] = _compare(key, si_map, uni_map, steps)
        print(f"\n{key}: {si_map} vs {uni_map}")
        print(f"{'':24s}{'single integrator':>20s}{'unicycle':>14s}")
        for name in ("path_length_total", "time_to_cover_50", "time_to_cover_90",
                     "detection_time_50", "detection_time_90", "detected_final",
                     "coverage_fraction", "J_initial", "J_final", "J_increases",
                     "J_largest_increase", "collisions", "min_obstacle_distance",
                     "guard_interventions"):
            a, b = row["single_integrator"][name], row["unicycle"][name]
            print(f"{name:24s}{_fmt(a):>20s}{_fmt(b):>14s}")
        ly = row["unicycle"]["lyapunov"]
        print("unicycle dJ/dt integrated: translation {translation:.4g}, heading descent "
              "{heading_descent:.4g}, look-ahead term {lookahead_term:.4g} (largest "
              "{lookahead_term_max:.3g}, > 0 at {lookahead_term_positive_steps} steps); "
              "measured change of J {J_change:.4g}".format(**ly))
        res = row["residuals"]
        print(f"sideways residuals: velocity {res['velocity']:.2e}, chord {res['chord']:.2e}")
        print(f"independent integrators (agent {row['independent_agent']}, max pose error): "
              + ", ".join(f"{k} {v:.2e}" for k, v in row["independent"].items()))
        for name, ok in row["checks"].items():
            print(f"  [{'ok' if ok else 'FAIL'}] {name}")
    return out


if __name__ == "__main__":
    main()
