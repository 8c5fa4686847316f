"""The magnetic filament with a cargo (``Chain.filament``): the analogue of Dreyfus et al.,
Nature 437, 862 (2005), Fig. 4, and the stroke of a 16-link filament.

1. ``filament_v_sp.png`` / ``filament_v_sp.csv``: the leading-order mean speed V (the
   coefficient of epsilon^2, in units of L omega) against the sperm number
   Sp = L (zeta_n omega / A)^(1/4) on a log grid of Sp in [0.5, 12], for N = 1, 4, 16 and 64
   links at Mn = 2, delta = L / r = 10 (kappa0 = 2, gamma = 3, no magnetic head):
   ``jax.vmap(jaxswim.leading_order)`` over Sp. The maximum of each curve (grid maximum refined
   by a parabola in log Sp) is marked and printed.
2. ``filament_stroke.png``: the stroke of the 16-link filament at Sp = 3, Mn = 2, delta = 10,
   epsilon = 0.6 over one period of its periodic steady state (full nonlinear model): the
   collocation orbit (``jaxswim.periodic_orbit``, half-period nodes, the other half from
   a(tau + pi) = -a(tau)); joint 0's path is the spectral integral of its velocity, so the
   shapes are in the lab frame, drift included. Left: 8 snapshots superposed; right: the same
   snapshots one below the other, with the field direction psi(t).

    python experiments/filament.py [--out DIR]

Lengths are in L (the tail length), speeds in L omega.
"""

from __future__ import annotations

import csv
import math
import os
import time

import numpy as np

NS = (1, 4, 16, 64)
SP_RANGE, N_SP = (0.5, 12.0), 40
MN, DELTA = 2.0, 10.0
STROKE = dict(links=16, sp=3.0, mn=2.0, delta=10.0, epsilon=0.6)
FRAMES = 8


# --------------------------------------------------------------------------- V against Sp
def v_against_sp(ns=NS, n_sp=N_SP):
    """``(sp (n_sp,), {N: V (n_sp,)}, {N: (Sp, V) at the maximum})``: leading-order V per
    epsilon^2 [L omega]; each maximum refined on two zoomed grids of ``n_sp`` points (same
    shape: no recompilation) and a parabola in log Sp."""
    import jax

    import jaxswim as js

    sp = np.geomspace(*SP_RANGE, n_sp)
    out, peaks = {}, {}
    for N in ns:
        t0 = time.perf_counter()
        f = jax.jit(jax.vmap(lambda s, N=N: js.leading_order(
            js.Chain.filament(N, s, MN, DELTA)).V))
        out[N] = np.asarray(f(sp))
        t1 = time.perf_counter()
        x, y = sp, out[N]
        for _ in range(2):  # zoom onto the bracket of the grid maximum
            i = int(np.clip(np.argmax(y), 1, len(x) - 2))
            x = np.geomspace(x[i - 1], x[i + 1], n_sp)
            y = np.asarray(f(x))
        peaks[N] = peak(x, y)
        print(f"  N = {N:2d}: leading order over {n_sp} values of Sp in {t1 - t0:.1f} s "
              f"(compile included); maximum refined in {time.perf_counter() - t1:.2f} s")
    return sp, out, peaks


def peak(x, y):
    """``(x, y)`` of the maximum of ``y``: grid maximum refined by a parabola in log x."""
    i = int(np.argmax(y))
    if 0 < i < len(x) - 1:
        u = np.log(x[i - 1:i + 2])
        c = np.polyfit(u, y[i - 1:i + 2], 2)
        if c[0] < 0:
            u0 = -c[1] / (2 * c[0])
            return float(np.exp(u0)), float(np.polyval(c, u0))
    return float(x[i]), float(y[i])


def write_csv(path, sp, V):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        fh.write(f"# leading-order V / (L omega) per epsilon^2 of Chain.filament(N, Sp, Mn={MN:g}, "
                 f"delta={DELTA:g}, kappa0=2, gamma=3, mh=0)\n")
        w.writerow(["sp"] + [f"V_N{N}" for N in V])
        for i, s in enumerate(sp):
            w.writerow([f"{s:.10g}"] + [f"{V[N][i]:.10e}" for N in V])


