"""Swimmers in space over a wall: the normal drift V_z(h), the tilt and the trapping height.

Writes ``wall_space.csv``, ``wall_space.json`` and ``wall_space.png`` into ``--out``: the
drift-subtracted periodic orbits of :func:`jaxswim.wall_drift_in_space`
(``docs/theory/wall.md``, "The chain in space over the wall") against joint 0's height for

- the paper's swimmer of Fig. 2(a) (case i, omega 0.5, alpha 10, delta 2, epsilon 0.4; its
  planar drive, the stroke parallel to the wall; heights in units of the cargo radius r);
- the 4-link filament (Sp 3, Mn 2, delta 10; heights in units of the tail length L) under
  the planar drive ``B0 (1, sin t, 0)`` and the circular drive ``B0 (1, sin t, -cos t)``;
- the same circular drive with its bias raised by 1e-3 rad (a misaligned coil): the height
  where its drift changes sign, polished, and its stability;

with the mean wall time per height (the first compilation included).
"""

from __future__ import annotations

import numpy as np

EXTRA = [("--quick", dict(action="store_true", help="three heights per curve (a smoke run)"))]


def curves(quick=False):
    import time

    import jaxswim as js

    paper = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4).chain()
    fil = js.Chain.filament(4, 3.0, 2.0, 10.0, epsilon=1.0)
    circ = dict(a=[[0.0, 1.0, 0.0]], b=[[0.0, 0.0, -1.0]])
    n = 3 if quick else 10
    cases = {
        "paper, planar": (paper, None, np.geomspace(20.0, 1.2, n), "r"),
        "filament, planar": (fil, js.SpaceDrive(c=[1.0, 0, 0], a=[[0.0, 1.0, 0.0]]),
                             np.geomspace(2.0, 0.12, n), "L"),
        "filament, circular": (fil, js.SpaceDrive(c=[1.0, 0, 0], **circ),
                               np.geomspace(2.0, 0.12, n), "L"),
        "filament, circular, bias +1e-3 rad": (
            fil, js.SpaceDrive(c=[np.cos(1e-3), 0, np.sin(1e-3)], **circ),
            np.geomspace(2.0, 0.12, n), "L"),
    }
    out = {}
    for name, (ch, field, hs, unit) in cases.items():
        t0 = time.perf_counter()
        r = js.wall_drift_in_space(ch, field, heights=hs)
        out[name] = dict(result=r, unit=unit, seconds=time.perf_counter() - t0)
    return out


def run(args):
    import json
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = curves(getattr(args, "quick", False))
    import csv

    with open(os.path.join(args.out, "wall_space.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["case", "h", "unit", "V_z", "V", "tilt", "largest_multiplier", "status"])
        for name, d in data.items():
            r = d["result"]
            for i, h in enumerate(r.heights):
                w.writerow([name, f"{h:.8g}", d["unit"], f"{r.drift[i]:.10g}",
                            f"{r.V[i]:.10g}", f"{r.tilt[i]:.10g}",
                            f"{r.largest_multiplier[i]:.8g}", r.status_name()[i]])
    summary = {}
    for name, d in data.items():
        r = d["result"].to_dict()
        for z in r["zeros"]:
            z.pop("state")
        r["seconds_per_height"] = r["seconds"] / len(r["heights"])
        summary[name] = dict(unit=d["unit"], **r)
    with open(os.path.join(args.out, "wall_space.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9.5, 3.8))
    for k, (name, d) in enumerate(data.items()):
        r = d["result"]
        color = f"C{k}"
        for ax, y in ((ax1, r.drift / r.V), (ax2, r.tilt)):
            ax.loglog(r.heights, np.abs(y), "-", color=color, lw=1,
                      label=f"{name} (h / {d['unit']})" if ax is ax1 else None)
            down = y < 0  # filled: towards the wall (tail lowered); open: away (raised)
            ax.loglog(r.heights[down], np.abs(y[down]), "o", color=color, ms=4)
            ax.loglog(r.heights[~down], np.abs(y[~down]), "o", mfc="none", color=color, ms=4)
        for z in r.zeros:
            ax1.axvline(z["height"], color=color, ls=":", lw=1)
    ax1.set_ylabel("|V_z| / V (filled: towards the wall)")
    ax2.set_ylabel("|tilt| of the cargo's axis [rad] (filled: tail down)")
    for ax in (ax1, ax2):
        ax.set_xlabel("height of joint 0 over the wall")
    ax1.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "wall_space.png"), dpi=130)
    plt.close(fig)
    for name, s in summary.items():
        zs = "; ".join(f"zero at h = {z['height']:.6g} {s['unit']} "
                       f"({'stable' if z['stable'] else 'unstable'}, dV_z/dh = "
                       f"{z['slope']:.3e})" for z in s["zeros"])
        print(f"{name}: {s['verdict']}; V_z/V = {s['drift'][0] / s['V'][0]:.3e} at h = "
              f"{s['heights'][0]:g} {s['unit']}, {s['drift'][-1] / s['V'][-1]:.3e} at "
              f"{s['heights'][-1]:g}; tilt {s['tilt'][-1]:.3e} rad there; "
              f"{s['seconds_per_height']:.1f} s per height{'; ' + zs if zs else ''}")
    return 0
