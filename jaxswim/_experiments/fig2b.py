"""Fig. 2(b) of Gutman & Or (2016): contours of the mean speed at the speed-optimal frequency,
V(omega_v) / eps^2 (eq. 21), over the stiffness alpha and the size ratio delta, for gamma = 3
(case i, normalised units r / t_m). The ridge alpha_v(delta) (eq. 22, corrected) is drawn
and the global optimum (found by ``jaxswim.optimize``) marked.

    python experiments/fig2b.py [--out DIR]       (= jaxswim reproduce fig2b --out DIR)

Writes fig2b.png.
"""

from __future__ import annotations

import os

import numpy as np

GAMMA = 3.0


def compute(n=160, alpha_range=(0.3, 300.0), delta_range=(0.2, 8.0), gamma=GAMMA):
    import jaxswim as js

    cf = js.closed_form
    a = np.geomspace(*alpha_range, n)
    d = np.linspace(*delta_range, n)
    A, D = np.meshgrid(a, d, indexing="xy")
    V = np.asarray(cf.speed_at_omega_v(A, D, gamma))
    best = js.optimize("V", "i", gamma=gamma)
    ridge = np.asarray(cf.alpha_v(d, gamma))
    return dict(alpha=a, delta=d, V=V, ridge=ridge, best=best)


def plot(data, path, gamma=GAMMA):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    best = data["best"]
    fig, ax = plt.subplots(figsize=(7, 5.2), constrained_layout=True)
    scale = 1e3
    Z = data["V"] * scale
    levels = np.linspace(0, best.V * scale, 13)[1:]
    cs = ax.contour(data["alpha"], data["delta"], Z, levels=levels, cmap="viridis")
    ax.clabel(cs, fmt="%.2f", fontsize=7)
    cf = ax.contourf(data["alpha"], data["delta"], Z, levels=np.r_[0, levels], cmap="viridis",
                     alpha=0.25)
    cb = fig.colorbar(cf, ax=ax)
    cb.set_label(r"$V(\omega_v)\,/\,\varepsilon^2$  [$10^{-3}$ r / t$_m$]")
    ax.plot(data["ridge"], data["delta"], "w--", lw=1.2,
            label=r"$\alpha_v(\delta)$, eq. (22) corrected")
    ax.plot(best.alpha, best.delta, "r*", ms=15, mec="k",
            label=(f"global optimum: $\\alpha_v$ = {best.alpha:.4g}, $\\delta_v$ = "
                   f"{best.delta:.4g},\n$\\omega_v$ = {best.omega:.4g}, "
                   f"$V/\\varepsilon^2$ = {best.V:.4g}"))
    ax.set_xscale("log")
    ax.set_xlim(data["alpha"][0], data["alpha"][-1])
    ax.set_xlabel(r"stiffness $\alpha = t_m / t_k$")
    ax.set_ylabel(r"size ratio $\delta = l / r$")
    ax.set_title(f"Fig. 2(b): $V(\\omega_v)$, case (i), $\\gamma$ = {gamma:g}")
    ax.legend(fontsize=8, loc="upper right", framealpha=0.9)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def make(out_dir, n=160):
    data = compute(n)
    return plot(data, os.path.join(out_dir, "fig2b.png")), data


def run(args):
    png, data = make(args.out)
    b = data["best"]
    print(f"Fig. 2(b): global maximum of V(omega_v) at alpha = {b.alpha:.6g}, delta = "
          f"{b.delta:.6g}, omega = {b.omega:.6g}: V = {b.V:.6g} eps^2 r/t_m "
          "(paper: 10.88, 1.7016, 0.5713, 3.1e-3)")
    print(f"wrote {png}")
    return 0


#: the script's options beyond --out (``(flag, argparse kwargs)`` pairs)
EXTRA = ()
