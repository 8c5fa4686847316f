"""Optimal field waveforms against the best sinusoid (issue 12).

The drive ``epsilon w(tau)``, ``w = sum_{k<=K} a_k sin k tau + b_k cos k tau``, is optimised
for the mean speed V under a peak bound (``max|psi| <= epsilon``) or an RMS bound (the
sinusoid's), with the body fixed (``jaxswim.optimize(..., waveform=K)``; ``docs/theory/waveforms.md``,
"Waveform optimisation"), for two swimmers:

- case (i) at its Table I speed optimum (omega, alpha, delta) = (0.5713, 10.88, 1.7017);
- the 16-link filament with a cargo, Sp = 3, Mn = 2, delta = 10.

1. ``waveforms.csv``: the gain V_waveform / V_best sinusoid for K = 1, 3, 7, 15 (K = 1 is the
   sinusoid itself, the reference of the K = 3 run, gain 1 by construction), leading order and full model at epsilon = 0.3,
   0.6, 1.0, under each bound. Case (i) frees every harmonic (full-period collocation); the
   filament's full model frees the odd harmonics only (the half-period fast path: its
   full-period Jacobian at K = 15 is 2040-square); at K = 15 it runs 2 starts and comes
   last (each optimisation took over 10 minutes on 2 cores). Rows are appended as they
   finish and a rerun skips those present: an interrupted run loses nothing.
2. ``waveforms.png``: the optimal waveforms psi(tau) over one period next to the sinusoid
   (peak bound, full model, epsilon = 0.6, K = 3, 7, 15), and the strokes they produce
   (case (i): the joint angle phi; the filament: the last link's angle).

    python experiments/waveforms.py [--out DIR] [--quick] [--figure-only]

``--quick`` (K = 1, 3; epsilon = 0.3) is a smoke test; ``--figure-only`` draws the figure
from the rows already in ``waveforms.csv``.
"""

from __future__ import annotations

import csv
import math
import os
import time

import numpy as np


CASE_I = dict(omega=0.571261193460283, alpha=10.878908122644802, delta=1.7016782241168131)
FILAMENT = dict(sp=3.0, mn=2.0, delta=10.0)
KS = (1, 3, 7, 15)
EPSILONS = (None, 0.3, 0.6, 1.0)  # None: the leading order
FIELDS = ("system", "model", "epsilon", "constraint", "K", "parity", "starts", "V",
          "V_sinusoid",
          "gain", "peak", "rms", "converged", "iterations", "evaluations", "seconds", "a", "b")


def systems():
    return {"case i": dict(case="i", fix=CASE_I), "filament16": dict(links=16, fix=FILAMENT)}


def parity_of(system, eps):
    return "odd" if (system == "filament16" and eps is not None) else "all"


def starts_of(system, eps, K):
    """4 starts (sinusoid, square wave, 2 random), but 2 (no random) for the filament's full
    model at K = 15: there each SLSQP run from a random shape took over 10 minutes."""
    return 2 if (system == "filament16" and eps is not None and K == 15) else 4


def run_one(system, eps, constraint, K):
    import jaxswim as js

    spec = dict(systems()[system])
    kw = dict(model="leading-order" if eps is None else "full", epsilon=eps,
              waveform=K, constraint=constraint, parity=parity_of(system, eps),
              fix=spec.pop("fix"), throw=False, n_starts=starts_of(system, eps, K))
    if "links" in spec:
        kw["links"] = spec["links"]
    else:
        kw["case"] = spec["case"]
    t = time.perf_counter()
    r = js.optimize("V", **kw)
    return r, time.perf_counter() - t


