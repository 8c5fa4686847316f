"""Optimal stiffness and magnetisation profiles of a flexible magnetic tail (issue 13).

The filament with a cargo (``Chain.filament``: Sp, Mn, delta = L/r, kappa0 = 2, gamma = 3),
its mean speed V maximised over the stiffness of the interior joints and the magnetisation of
the links, with the magnetic moment and the interior compliance held exactly and every ratio
to the uniform value in [0.1, 10] (``jaxswim.optimize(..., free=("stiffness",
"magnetisation"))``; ``docs/theory/optimisation.md``, "Profile optimisation").

1. ``profiles.png`` / ``profiles.csv``: the optimal profiles along the tail for N = 8, 16, 32
   (leading order, Sp = 3, Mn = 2, delta = 10), k_j at the joints s = j/N and h_j at the
   link centres s = (j - 1/2)/N. Printed: how far each N's profile is from the next one's
   (the finer profile sampled at the coarser positions by linear interpolation).
2. ``profiles_stroke.png``: the stroke of the optimal 16-link tail (full model, epsilon =
   0.3) next to the uniform tail's, one period of the periodic steady state.
3. ``profiles_gain.csv``: the gain V_opt / V_uniform for (Sp, Mn) in {1.5, 3, 6} x {1, 2, 4}
   at N = 16, delta = 10, leading order and full model at epsilon = 0.3.

    python experiments/profiles.py [--out DIR] [--quick]

``--quick`` (N = 4, 6, a 2 x 2 grid) is a smoke test.
"""

from __future__ import annotations

import csv
import math
import os
import time

import numpy as np


FREE = ("stiffness", "magnetisation")
DESIGN = dict(sp=3.0, mn=2.0, delta=10.0)
NS = (8, 16, 32)
STROKE_N, STROKE_EPS = 16, 0.3
SP_GRID, MN_GRID = (1.5, 3.0, 6.0), (1.0, 2.0, 4.0)


def optimal_profiles(ns):
    import jaxswim as js

    out = {}
    for n in ns:
        t = time.perf_counter()
        r = js.optimize("V", links=n, free=FREE, fix=DESIGN)
        out[n] = r
        print(f"  N = {n:2d}: V = {r.V:.6g} (uniform {r.uniform['V']:.6g}, gain {r.gain:.4f}); "
              f"{r.iterations} iterations, |Pg| = {r.grad_norm:.1e}, budgets to "
              f"{max(r.residuals.values()):.0e}; {len(r.at_bound)} of {r.y.size} entries at a "
              f"bound ({time.perf_counter() - t:.0f} s)")
    return out


def positions(n):
    return np.arange(n) / n, (np.arange(n) + 0.5) / n  # joints (k_0 at s = 0), link centres


def profile_distances(res):
    """max |profile_N - profile_2N| at the N positions (interior joints, link centres)."""
    ns = sorted(res)
    rows = []
    for a, b in zip(ns, ns[1:]):
        sa_k, sa_h = positions(a)
        sb_k, sb_h = positions(b)
        dk = np.max(np.abs(np.log(res[a].k[1:]) - np.interp(sa_k[1:], sb_k[1:],
                                                            np.log(res[b].k[1:]))))
        dh = np.max(np.abs(np.log(res[a].h) - np.interp(sa_h, sb_h, np.log(res[b].h))))
        rows.append((a, b, dk, dh, res[b].V / res[a].V - 1))
    return rows


def write_profiles_csv(res, path):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["links", "kind", "j", "s", "value"])
        for n, r in res.items():
            sk, sh = positions(n)
            for j in range(n):
                w.writerow([n, "k", j, repr(float(sk[j])), repr(float(r.k[j]))])
            for j in range(n):
                w.writerow([n, "h", j + 1, repr(float(sh[j])), repr(float(r.h[j]))])