def plot_v_sp(sp, V, peaks, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, len(V)))
    styles = ["-", "-", "--", ":"]  # N = 16 and 64 nearly coincide: dashed over dotted
    widths = [1.6, 1.6, 1.6, 2.6]
    for c, ls, lw, (N, v) in zip(colours, styles, widths, V.items()):
        ax.semilogx(sp, v, ls, color=c, lw=lw, label=f"N = {N}")
        s0, v0 = peaks[N]
        ax.plot([s0], [v0], "o", color=c, ms=5)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel(r"sperm number $Sp = L\,(\zeta_n \omega / A)^{1/4}$")
    ax.set_ylabel(r"leading-order speed $V\,/\,(L\,\omega\,\epsilon^2)$")
    ax.set_title(f"magnetic filament with cargo: Mn = {MN:g}, L/r = {DELTA:g} "
                 "(dots: maxima)", fontsize=10)
    ax.set_xlim(*SP_RANGE)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(title="links", fontsize=9)
    fig.savefig(path, dpi=130)
    plt.close(fig)


# --------------------------------------------------------------------------- the stroke
def stroke_orbit(ch, frames=FRAMES):
    """The periodic orbit of the chain ``ch`` (unit frequency, as the filament preset) over
    one period at ``2 n`` equispaced phases: dict with ``t`` (omega t), ``q`` (2n, N+3)
    lab-frame coordinates (joint 0 integrated: x(0) = 0, y of zero mean), ``V`` and the
    collocation residual and tail."""
    import jax

    import jaxswim as js

    epsilon = float(ch.epsilon)
    n = max(js.default_nodes(epsilon), 16)
    n = int(math.ceil(n / (frames / 2)) * (frames / 2))  # snapshots fall on nodes

    tau, A, res, tail, qd = map(np.asarray, jax.jit(js.orbit_rates, static_argnums=1)(ch, n))
    if not res <= 1e-8:
        raise RuntimeError(f"periodic orbit did not converge (residual {float(res):.1e})")
    t = np.r_[tau, tau + math.pi]
    ang = np.r_[A, -A]  # a(tau + pi) = -a(tau)
    xd = np.r_[qd[:, 0], qd[:, 0]]  # x' even, y' odd under the reflection
    yd = np.r_[qd[:, 1], -qd[:, 1]]

    def integrate(v, start_at_zero):  # omega = 1: dx/dtau = v; drift exact, rest spectral
        m = v.size
        c = np.fft.rfft(v)
        k = np.fft.rfftfreq(m, d=1.0 / m)
        drift = c[0].real / m
        ci = np.zeros_like(c)
        ci[1:] = c[1:] / (1j * k[1:])
        per = np.fft.irfft(ci, n=m)  # zero mean
        return drift * t + (per - per[0] if start_at_zero else per)

    # x(0) = 0; y has zero mean, so that y(t + T/2) = -y(t) like the angles
    q = np.column_stack([integrate(xd, True), integrate(yd, False), ang])
    return dict(chain=ch, t=t, q=q, V=float(np.mean(xd)), residual=float(res),
                tail=float(tail), n=n)