def table(path, ks, epsilons):
    done = set()
    if os.path.exists(path):
        with open(path) as f:
            for row in csv.DictReader(f):
                done.add((row["system"], row["epsilon"], row["constraint"], int(row["K"])))
    new = not os.path.exists(path)
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        if new:
            w.writeheader()
        order = [(system, eps, constraint, K) for system in systems() for eps in epsilons
                 for constraint in ("peak", "rms") for K in ks]
        # the slowest rows (the filament's full model at K = 15) last, the peak bound last
        order.sort(key=lambda t: (t[0] == "filament16" and t[1] is not None and t[3] == 15,
                                  t[2] == "peak"))
        for system, eps, constraint, K in order:
            key = (system, "" if eps is None else repr(eps), constraint, K)
            if key in done or K == 1:
                continue
            r, sec = run_one(system, eps, constraint, K)
            if 1 in ks and (*key[:3], 1) not in done:
                # K = 1 is the sinusoid reference of the same problem
                s = r.sinusoid
                w.writerow(dict(
                    system=system, model=r.model, epsilon=key[1],
                    constraint=constraint, K=1, parity=r.parity, starts=1,
                    V=s["V"],
                    V_sinusoid=s["V"], gain=1.0,
                    peak=math.hypot(s["a"], s["b"]),
                    rms=math.hypot(s["a"], s["b"]) / math.sqrt(2),
                    converged=s["converged"], iterations="", evaluations="",
                    seconds="", a=f"{s['a']:.6g}", b=f"{s['b']:.6g}"))
                done.add((*key[:3], 1))
            w.writerow(dict(
                system=system, model=r.model, epsilon=key[1],
                constraint=constraint, K=K, parity=r.parity,
                starts=starts_of(system, eps, K), V=r.V,
                V_sinusoid=r.sinusoid["V"], gain=r.gain, peak=r.peak, rms=r.rms,
                converged=r.converged, iterations=r.iterations,
                evaluations=r.evaluations, seconds=round(sec, 1),
                a=" ".join(f"{v:.6g}" for v in r.a),
                b=" ".join(f"{v:.6g}" for v in r.b)))
            f.flush()
            print(f"  {system:<10} {r.model:<13} eps={key[1] or '-':<4} "
                  f"{constraint:<4} K={K:<2}: gain {r.gain:.4f} (V {r.V:.5g}, "
                  f"sinusoid {r.sinusoid['V']:.5g}), peak {r.peak:.6f}, "
                  f"{'converged' if r.converged else 'NOT converged'}, "
                  f"{sec:.0f} s", flush=True)


def orbit_full_period(model, n):
    """One period of the orbit: phases (M,) and angles (M, N+1)."""
    import jaxswim as js

    tau, A, *_ = js.periodic_orbit(model, n)
    tau, A = np.asarray(tau), np.asarray(A)
    if tau[-1] < math.pi:  # half period: the other half by a(tau + pi) = -a(tau)
        tau, A = np.concatenate([tau, tau + math.pi]), np.concatenate([A, -A])
    return np.append(tau, 2 * math.pi), np.vstack([A, A[:1]])


def figure(path, rows, eps=0.6):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import jaxswim as js
    from jaxswim._collocation import waveform_nodes

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    tau = np.linspace(0, 2 * math.pi, 2001)
    for i, (system, spec) in enumerate(systems().items()):
        base = (js.Swimmer.nondimensional("i", epsilon=eps, **spec["fix"]) if "case" in spec
                else js.Chain.filament(16, epsilon=eps, **spec["fix"]))
        sel = [r for r in rows if r["system"] == system and r["epsilon"] == repr(eps)
               and r["constraint"] == "peak"]
        curves = [("sinusoid", np.array([1.0]), np.array([0.0]), 1.0)]
        for r in sorted(sel, key=lambda r: int(r["K"])):
            if int(r["K"]) > 1:
                curves.append((f"K = {r['K']} (gain {float(r['gain']):.3f})",
                               np.array(r["a"].split(), float), np.array(r["b"].split(), float),
                               float(r["gain"])))
        for label, a, b, _ in curves:
            # a time shift changes nothing: draw each with its fundamental a pure sine
            phi = math.atan2(b[0], a[0])
            k = np.arange(1, a.size + 1)
            c, sn = np.cos(-k * phi), np.sin(-k * phi)
            a, b = a * c - b * sn, a * sn + b * c
            w = js.Waveform(a, b)
            axes[i, 0].plot(tau, eps * np.asarray(w(tau)), label=label)
            model = base.replace(waveform=w)
            t, A = orbit_full_period(model, waveform_nodes(eps, a.size))
            angle = A[:, 1] if A.shape[1] == 2 else A[:, 0] + A[:, 1:].sum(axis=1)
            axes[i, 1].plot(t, angle, label=label)
        axes[i, 0].set_title(f"{system}: optimal waveforms, peak bound, epsilon = {eps:g}")
        axes[i, 0].set_ylabel("psi [rad]")
        axes[i, 1].set_title(f"{system}: stroke ({'joint angle phi' if i == 0 else 'last link angle'})")
        axes[i, 1].set_ylabel("angle [rad]")
        for ax in axes[i]:
            ax.set_xlabel("tau = omega t")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"  wrote {path}")


def run(args):
    import jaxswim as js

    js.enable_compilation_cache()
    os.makedirs(args.out, exist_ok=True)
    ks, epsilons = ((1, 3), (None, 0.3)) if args.quick else (KS, EPSILONS)
    path = os.path.join(args.out, "waveforms.csv")
    if not args.figure_only:
        print("gain of the optimal waveform over the best sinusoid:")
        table(path, ks, epsilons)
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not args.quick:
        figure(os.path.join(args.out, "waveforms.png"), rows)
    return 0


#: the script's options beyond --out (``(flag, argparse kwargs)`` pairs)
EXTRA = (("--quick", dict(action="store_true", help="a smoke test (K = 1, 3)")),
        ("--figure-only", dict(action="store_true",
                               help="only draw waveforms.png from the rows of waveforms.csv")),)