def plot_profiles(res, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for i, (n, r) in enumerate(res.items()):
        sk, sh = positions(n)
        a1.semilogy(sk[1:], r.k[1:], "o-", ms=3, color=f"C{i}", label=f"N = {n}")
        a2.semilogy(sh, r.h, "o-", ms=3, color=f"C{i}", label=f"N = {n} (gain {r.gain:.3f})")
    for ax, name in ((a1, r"stiffness $k_j\,/\,(A/l)$ at joint $s = j/N$"),
                     (a2, r"magnetisation $h_j\,/\,(m l)$ at link centre")):
        ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
        ax.set_xlabel("s / L (cargo at 0)")
        ax.set_title(name, fontsize=10)
        ax.set_ylim(0.07, 14)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("V-optimal profiles (leading order), Sp = 3, Mn = 2, L/r = 10; moment and "
                 "interior compliance fixed, ratios in [0.1, 10]", fontsize=10)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_strokes(orbits, path):
    import jax.numpy as jnp
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import jaxswim as js

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True, constrained_layout=True)
    for ax, (label, o) in zip(axes, orbits.items()):
        m = o["t"].size
        frames = 8
        cols = plt.cm.plasma(np.linspace(0.0, 0.85, frames))
        for k in range(frames):
            i = k * m // frames
            _, ends = js.bodies(o["chain"], jnp.asarray(o["q"][i]))
            ends = np.asarray(ends)
            ax.plot(ends[:, 0] - o["q"][i, 0], ends[:, 1], "-", color=cols[k], lw=1.6,
                    label=f"{o['t'][i] / (2 * math.pi):.3f} T")
        ax.set_title(f"{label}: V = {o['V']:.4g} L omega", fontsize=10)
        ax.set_xlabel("x / L (joint 0 at 0)")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("y / L")
    axes[1].legend(fontsize=7, ncol=2)
    fig.suptitle(f"stroke of the {STROKE_N}-link tail over one period, full model, epsilon = "
                 f"{STROKE_EPS:g} (Sp 3, Mn 2, L/r 10)", fontsize=10)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def gain_table(links, sps, mns, eps):
    import jaxswim as js

    rows = []
    for sp in sps:
        for mn in mns:
            fix = dict(sp=sp, mn=mn, delta=10.0)
            lo = js.optimize("V", links=links, free=FREE, fix=fix)
            full = js.optimize("V", links=links, free=FREE, fix=fix, model="full", epsilon=eps,
                               throw=False)
            rows.append(dict(sp=sp, mn=mn, gain_lo=lo.gain, V_lo=lo.V, V_uniform_lo=lo.uniform["V"],
                             gain_full=full.gain, V_full=full.V,
                             V_uniform_full=full.uniform["V"], status_full=full.status))
            print(f"  Sp = {sp:g}, Mn = {mn:g}: leading order gain {lo.gain:.4f}; full model "
                  f"(eps {eps:g}) gain {full.gain:.4f} ({full.status})", flush=True)
    return rows


def run(args):
    import jaxswim as js
    from .filament import stroke_orbit

    t0 = time.perf_counter()
    ns = (4, 6) if args.quick else NS
    print("optimal profiles (leading order) ...")
    res = optimal_profiles(ns)
    print("distance between consecutive N (max |log ratio| at the coarser positions):")
    for a, b, dk, dh, dv in profile_distances(res):
        print(f"  N = {a} -> {b}: stiffness {dk:.3f}, magnetisation {dh:.3f}; V {dv:+.2e}")
    if not args.quick:
        write_profiles_csv(res, os.path.join(args.out, "profiles.csv"))
        plot_profiles(res, os.path.join(args.out, "profiles.png"))
    print(f"stroke: N = {STROKE_N}, full model at epsilon = {STROKE_EPS} ...")
    n = 4 if args.quick else STROKE_N
    opt = js.optimize("V", links=n, free=FREE, fix=DESIGN, model="full", epsilon=STROKE_EPS)
    uni = js.Chain.filament(n, epsilon=STROKE_EPS, **DESIGN)
    best = uni.replace(k=np.asarray(uni.k)[1] * opt.k, h=np.asarray(uni.h)[0] * opt.h)
    orbits = {"uniform": stroke_orbit(uni), "optimal profiles": stroke_orbit(best)}
    print(f"  V uniform {orbits['uniform']['V']:.6g}, optimal {orbits['optimal profiles']['V']:.6g}"
          f" (optimiser: {opt.V:.6g}, gain {opt.gain:.4f})")
    if not args.quick:
        plot_strokes(orbits, os.path.join(args.out, "profiles_stroke.png"))
    print("gain over the uniform filament, N = 16, delta = 10 ...")
    grid = ((SP_GRID[:2], MN_GRID[:2]) if args.quick else (SP_GRID, MN_GRID))
    rows = gain_table(4 if args.quick else 16, *grid, STROKE_EPS)
    if not args.quick:
        path = os.path.join(args.out, "profiles_gain.csv")
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {path}")
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0


#: the script's options beyond --out (``(flag, argparse kwargs)`` pairs)
EXTRA = (("--quick", dict(action="store_true")),)
