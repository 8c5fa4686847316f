"""Cargo-tail hydrodynamic interaction against resistive-force theory (issue 14, first part).

Three drag models of the same swimmer (``docs/theory/hydrodynamics.md``, "Hydrodynamic interaction"):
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

3. ``hydrodynamics_table1.csv``: Table I's case (i) speed optimum (omega_v, alpha_v,
   delta_v, V/epsilon^2 at leading order, 8 starts) for each drag model and resolution.
4. ``hydrodynamics_table2.csv``: the Table II predictions (leading order) of the five
   swimmers, RFT beside the bead models (``--beads`` spheres per link);
   ``hydrodynamics_table2_full.csv``: the same with the full model at each swimmer's
   epsilon (interacting; RFT's full rows are in ``table2.csv``).
5. ``hydrodynamics_filament.csv`` and ``hydrodynamics_filament.png``: the Dreyfus-type
   16-link filament (Mn = 2, delta = 10): leading-order V per epsilon^2 against Sp, RFT
   beside the bead models (``FILAMENT_BEADS`` spheres per link).

Rows are appended as they finish and a rerun skips those present.

    python experiments/hydrodynamics.py [--out DIR] [--beads M] [--quick] [--only PART]
"""

from __future__ import annotations

import csv
import os
import time

import numpy as np


FIG2A = (0.5, 10.0, 2.0, 3.0)
TABLE1_V = (0.5713, 10.88)  # case (i) speed optimum's omega_v, alpha_v (RFT, Table I)
#: Table I rows: (drag model, spheres per link)
TABLE1_MODELS = (("rft", 0), ("beads", 12), ("interacting", 8), ("interacting", 12),
                 ("interacting", 16), ("interacting-extrapolated", 12))
FILAMENT_LINKS, FILAMENT_BEADS = 16, 2
TABLE2_FULL_TABLE = 32  # tabulated: the direct drag took over 25 min for one swimmer; an orbit
# that bends past the table is flagged outside_table
PARTS = ("resolution", "delta", "table1", "table2", "table2full", "filament")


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


def table1(js, out, models):
    path = os.path.join(out, "hydrodynamics_table1.csv")
    done = _done(path, ("hydrodynamics", "beads"))
    for kind, m in models:
        if (kind, str(m)) in done:
            continue
        t = time.perf_counter()
        # "-extrapolated": the Richardson extrapolation from m and 2m spheres per link
        base = kind.removesuffix("-extrapolated")
        fam = js.PaperCase("i", js.Hydrodynamics(base, m, 0, kind != base) if m else kind)
        r = js.optimize("V", fam, throw=False)
        row = dict(hydrodynamics=kind, beads=m, omega_v=repr(float(r.omega)),
                   alpha_v=repr(float(r.alpha)), delta_v=repr(float(r.delta)),
                   V=repr(float(r.V)), converged=bool(r.converged),
                   at_bound=" ".join(r.at_bound), seconds=f"{time.perf_counter() - t:.1f}")
        print(row, flush=True)
        _append(path, row)


def table2(js, out, beads, model="leading-order"):
    """Table II at leading order (RFT and interacting), or with the full model at each
    swimmer's epsilon (interacting, the drag tabulated with TABLE2_FULL_TABLE nodes; RFT's full-model rows are
    in ``table2.csv``)."""
    from jaxswim import _predict

    full = model == "full"
    path = os.path.join(out, "hydrodynamics_table2" + ("_full" if full else "") + ".csv")
    done = _done(path, ("hydrodynamics", "name"))
    for kind in (("interacting",) if full else ("rft", "beads", "interacting")):
        hyd = js.Hydrodynamics(kind, beads, TABLE2_FULL_TABLE if full else 0)
        for name in _predict.PRESETS:
            if (kind, name) in done:
                continue
            t = time.perf_counter()
            p = _predict.predict(name, model, hydrodynamics=hyd)
            row = dict(hydrodynamics=kind, beads=beads if kind != "rft" else "", name=name,
                       V_alpha_um_s=_um(p.V_alpha), delta_opt=_g(p.delta_opt),
                       V_alpha_delta_um_s=_um(p.V_alpha_delta),
                       measured_V_um_s=_um(p.measured_V),
                       note=p.unavailable or "; ".join(p.flags),
                       seconds=f"{time.perf_counter() - t:.1f}")
            print(row, flush=True)
            _append(path, row)


