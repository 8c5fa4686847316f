"""Swimming near a wall: V(h) / V(infinity) for the paper's Fig. 2(a) swimmer and the filament.

Writes ``wall.csv`` and ``wall.png`` into ``--out``: the full model's mean speed with the
stroke plane at height ``h`` over a no-slip wall (resistive-force theory,
``docs/theory/wall.md``), relative to the bulk speed, for

- the paper's swimmer of Fig. 2(a) (case i, omega 0.5, alpha 10, delta 2, epsilon 0.4;
  heights in units of the cargo radius r, from 1.05 r);
- the 8-link filament (Sp 3, Mn 2, delta 10, epsilon 1; heights in units of the tail length
  L, from 1.05 r = 0.105 L),
- the paper's swimmer again with the bead models (12 spheres per link, the drag tabulated at
  16 bends; ``docs/theory/wall.md``, "Bead models over the wall"): ``"interacting"`` (the
  cargo and the tail see each other's flow and their images) and ``"beads"`` (each body
  only itself and its image),

and the fitted rate of the approach to the bulk over the largest heights (those where
``1 - V/V_bulk`` exceeds 1e-7, well above the steady state's accuracy).
"""

from __future__ import annotations

import numpy as np

EXTRA = [("--points", dict(type=int, default=40, help="heights per curve (default 40)"))]


def curves(points=40):
    import jax
    import jax.numpy as jnp

    import jaxswim as js

    paper = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4).chain()
    fil = js.Chain.filament(8, 3.0, 2.0, 10.0, epsilon=1.0)
    beads = {k: paper.replace(hydrodynamics=js.Hydrodynamics(k, table=16))
             for k in ("interacting", "beads")}
    out = {}
    for name, ch, lo, hi in (("paper", paper, 1.05, 1e3), ("filament", fil, 0.105, 1e2),
                             ("paper_interacting", beads["interacting"], 1.05, 1e3),
                             ("paper_beads", beads["beads"], 1.05, 1e3)):
        h = np.geomspace(lo, hi, points)
        V = jax.jit(jax.vmap(lambda w, ch=ch: js.steady_state(ch.replace(wall=w)).V))(
            jnp.asarray(h))
        bulk = float(js.steady_state(ch).V)
        ratio = np.asarray(V) / bulk
        # the fit over the largest quarter of the heights whose 1 - V/V_bulk stands well above
        # the steady state's accuracy (about 1e-10 of V)
        tail = np.flatnonzero(np.abs(1 - ratio) > 1e-7)[-(points // 4):]
        rate = float(np.polyfit(np.log(h[tail]), np.log(np.abs(1 - ratio[tail])), 1)[0])
        out[name] = dict(h=h, ratio=ratio, bulk=bulk, rate=rate)
    return out


def run(args):
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = curves(args.points)
    with open(os.path.join(args.out, "wall.csv"), "w") as fh:
        fh.write("swimmer,h,V_over_V_bulk\n")
        for name, d in data.items():
            for h, r in zip(d["h"], d["ratio"]):
                fh.write(f"{name},{h:.8g},{r:.10g}\n")
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    labels = {"paper": "paper's swimmer, Fig. 2(a), RFT (h / r)",
              "filament": "8-link filament, Sp 3, Mn 2, δ 10, RFT (h / L)",
              "paper_interacting": "paper's swimmer, interacting beads (h / r)",
              "paper_beads": "paper's swimmer, beads without interaction (h / r)"}
    for name, d in data.items():
        ax.semilogx(d["h"], d["ratio"], label=f"{labels[name]}; 1 - V/V∞ ~ h^{d['rate']:.2f}")
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlabel("height of the stroke plane over the wall")
    ax.set_ylabel("V(h) / V(∞)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "wall.png"), dpi=130)
    plt.close(fig)
    for name, d in data.items():
        print(f"{name}: V_bulk = {d['bulk']:.6e}, V/V_bulk = {d['ratio'][0]:.4f} at h = "
              f"{d['h'][0]:g}, {d['ratio'][-1]:.6f} at h = {d['h'][-1]:g}; fitted rate "
              f"{d['rate']:.3f}")
    return 0
