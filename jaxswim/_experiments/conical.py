"""Gao's flexible swimmer in space: a magnetic head towing a passive flexible tail under a
conical field (``docs/guides/helix.md``, "A flexible tail under a conical field").

Writes ``conical.csv``, ``conical_shape.csv`` and ``conical.png`` into ``--out``. The
swimmer is Table II's row 4 (Gao et al.; ``docs/theory/helix.md``): head radius
``r = 0.625 um``, tail ``L = delta r = 5.8 um`` (``delta = 9.28``), ``gamma = 3``, head
moment ``h = 9e-14 A m^2``, ``B0 = 1 mT``, water, ``f = 10 Hz``; measured ``V = 11 um/s``.
Two inputs are missing from the table: the tail's bending stiffness and the field's cone
angle. As the paper did for its planar model (``V_alpha``), the stiffness (``Sp`` at
10 Hz) is chosen to maximise the speed at 10 Hz, for each of four cone angles (the last,
``pi/2``, a field rotating in the plane: there a stiff enough tail leaves the plane, and
its direction along the axis is a mirror choice, so speeds are ``|V|``); then

- ``V`` against the frequency at that stiffness (where the tail can no longer keep up,
  no synchronous state is found and the curve ends);
- the shape of the turning tail at 10 Hz.
"""

from __future__ import annotations

import math

import numpy as np

EXTRA = [("--links", dict(type=int, default=16, help="links of the tail (default 16)"))]

#: Table II, row 4 (SI)
GAO = dict(r=0.625e-6, delta=9.28, h=9e-14, B0=1e-3, mu=1e-3, gamma=3.0, f=10.0,
           V_measured=11e-6)
CONES = (0.6, 0.9, 1.2, math.pi / 2)
SP = np.geomspace(1.2, 6.0, 25)
FREQ = np.geomspace(1.0, 400.0, 36)


def scales():
    """The filament units at the unit frequency 2 pi 10 Hz: length L, speed L omega, and the
    head's magnetic number ``h B0 / (zeta_n omega L^3)`` (``mh = that * Sp^4``)."""
    L = GAO["delta"] * GAO["r"]
    omega = 2 * math.pi * GAO["f"]
    zeta = 4 * math.pi * GAO["mu"] / GAO["gamma"]
    return L, L * omega, GAO["h"] * GAO["B0"] / (zeta * omega * L**3)


def solve(links, sp, cone, omega):
    import jax
    import jax.numpy as jnp

    import jaxswim as js

    _, _, M = scales()
    sp, cone, omega = np.broadcast_arrays(sp, cone, omega)
    ch = jax.vmap(lambda s: js.Chain.filament(links, s, 0.0, GAO["delta"], mh=M * s**4,
                                              gamma=GAO["gamma"]))(jnp.asarray(sp.ravel()))
    field = js.RotatingField(1.0, jnp.asarray(omega.ravel()), jnp.asarray(cone.ravel()))
    return js.steady_state_in_space(ch, field)


def optimum(links, sp, cone, V, sp_range=None, free="sp"):
    """The stiffness (and with ``free="sp,cone"`` the cone angle) of the fastest tail at
    10 Hz, its moments and the field held (:func:`jaxswim.optimize_in_space` with
    ``hold_moments``), from the grid's best ``sp`` (speed ``V`` there, in m/s) and within
    ``sp_range``; the grid's point where it does not converge. ``V10`` in m/s."""
    import jaxswim as js

    _, speed, M = scales()
    bounds = {"sp": sp_range} if sp_range is not None else None
    res = js.optimize_in_space(js.Filament(links),
                               js.RotatingField(1.0, 1.0, cone),
                               dict(sp=sp, mn=0.0, mh=M * sp**4, delta=GAO["delta"],
                                    gamma=GAO["gamma"]),
                               free=free, bounds=bounds, hold_moments=True, throw=False)
    if not res.converged:
        return dict(sp=sp, cone=cone, V10=V, optimised=False)
    return dict(sp=res.design["sp"], cone=res.design["cone"], V10=res.V * speed,
                optimised=True)


