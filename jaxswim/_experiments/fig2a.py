"""Fig. 2(a) of Gutman & Or (2016): X, V and eta against the frequency omega for
epsilon = 0.4, gamma = 3, alpha = 10, delta = 2 (case i, normalised units: lengths in r,
times in t_m). Leading order (eps^2 x eqs. 12, 16) dashed, the full nonlinear periodic steady
state (``steady_state_batch``) solid; the leading-order optimal frequencies omega_x, omega_v,
omega_eta (eqs. 18-20) marked, and the full model's optima (grid maxima refined by a parabola
in log omega) listed in the CSV header line printed.

    python experiments/fig2a.py [--out DIR]       (= jaxswim reproduce fig2a --out DIR)

Writes fig2a.png and fig2a.csv.
"""

from __future__ import annotations

import csv
import os

import numpy as np

DESIGN = dict(epsilon=0.4, gamma=3.0, alpha=10.0, delta=2.0)


def compute(n_omega=61, omega_range=(1e-2, 1e1), **over):
    """Curves on a log grid of omega: dict of arrays (``omega``, ``*_lo``, ``*_full``,
    ``status``) and the optimal frequencies ``omega_x, omega_v, omega_eta``."""
    import jaxswim as js

    p = {**DESIGN, **over}
    cf = js.closed_form
    w = np.geomspace(*omega_range, n_omega)
    e2 = p["epsilon"] ** 2
    a, d, g = p["alpha"], p["delta"], p["gamma"]
    res = js.steady_state_batch("i", w, a, d, g, p["epsilon"])
    out = dict(omega=w, X_lo=e2 * np.asarray(cf.displacement(w, a, d, g)),
               V_lo=e2 * np.asarray(cf.speed(w, a, d, g)),
               eta_lo=e2 * np.asarray(cf.efficiency(w, a, d, g)),
               X_full=res["X"], V_full=res["V"], eta_full=res["eta"], status=res["status"])
    opt = {"omega_x": float(cf.omega_x(a, d, g)), "omega_v": float(cf.omega_v(a, d, g)),
           "omega_eta": float(cf.omega_eta(a, d, g))}
    for q in ("X", "V", "eta"):
        opt[f"{q}_full_peak_omega"] = _peak(w, out[f"{q}_full"])
    return out, opt, p


def _peak(w, y):
    """omega of the grid maximum, refined by a parabola through three points in log omega."""
    y = np.where(np.isfinite(y), y, -np.inf)
    i = int(np.argmax(y))
    if 0 < i < len(w) - 1:
        x = np.log(w[i - 1:i + 2])
        c = np.polyfit(x, y[i - 1:i + 2], 2)
        if c[0] < 0:
            return float(np.exp(-c[1] / (2 * c[0])))
    return float(w[i])


def plot(data, opt, p, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.0), constrained_layout=True)
    w = data["omega"]
    labels = {"X": ("X  [r]", "displacement per cycle"),
              "V": (r"V  [r / t$_m$]", "mean speed"),
              "eta": (r"$\eta = V^2/\bar P$  [normalised]", "efficiency")}
    colours = {"omega_x": "tab:blue", "omega_v": "tab:red", "omega_eta": "tab:green"}
    names = {"omega_x": r"$\omega_x$", "omega_v": r"$\omega_v$", "omega_eta": r"$\omega_\eta$"}
    for ax, q in zip(axes, ("X", "V", "eta")):
        ax.plot(w, data[f"{q}_full"], "k-", lw=1.8, label="full nonlinear")
        ax.plot(w, data[f"{q}_lo"], "k--", lw=1.4, label=r"leading order ($\varepsilon^2$)")
        for k, c in colours.items():
            ax.axvline(opt[k], color=c, ls=":", lw=1.3,
                       label=f"{names[k]} = {opt[k]:.3g}")
        ax.set_xscale("log")
        ax.set_xlabel(r"frequency $\omega$  [1 / t$_m$]")
        ax.set_ylabel(labels[q][0])
        ax.set_title(labels[q][1])
        ax.grid(alpha=0.3, which="both", lw=0.5)
        ax.set_ylim(bottom=0)
    axes[0].legend(fontsize=8, loc="upper right")
    bad = int(np.sum(data["status"] != 0))
    fig.suptitle(f"Fig. 2(a): case (i), $\\varepsilon$ = {p['epsilon']:g} rad, "
                 f"$\\gamma$ = {p['gamma']:g}, $\\alpha$ = {p['alpha']:g}, "
                 f"$\\delta$ = {p['delta']:g}"
                 + (f"  ({bad} full-model points not converged)" if bad else ""))
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def write_csv(data, path):
    keys = ["omega", "X_lo", "X_full", "V_lo", "V_full", "eta_lo", "eta_full", "status"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for i in range(len(data["omega"])):
            w.writerow([repr(float(data[k][i])) if k != "status" else int(data[k][i])
                        for k in keys])
    return path


def make(out_dir, n_omega=61):
    """Compute, draw and write ``fig2a.png`` and ``fig2a.csv`` in ``out_dir``."""
    data, opt, p = compute(n_omega)
    png = plot(data, opt, p, os.path.join(out_dir, "fig2a.png"))
    write_csv(data, os.path.join(out_dir, "fig2a.csv"))
    return png, data, opt


def run(args):
    png, data, opt = make(args.out)
    i = int(np.argmin(np.abs(np.log(data["omega"] / opt["omega_v"]))))
    gap = 1 - data["V_full"][i] / data["V_lo"][i]
    print("Fig. 2(a): optimal frequencies (leading order, eqs. 18-20): "
          + ", ".join(f"{k} = {opt[k]:.5g}" for k in ("omega_x", "omega_v", "omega_eta")))
    print("  full model (grid peaks): "
          + ", ".join(f"{q}: omega = {opt[f'{q}_full_peak_omega']:.4g}"
                      for q in ("X", "V", "eta")))
    print(f"  full V is {100 * gap:.2f}% below the leading order near omega_v "
          f"(omega = {data['omega'][i]:.4g})")
    print(f"wrote {png} and {os.path.join(args.out, 'fig2a.csv')}")
    return 0


#: the script's options beyond --out (``(flag, argparse kwargs)`` pairs)
EXTRA = ()
