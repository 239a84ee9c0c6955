"""Figs. 2 and 7 of the paper for the shipped parameters: h of eq. 9 and f of eq. 20, with the
capped alternatives (``barrier: capped``) beside them.

    python examples/plot_laws.py [--out docs/figures/laws.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from descswarm_geo.controller import (
    capped_barrier,
    capped_collision_potential,
    collision_potential,
    h,
)

OBSTACLE = {"r": 0.2, "R": 2.0, "M": 5.0}  # maps/fig3.yaml ... (every shipped 2-D map)
FIG2 = {"r": 2.0, "R": 8.0, "M": 5.0}  # the paper's Fig. 2
COLLISION = {"r": 0.5, "R": 1.5, "D": 6.0, "d": 9.0, "M": 100.0}  # maps/fig8.yaml


def main(out="docs/figures/laws.png") -> dict:
    """Draw the figure; returns the values it shows at a few distances."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    for ax, par, title in ((axes[0], FIG2, "h, Fig. 2 (r = 2, R = 8)"),
                           (axes[1], OBSTACLE, "h, shipped maps (r = 0.2, R = 2, M = 5)")):
        x = np.linspace(0.0, par["R"] * 1.15, 2000)
        ax.semilogy(x, h(x, **par)[0], label="eq. 9 (barrier: paper)")
        ax.semilogy(x, capped_barrier(x, **par)[0], "--", label="capped (barrier: capped)")
        ax.axvline(par["r"], color="grey", lw=0.8)
        ax.axvline(par["R"], color="grey", lw=0.8)
        ax.set_ylim(1e-3, 1e3)
        ax.set_xlabel("distance to the obstacle x")
        ax.set_title(title)
        ax.legend()
    c = COLLISION
    x = np.linspace(0.0, c["d"] * 1.1, 4000)
    ax = axes[2]
    ax.semilogy(x, collision_potential(x, **c)[0], label="eq. 20 (barrier: paper)")
    ax.semilogy(x, capped_collision_potential(x, **c)[0], "--", label="capped")
    for v in (c["r"], c["R"], c["D"], c["d"]):
        ax.axvline(v, color="grey", lw=0.8)
    ax.set_ylim(1e-3, 1e4)
    ax.set_xlabel("distance between agents x")
    ax.set_title("f, Fig. 7 (fig8.yaml: r 0.5, R 1.5, D 6, d 9, M 100)")
    ax.legend()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    probe = np.array([0.6, 1.12])
    return {
        "h_paper": h(probe, **OBSTACLE)[0].tolist(),
        "h_capped": capped_barrier(probe, **OBSTACLE)[0].tolist(),
        "f_paper_7.5": float(collision_potential(np.array([7.5]), **c)[0][0]),
        "f_capped_7.5": float(capped_collision_potential(np.array([7.5]), **c)[0][0]),
        "out": str(out),
    }


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures/laws.png")
    print(main(ap.parse_args().out))
