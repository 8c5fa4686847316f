"""Is the planar stroke stable in space? The out-of-plane Floquet multipliers of the
filament's planar periodic orbit over (Sp, Mn) at three amplitudes
(``docs/theory/helix.md``, "The chain in space").

Writes ``stability3d.csv`` and ``stability3d.png`` into ``--out``: for the ``--links``-link
filament with a cargo (``delta = 10``, ``mh = 0``, ``kappa0 = 2``, ``gamma = 3``) under the
planar sinusoidal drive, the largest out-of-plane multiplier ``|mu|`` other than the neutral
one (every body turned about its own axis), from ``stability_in_space`` (the spatial
monodromy of the collocation orbit over one period, by forward mode through diffrax), and
the planar orbit's own largest multiplier. ``|mu| < 1``: a perturbation out of the plane
dies out, and the planar stroke is what an experiment sees.
"""

from __future__ import annotations

import numpy as np

EXTRA = [("--links", dict(type=int, default=4, help="links of the filament (default 4)")),
         ("--points", dict(type=int, default=7, help="grid points per axis (default 7)"))]
EPSILONS = (0.5, 1.0, 1.5)


def grid(links=4, points=7):
    import jaxswim as js

    sp = np.geomspace(1.5, 8.0, points)
    mn = np.geomspace(0.5, 16.0, points)
    out = np.full((len(EPSILONS), points, points), np.nan)
    planar = np.full_like(out, np.nan)
    for e, eps in enumerate(EPSILONS):
        for i, s in enumerate(sp):
            for j, m in enumerate(mn):
                ch = js.Chain.filament(links, float(s), float(m), 10.0, epsilon=eps)
                try:
                    r = js.stability_in_space(ch)
                except (RuntimeError, ValueError):
                    continue
                mu = np.abs(np.asarray(r["out_of_plane"]))
                rest = mu[np.abs(mu - 1) > 1e-9]
                out[e, i, j] = rest.max() if rest.size else np.nan
                planar[e, i, j] = np.max(np.abs(np.asarray(r["in_plane"])))
    return sp, mn, out, planar


def run(args):
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sp, mn, out, planar = grid(args.links, args.points)
    with open(os.path.join(args.out, "stability3d.csv"), "w") as fh:
        fh.write("epsilon,sp,mn,out_of_plane_radius,in_plane_radius,stable_3d\n")
        for e, eps in enumerate(EPSILONS):
            for i, s in enumerate(sp):
                for j, m in enumerate(mn):
                    r = out[e, i, j]
                    fh.write(f"{eps},{s:.6g},{m:.6g},{r:.8g},{planar[e, i, j]:.8g},"
                             f"{'' if np.isnan(r) else bool(r < 1)}\n")
    fig, ax = plt.subplots(1, len(EPSILONS), figsize=(4.2 * len(EPSILONS), 3.8),
                           sharey=True, constrained_layout=True)
    for e, eps in enumerate(EPSILONS):
        pc = ax[e].pcolormesh(mn, sp, out[e], shading="nearest", vmin=0, vmax=1.2,
                              cmap="viridis")
        if np.nanmax(out[e]) >= 1 > np.nanmin(out[e]):
            ax[e].contour(mn, sp, out[e], levels=[1.0], colors="r")
        ax[e].set_xscale("log")
        ax[e].set_yscale("log")
        ax[e].set_xlabel("Mn")
        ax[e].set_title(f"ε = {eps} rad", fontsize=9)
    ax[0].set_ylabel("Sp")
    fig.colorbar(pc, ax=ax, label="largest out-of-plane |μ| (red: 1)")
    fig.suptitle(f"{args.links}-link filament, δ = 10: the planar stroke's stability in "
                 "space", fontsize=10)
    fig.savefig(os.path.join(args.out, "stability3d.png"), dpi=130)
    plt.close(fig)
    for e, eps in enumerate(EPSILONS):
        done = np.isfinite(out[e])
        unstable = int(np.sum(out[e][done] >= 1))
        print(f"epsilon {eps}: {int(done.sum())} of {out[e].size} orbits computed, "
              f"{unstable} unstable out of the plane; largest out-of-plane |mu| "
              f"{np.nanmax(out[e]):.4g}, smallest {np.nanmin(out[e]):.4g}")
    return 0
