"""Cargo-tail hydrodynamic interaction against resistive-force theory (issue 14, first part).

Three drag models of the same swimmer (``docs/model.md``, "Hydrodynamic interaction"):
``rft`` (the paper's), ``beads`` (the tail a row of spheres, the cargo one sphere, each body
alone) and ``interacting`` (the same spheres seeing each other's flow through the
generalised Rotne-Prager-Yamakawa mobility). ``interacting`` against ``beads`` isolates the
interaction; ``beads`` against ``rft`` is the change of drag model.

1. ``hydrodynamics_resolution.csv``: case (i) at Fig. 2(a)'s design (omega, alpha, delta) =
   (0.5, 10, 2), epsilon = 0.4, full model: V, P against spheres per link (4 .. 32), so the
   digits converged at each resolution can be read off.
2. ``hydrodynamics_delta.csv`` and ``hydrodynamics_delta.png``: the leading-order speed
   coefficient V/epsilon^2 of case (i) against delta at its Table I speed optimum's
   (omega_v, alpha_v) = (0.5713, 10.88), for the three models.

Rows are appended as they finish and a rerun skips those present.

    python experiments/hydrodynamics.py [--out DIR] [--beads M] [--quick]
"""

from __future__ import annotations

import csv
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _script import script_main  # noqa: E402

FIG2A = (0.5, 10.0, 2.0, 3.0)
TABLE1_V = (0.5713, 10.88)  # case (i) speed optimum's omega_v, alpha_v (RFT, Table I)


def _done(path, key):
    if not os.path.exists(path):
        return set()
    with open(path) as f:
        return {tuple(row[k] for k in key) for row in csv.DictReader(f)}


def _append(path, row):
    new = not os.path.exists(path)
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def resolution(js, out, beads_list):
    path = os.path.join(out, "hydrodynamics_resolution.csv")
    done = _done(path, ("hydrodynamics", "beads"))
    sw = js.Swimmer.nondimensional("i", *FIG2A, 0.4)
    for kind in ("interacting", "beads"):
        for m in beads_list:
            if (kind, str(m)) in done:
                continue
            t = time.perf_counter()
            ss = js.steady_state(sw.replace(hydrodynamics=js.Hydrodynamics(kind, m)))
            row = dict(hydrodynamics=kind, beads=m, V=repr(float(ss.V)), P=repr(float(ss.P)),
                       status=ss.status_name(), method=ss.method,
                       seconds=f"{time.perf_counter() - t:.1f}")
            print(row, flush=True)
            _append(path, row)
    ss = js.steady_state(sw)
    print(f"rft: V={float(ss.V)!r} P={float(ss.P)!r}")


def delta_curve(js, out, beads, deltas):
    import jax

    path = os.path.join(out, "hydrodynamics_delta.csv")
    done = _done(path, ("hydrodynamics",))
    for kind in ("rft", "beads", "interacting"):
        if (kind,) in done:
            continue
        hyd = js.Hydrodynamics(kind, beads)

        def V(d):
            sw = js.Swimmer.nondimensional("i", *TABLE1_V, d).replace(hydrodynamics=hyd)
            lo = js.leading_order(sw)
            return lo.V, lo.P

        t = time.perf_counter()
        v, p = map(np.asarray, jax.jit(jax.vmap(V))(np.asarray(deltas)))
        print(f"{kind}: {time.perf_counter() - t:.1f} s", flush=True)
        for d, vi, pi in zip(deltas, v, p):
            _append(path, dict(hydrodynamics=kind, beads=beads if kind != "rft" else "",
                               delta=repr(float(d)), V=repr(float(vi)), P=repr(float(pi))))


def figure(out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(os.path.join(out, "hydrodynamics_delta.csv"))))
    fig, ax = plt.subplots(figsize=(6, 4))
    style = {"rft": ("k-", "resistive-force theory (paper)"),
             "beads": ("C0--", "bead model, no interaction"),
             "interacting": ("C3-", "bead model, cargo-tail interaction")}
    for kind, (ls, label) in style.items():
        sel = [r for r in rows if r["hydrodynamics"] == kind]
        if not sel:
            continue
        d = np.array([float(r["delta"]) for r in sel])
        v = np.array([float(r["V"]) for r in sel])
        i = np.argsort(d)
        ax.plot(d[i], v[i], ls, label=label)
    ax.set_xscale("log")
    ax.axhline(0, color="0.7", lw=0.5)
    ax.set_xlabel(r"$\delta = l / r$")
    ax.set_ylabel(r"$V / \varepsilon^2$ (case i units)")
    ax.set_title(r"case (i), $\omega = 0.5713$, $\alpha = 10.88$, leading order")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "hydrodynamics_delta.png"), dpi=120)


def run(args):
    import jaxswim as js

    if args.beads < 1:
        raise ValueError(f"--beads must be >= 1; got --beads={args.beads}")
    os.makedirs(args.out, exist_ok=True)
    beads_list = (4, 8) if args.quick else (4, 8, 12, 16, 24, 32)
    deltas = np.geomspace(0.3, 30.0, 7 if args.quick else 25)
    resolution(js, args.out, beads_list)
    delta_curve(js, args.out, args.beads, deltas)
    figure(args.out)
    return 0


if __name__ == "__main__":
    script_main(run, __doc__, extra=(
        ("--beads", dict(type=int, default=12, help="spheres per link for the delta curve "
                                                    "(default 12)")),
        ("--quick", dict(action="store_true", help="a smoke test: fewer resolutions and "
                                                   "deltas")),
    ))
