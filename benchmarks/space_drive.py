"""Drives in space: the transverse drive that swims fastest under the coil limit, against the
best planar drive and the planar sinusoid of the same peak (issue 30, "Drives in space").

The filament (Sp = 3, Mn = 2, delta = 10; ``--links`` N), and the paper's swimmer (case i at
its Table I optimum, omega = 0.5713, alpha = 10.88, delta = 1.7017: one magnetic link), under
``B = B0 (1, eps w_y, eps w_z)``, ``max |w| <= 1`` (``js.optimize_drive_in_space``). Also solves the planar
restriction with the planar engine's own optimiser (``js.optimize(..., waveform=K,
actuation="coils", model="full")``, collocation) side by side: the same problem by two
engines, timed. Then says what the optimal field path is: the harmonic content of each
component, whether ``|w|`` stays on the bound (a field turning about the bias: a conical
field), and whether ``w_z`` runs at twice the frequency of ``w_y`` (a figure-8).

    python benchmarks/space_drive.py [--links 4] [--harmonics 3] [--epsilon 1] [--quick]

Writes ``benchmarks/results/space_drive.json`` (keys ``filament`` and ``paper``) and
``docs/figures/space_drive.png`` (the filament's).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def harmonic_energy(drive, comp):
    a, b = drive["a"], drive["b"]
    return [float(a[k][comp] ** 2 + b[k][comp] ** 2) for k in range(len(a))]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--links", type=int, default=4)
    ap.add_argument("--harmonics", type=int, default=3)
    ap.add_argument("--epsilon", type=float, default=1.0)
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--quick", action="store_true", help="2 links, 2 harmonics, 2 starts")
    args = ap.parse_args()
    if args.quick:
        args.links, args.harmonics, args.starts = 2, 2, 2
    import numpy as np

    import jaxswim as js

    N, K, eps = args.links, args.harmonics, args.epsilon
    cases = {"filament": (js.Chain.filament(N, 3.0, 2.0, 10.0),
                          dict(objective="V", case=js.Filament(N),
                               fix=dict(sp=3.0, mn=2.0, delta=10.0))),
             "paper": (js.Swimmer.nondimensional("i", 0.5713, 10.88, 1.7017).chain(),
                       dict(objective="V", case="i",
                            fix=dict(omega=0.5713, alpha=10.88, delta=1.7017)))}
    result = dict(host=platform.node(), machine=platform.processor() or platform.machine(),
                  harmonics=K, epsilon=eps, links=N)
    tau = np.linspace(0, 2 * math.pi, 100001)
    for name, (chain, planar_problem) in cases.items():
        t0 = time.perf_counter()
        res = js.optimize_drive_in_space(chain, K, epsilon=eps, n_starts=args.starts,
                                         progress=True)
        t_space = time.perf_counter() - t0
        out = res.to_dict()
        t0 = time.perf_counter()
        planar = js.optimize(model="full", epsilon=eps, waveform=K, actuation="coils",
                             constraint="peak", throw=False, **planar_problem)
        t_planar = time.perf_counter() - t0
        w = np.array([np.asarray(res.drive.shape(t)) for t in tau[::50]])[:, 1:] / eps
        radius = np.linalg.norm(w, axis=1)
        ey, ez = harmonic_energy(out["drive"], 1), harmonic_energy(out["drive"], 2)
        ky, kz = int(np.argmax(ey)) + 1, int(np.argmax(ez)) + 1
        path = dict(energy_y=ey, energy_z=ez, radius_min=float(radius.min()),
                    radius_max=float(radius.max()), dominant_y=ky, dominant_z=kz,
                    figure_8=bool(kz == 2 * ky or ky == 2 * kz))
        result[name] = dict(
            space=out, seconds_space=t_space,
            planar_engine=dict(V=abs(planar.V), P=planar.P, gain=planar.gain,
                               status=planar.status, a=list(map(float, planar.a)),
                               b=list(map(float, planar.b)), seconds=t_planar),
            planar_restriction_vs_planar_engine=(res.planar["value"] - abs(planar.V))
            / abs(planar.V),
            path=path)
        print(f"{name}: space V {res.value:.6e} ({res.status}), planar {res.planar['value']:.6e}"
              f" (planar engine {abs(planar.V):.6e}), sinusoid {res.sinusoid['value']:.6e}; "
              f"gains {res.gain_planar:.4f}, {res.gain_sinusoid:.4f}; path {path}; "
              f"{t_space:.0f} s and {t_planar:.0f} s", flush=True)
        if name == "filament":
            fil = res
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    with open(os.path.join(HERE, "results", "space_drive.json"), "w") as f:
        json.dump(result, f, indent=1)
    res = fil
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 4))
    wp = np.array([np.asarray(res.planar["drive"].shape(t)) for t in tau[::50]])[:, 1:] / eps
    ax[0].plot(w[:, 0], w[:, 1], label=f"space (V = {res.value:.3g})")
    ax[0].plot(wp[:, 0], wp[:, 1], label=f"planar (V = {res.planar['value']:.3g})")
    ax[0].plot(np.cos(tau), np.sin(tau), "k:", lw=0.8, label="bound |w| = 1")
    ax[0].set_aspect("equal")
    ax[0].set_xlabel("w_y = B_y / (eps B0)")
    ax[0].set_ylabel("w_z = B_z / (eps B0)")
    ax[0].legend(fontsize=7, loc="lower left")
    ax[0].set_title("the transverse field's path over a period")
    tt = tau[::50]
    ax[1].plot(tt, w[:, 0], label="space w_y")
    ax[1].plot(tt, w[:, 1], label="space w_z")
    ax[1].plot(tt, wp[:, 0], "--", label="planar w_y")
    ax[1].set_xlabel("tau = omega t")
    ax[1].legend(fontsize=7)
    ax[1].set_title(f"{N}-link filament, K = {K}, eps = {eps:g}")
    fig.tight_layout()
    fig.savefig(os.path.join(ROOT, "docs", "figures", "space_drive.png"), dpi=110)


if __name__ == "__main__":
    main()