def _um(v):
    return "" if v is None else repr(float(v) * 1e6)


def _g(v):
    return "" if v is None else repr(float(v))


def filament(js, out, sps):
    import jax

    path = os.path.join(out, "hydrodynamics_filament.csv")
    done = _done(path, ("hydrodynamics",))
    for kind in ("rft", "beads", "interacting"):
        if (kind,) in done:
            continue
        hyd = js.Hydrodynamics(kind, FILAMENT_BEADS)
        f = jax.jit(jax.vmap(lambda s: js.leading_order(js.Chain.filament(
            FILAMENT_LINKS, s, 2.0, 10.0).replace(hydrodynamics=hyd)).V))
        t = time.perf_counter()
        v = np.asarray(f(np.asarray(sps)))
        print(f"filament {kind}: {time.perf_counter() - t:.1f} s", flush=True)
        for s_, vi in zip(sps, v):
            _append(path, dict(hydrodynamics=kind,
                               beads=FILAMENT_BEADS if kind != "rft" else "",
                               sp=repr(float(s_)), V=repr(float(vi))))


_STYLE = {"rft": ("k-", "resistive-force theory (paper)"),
          "beads": ("C0--", "bead model, no interaction"),
          "interacting": ("C3-", "bead model, cargo-tail interaction")}


def _plot(out, stem, x, xlabel, ylabel, title):
    """``stem.png`` from ``stem.csv``: V against column ``x`` (log axis), one line per drag
    model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(os.path.join(out, stem + ".csv"))))
    fig, ax = plt.subplots(figsize=(6, 4))
    for kind, (ls, label) in _STYLE.items():
        sel = [r for r in rows if r["hydrodynamics"] == kind]
        if not sel:
            continue
        d = np.array([float(r[x]) for r in sel])
        v = np.array([float(r["V"]) for r in sel])
        i = np.argsort(d)
        ax.plot(d[i], v[i], ls, label=label)
    ax.set_xscale("log")
    ax.axhline(0, color="0.7", lw=0.5)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, stem + ".png"), dpi=120)


def figure(out):
    _plot(out, "hydrodynamics_delta", "delta", r"$\delta = l / r$",
          r"$V / \varepsilon^2$ (case i units)",
          r"case (i), $\omega = 0.5713$, $\alpha = 10.88$, leading order")


def filament_figure(out):
    _plot(out, "hydrodynamics_filament", "sp", "Sp", r"$V / (L \omega \varepsilon^2)$",
          f"{FILAMENT_LINKS}-link filament, Mn = 2, $\\delta$ = 10, leading order "
          f"({FILAMENT_BEADS} spheres per link)")


def run(args):
    import jaxswim as js

    if args.beads < 1:
        raise ValueError(f"--beads must be >= 1; got --beads={args.beads}")
    os.makedirs(args.out, exist_ok=True)
    beads_list = (4, 8) if args.quick else (4, 8, 12, 16, 24, 32)
    deltas = np.geomspace(0.3, 30.0, 7 if args.quick else 25)
    parts = PARTS if args.only is None else tuple(args.only.split(","))
    bad = [p for p in parts if p not in PARTS]
    if bad:
        raise ValueError(f"--only must name parts among {', '.join(PARTS)}; got "
                         f"--only={args.only}")
    if "resolution" in parts:
        resolution(js, args.out, beads_list)
    if "delta" in parts:
        delta_curve(js, args.out, args.beads, deltas)
        figure(args.out)
    if "table1" in parts:
        table1(js, args.out, TABLE1_MODELS[:3] if args.quick else TABLE1_MODELS)
    if "table2" in parts:
        table2(js, args.out, args.beads)
    if "table2full" in parts:
        table2(js, args.out, args.beads, "full")
    if "filament" in parts:
        filament(js, args.out, np.geomspace(0.5, 12.0, 6 if args.quick else 25))
        filament_figure(args.out)
    return 0


#: the script's options beyond --out (``(flag, argparse kwargs)`` pairs)
EXTRA = (("--beads", dict(type=int, default=12, help="spheres per link for the delta curve "
                                                    "(default 12)")),
        ("--quick", dict(action="store_true", help="a smoke test: fewer resolutions and "
                                                   "deltas")),
        ("--only", dict(default=None, help="comma-separated parts to run, among "
                                           + ", ".join(PARTS) + " (default: all)")),)