def curves(links=16):
    _, speed, _ = scales()
    s_grid, c_grid = np.meshgrid(SP, CONES)
    at10 = solve(links, s_grid, c_grid, 1.0)
    V10 = np.where(np.asarray(at10.status) == 0, np.asarray(at10.V), np.nan).reshape(
        s_grid.shape) * speed
    best = {}
    for i, c in enumerate(CONES):
        j = int(np.nanargmax(np.abs(V10[i])))
        best[c] = optimum(links, float(SP[j]), c, float(V10[i, j]),
                          (float(SP[max(j - 1, 0)]), float(SP[min(j + 1, len(SP) - 1)])))
    b = best[CONES[2]]  # cone 1.2: the cone free as well
    free = optimum(links, b["sp"], b["cone"], b["V10"], free="sp,cone")
    sp_b = np.array([best[c]["sp"] for c in CONES])
    f_grid, c2 = np.meshgrid(FREQ, CONES)
    sweep = solve(links, np.broadcast_to(sp_b[:, None], f_grid.shape), c2, f_grid / GAO["f"])
    Vf = np.where(np.asarray(sweep.status) == 0, np.asarray(sweep.V), np.nan).reshape(
        f_grid.shape) * speed
    shapes = solve(links, sp_b, np.asarray(CONES), 1.0)
    return dict(V10=V10, best=best, free=free, Vf=Vf, status=np.asarray(sweep.status).reshape(
        f_grid.shape), joints=np.asarray(shapes.joints), radius=np.asarray(shapes.radius))


def run(args):
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxswim._metrics import RESULTS

    d = curves(args.links)
    L, _, M = scales()
    with open(os.path.join(args.out, "conical.csv"), "w") as fh:
        fh.write("cone,sp,f_Hz,V_um_s,status\n")
        for i, c in enumerate(CONES):
            for j, f in enumerate(FREQ):
                fh.write(f"{c},{d['best'][c]['sp']:.6g},{f:.6g},{d['Vf'][i, j] * 1e6:.8g},"
                         f"{RESULTS.name(int(d['status'][i, j]))}\n")
    with open(os.path.join(args.out, "conical_shape.csv"), "w") as fh:
        fh.write("cone,joint,x_um,y_um,z_um\n")
        for i, c in enumerate(CONES):
            for k, p in enumerate(d["joints"][i]):
                fh.write(f"{c},{k},{p[0] * L * 1e6:.6g},{p[1] * L * 1e6:.6g},"
                         f"{p[2] * L * 1e6:.6g}\n")
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.8))
    for i, c in enumerate(CONES):
        line, = ax[0].plot(SP, np.abs(d["V10"][i]) * 1e6, label=f"cone {c:.3g} rad")
        b = d["best"][c]
        ax[0].plot(b["sp"], abs(b["V10"]) * 1e6, "o", color=line.get_color(), ms=4)
        ax[1].plot(FREQ, np.abs(d["Vf"][i]) * 1e6,
                   label=f"cone {c:.3g}, Sp {d['best'][c]['sp']:.2f} at 10 Hz")
        J = d["joints"][i] * L * 1e6
        ax[2].plot(J[:, 0], J[:, 2], "o-", ms=2, label=f"cone {c:.3g}")
    for a in ax[:2]:
        a.axhline(GAO["V_measured"] * 1e6, color="k", lw=0.6, ls="--")
        a.set_ylabel("speed |V| [µm/s]")
        a.legend(fontsize=7)
    ax[0].set_xlabel("Sp at 10 Hz (tail stiffness)")
    ax[0].set_xscale("log")
    ax[0].set_title("at 10 Hz (dots: optima; dashed: measured)", fontsize=9)
    ax[1].set_xlabel("field frequency f [Hz]")
    ax[1].set_xscale("log")
    ax[1].set_title("against the frequency", fontsize=9)
    ax[2].set_xlabel("x [µm] (turning frame)")
    ax[2].set_ylabel("z [µm] (field axis)")
    ax[2].set_aspect("equal")
    ax[2].set_title("the turning tail at 10 Hz (joint 0 = head)", fontsize=9)
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "conical.png"), dpi=130)
    plt.close(fig)
    print(f"Gao's swimmer ({args.links} links), magnetic number hB0/(zeta omega L^3) = "
          f"{M:.4g} at 10 Hz; measured V = {GAO['V_measured'] * 1e6:g} um/s")
    for i, c in enumerate(CONES):
        b = d["best"][c]
        fmax = FREQ[np.nanargmax(np.abs(d["Vf"][i]))]
        last = FREQ[np.flatnonzero(np.isfinite(d["Vf"][i]))[-1]]
        print(f"  cone {c:.4g}: best Sp {b['sp']:.4g}, |V(10 Hz)| = {abs(b['V10']) * 1e6:.4g} "
              f"um/s; fastest at {fmax:.3g} Hz ({np.nanmax(np.abs(d['Vf'][i])) * 1e6:.4g}"
              f" um/s); synchronous up to {last:.3g} Hz; tail radius "
              f"{d['radius'][i] * L * 1e6:.3g} um")
    f = d["free"]
    print(f"  cone free: best Sp {f['sp']:.4g}, cone {f['cone']:.4g} rad, |V(10 Hz)| = "
          f"{abs(f['V10']) * 1e6:.4g} um/s" + ("" if f["optimised"] else " (not converged)"))
    return 0