def plot_stroke(o, path, frames=FRAMES):
    import jax.numpy as jnp
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    import jaxswim as js

    ch = o["chain"]
    r = float(ch.r)
    m = o["t"].size
    idx = [i * m // frames for i in range(frames)]
    shapes = []
    for i in idx:
        c, ends = js.bodies(ch, jnp.asarray(o["q"][i]))
        shapes.append((np.asarray(c), np.asarray(ends)))
    colours = plt.cm.plasma(np.linspace(0.0, 0.85, frames))
    eps = float(ch.epsilon)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 6.2), constrained_layout=True,
                                   gridspec_kw=dict(width_ratios=[1.25, 1]))
    # left: superposed tail shapes, y stretched (the stroke is a few per cent of L)
    for (c, ends), col, i in zip(shapes, colours, idx):
        ax1.plot(ends[:, 0], ends[:, 1], "-", color=col, lw=1.8,
                 label=f"t = {o['t'][i] / (2 * math.pi):.3f} T")
    ax1.plot(o["q"][:, 0], o["q"][:, 1], "k.-", ms=3, lw=0.6, label="joint 0 (cargo-tail)")
    ax1.set_xlabel("x / L")
    ax1.set_ylabel("y / L  (stretched: not to scale)")
    ax1.set_title("tail shapes superposed (lab frame, drift included); cargo to the left",
                  fontsize=10)
    ax1.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=3)
    ax1.grid(True, alpha=0.3)
    # right: stacked, with the field direction
    ys = np.concatenate([e[:, 1] for _, e in shapes] + [np.array([c[1] - r, c[1] + r])
                                                       for c, _ in shapes])
    gap = 1.15 * (ys.max() - ys.min()) + 0.05
    for k, ((c, ends), col, i) in enumerate(zip(shapes, colours, idx)):
        dy = -k * gap
        ax2.add_patch(Circle((c[0], c[1] + dy), r, fc="lightsteelblue", ec="k", lw=0.8))
        ax2.plot(ends[:, 0], ends[:, 1] + dy, "-", color="tab:red", lw=2)
        ax2.plot(ends[:, 0], ends[:, 1] + dy, ".", color="k", ms=2.5)
        psi = eps * math.sin(o["t"][i])
        x0 = 1.12
        ax2.annotate("", xy=(x0 + 0.16 * math.cos(psi), dy + 0.16 * math.sin(psi)),
                     xytext=(x0, dy), arrowprops=dict(arrowstyle="->", color="tab:purple"))
        ax2.text(-0.3, dy, f"{o['t'][i] / (2 * math.pi):.3f} T", fontsize=8, va="center",
                 ha="right")
    ax2.text(x0 + 0.02, 0.5 * gap, "B", color="tab:purple", fontsize=9)
    ax2.set_xlim(-0.65, 1.4)
    ax2.set_xticks([0.0, 0.5, 1.0])
    ax2.set_ylim(-(frames - 0.4) * gap, 0.8 * gap)
    ax2.set_aspect("equal")
    ax2.set_yticks([])
    ax2.set_xlabel("x / L")
    ax2.set_title("to scale, one per phase (offset in y);\n"
                  r"arrow: field direction $\psi(t) = \epsilon \sin \omega t$",
                  fontsize=10)
    X = o["V"] * 2 * math.pi
    s = STROKE
    fig.suptitle(f"stroke of the {s['links']}-link filament: Sp = {s['sp']:g}, "
                 f"Mn = {s['mn']:g}, L/r = {s['delta']:g}, epsilon = {s['epsilon']:g} rad\n"
                 f"periodic steady state (full model, collocation n = {o['n']}); "
                 f"V = {o['V']:.3g} L omega, X = {X:.3g} L per cycle", fontsize=10)
    fig.savefig(path, dpi=130)
    plt.close(fig)


# --------------------------------------------------------------------------- main
def run(args):
    t0 = time.perf_counter()
    print("V against Sp (leading order) ...")
    sp, V, peaks = v_against_sp()
    csv_path = os.path.join(args.out, "filament_v_sp.csv")
    write_csv(csv_path, sp, V)
    png = os.path.join(args.out, "filament_v_sp.png")
    plot_v_sp(sp, V, peaks, png)
    print(f"wrote {csv_path}, {png}")
    print("maximum of V / (L omega eps^2) over Sp:")
    prev = None
    for N, (s0, v0) in peaks.items():
        change = "" if prev is None else f"  ({v0 / prev - 1:+.2%} from the previous N)"
        print(f"  N = {N:2d}: V_max = {v0:.6g} at Sp = {s0:.5g}{change}")
        prev = v0
    for N in V:
        if N != max(V):
            dv = np.max(np.abs(V[N] - V[max(V)])) / np.max(np.abs(V[max(V)]))
            print(f"  max |V_N{N} - V_N{max(V)}| over the grid / max V_N{max(V)}: {dv:.2e}")
    print("stroke of the 16-link filament ...")
    s = STROKE
    import jaxswim as js

    o = stroke_orbit(js.Chain.filament(s["links"], s["sp"], s["mn"], s["delta"],
                                       epsilon=s["epsilon"]))
    png = os.path.join(args.out, "filament_stroke.png")
    plot_stroke(o, png)
    print(f"  collocation n = {o['n']}, residual {o['residual']:.1e}, tail {o['tail']:.1e}; "
          f"V = {o['V']:.4g} L omega (V / eps^2 = {o['V'] / s['epsilon'] ** 2:.4g})")
    print(f"wrote {png} (total {time.perf_counter() - t0:.0f} s)")
    return 0


#: the script's options beyond --out (``(flag, argparse kwargs)`` pairs)
EXTRA = ()
