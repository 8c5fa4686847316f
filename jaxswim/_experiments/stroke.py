"""The stroke: a swimmer's shape at several phases of one period of its periodic steady state
(full nonlinear model), drawn to scale, as a PNG strip.

For a preset or a user swimmer (SI) with unknown stiffness, the stiffness is the one that
maximises the leading-order speed at its own f and delta (``V_alpha`` of Table II). The
orbit comes from the collocation solver (``jaxswim.periodic_orbit``); the joint's path is
the spectral integral of its velocity from the force rows of eq. (6), so no time stepping is
needed. Lengths are in µm (or in r for a nondimensional design); the magnetised part is red;
the arrow is the field direction psi(t).

    python experiments/stroke.py [--swimmer NAME|file.toml] [--out DIR]
    (= jaxswim reproduce stroke --swimmer NAME --out DIR)

Writes stroke_<name>.png.
"""

from __future__ import annotations

import math
import os

import numpy as np


def orbit(sw, n_frames=8, n=None):
    """Positions over one period of ``sw`` (a nondimensional :class:`jaxswim.Swimmer`):
    dict with ``t`` (phase omega t in [0, 2 pi)), ``x, y, theta, phi`` at ``2n`` nodes."""
    import jax

    import jaxswim as js

    if n is None:
        n = max(js.default_nodes(abs(float(sw.epsilon))), 16)
    n = int(math.ceil(n / (n_frames / 2)) * (n_frames / 2)) if n_frames % 2 == 0 else n
    tau, A, res, _, qd = jax.jit(js.orbit_rates, static_argnums=1)(sw, n)
    if not float(res) <= 1e-8:
        raise RuntimeError(f"periodic orbit did not converge (residual {float(res):.1e})")
    qd = np.asarray(qd)
    # second half period: a -> -a, psi -> -psi; x' is even, y' odd under the reflection
    xd = np.r_[qd[:, 0], qd[:, 0]]
    yd = np.r_[qd[:, 1], -qd[:, 1]]
    ang = np.r_[np.asarray(A), -np.asarray(A)]
    w = float(sw.omega)
    t = np.r_[np.asarray(tau), np.asarray(tau) + math.pi]

    def integrate(v):  # x(tau) with dx/dtau = v / omega, x(0) = 0, periodic part spectral
        m = v.size
        c = np.fft.rfft(v / w)
        k = np.fft.rfftfreq(m, d=1.0 / m)
        drift = c[0].real / m
        c[0] = 0
        ci = np.zeros_like(c)
        ci[1:] = c[1:] / (1j * k[1:])
        per = np.fft.irfft(ci, n=m)
        return drift * t + per - per[0]

    return dict(t=t, x=integrate(xd), y=integrate(yd), theta=ang[:, 0], phi=ang[:, 1],
                V=float(np.mean(xd)), n=n)


def _design(spec):
    """``(name, nondimensional Swimmer, length unit [µm] or None, a / L, magnetised part)``."""
    import jaxswim as js
    from jaxswim import _presets
    from jaxswim._units import UM

    if spec is None or spec == "fig2a":
        sw = js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4)
        return "fig2a", sw, None, 0.05, "i", "Fig. 2(a) design: case (i), omega=0.5, " \
            "alpha=10, delta=2, eps=0.4"
    if os.path.splitext(str(spec))[1].lower() in (".toml", ".json"):
        p = _presets.load_swimmer_file(spec)
    else:
        p = _presets.preset(spec)
    ps = p.swimmer
    if ps.required_missing:
        raise ValueError(f"the stroke of {p.key} needs {', '.join(ps.required_missing)}, "
                         "missing; got None")
    if ps.k is None:
        alpha = js.optimize("V", ps.case, gamma=ps.gamma,
                            fix={"omega": ps.omega, "delta": ps.delta}).alpha
        how = f"alpha = {alpha:.3g} (V-optimal; k = {ps.stiffness(alpha):.2g} N m/rad)"
    else:
        alpha = ps.nondimensional().alpha
        how = f"alpha = {alpha:.3g} (k = {ps.k:.2g} N m/rad)"
    sw = ps.model(alpha)
    L = ps.length_unit / UM
    a = (ps.a / ps.length_unit) if ps.a is not None else 0.03
    title = (f"{p.title}: case ({ps.case}), f = {ps.f:g} Hz, eps = {ps.epsilon:.3g} rad, "
             f"delta = {ps.delta:.3g}, {how}")
    return p.key, sw, L, a, ps.case, title


def draw(spec=None, path=None, n_frames=8):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    name, sw, L, a_rel, case, title = _design(spec)
    o = orbit(sw, n_frames)
    scale = 1.0 if L is None else L
    unit = "r" if L is None else "µm"
    r, l = float(sw.r) * scale, float(sw.l) * scale
    a = a_rel * scale
    m = o["t"].size
    idx = [int(round(i * m / n_frames)) % m for i in range(n_frames)]
    xs, ys = o["x"] * scale, o["y"] * scale
    # a common window: the swimmer's extent over the whole period
    ext_x, ext_y = [], []
    for i in range(m):
        th, ph = o["theta"][i], o["phi"][i]
        ext_x += [xs[i] - r * math.cos(th) - r, xs[i] - r * math.cos(th) + r,
                  xs[i] + l * math.cos(th + ph)]
        ext_y += [ys[i] - r * math.sin(th) - r, ys[i] - r * math.sin(th) + r,
                  ys[i] + l * math.sin(th + ph)]
    pad = 0.08 * (max(ext_x) - min(ext_x))
    xlim = (min(ext_x) - pad, max(ext_x) + pad)
    ylim = (min(ext_y) - pad, max(ext_y) + pad)
    ncol = min(n_frames, 4)
    nrow = int(math.ceil(n_frames / ncol))
    w_in = 3.4 * ncol
    h_in = max(1.6, w_in / ncol * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0])) * nrow + 1.0
    fig, axes = plt.subplots(nrow, ncol, figsize=(w_in, h_in), squeeze=False,
                             constrained_layout=True)
    eps, w = float(sw.epsilon), float(sw.omega)
    for ax, i in zip(axes.ravel(), idx):
        th, ph, x, y = o["theta"][i], o["phi"][i], xs[i], ys[i]
        cx, cy = x - r * math.cos(th), y - r * math.sin(th)
        head_mag = case == "iii"
        ax.add_patch(Circle((cx, cy), r, fc="tab:red" if head_mag else "lightsteelblue",
                            ec="k", lw=1))
        ux, uy = math.cos(th + ph), math.sin(th + ph)
        nx, ny = -uy * a, ux * a
        ax.add_patch(Polygon([(x + nx, y + ny), (x + l * ux + nx, y + l * uy + ny),
                              (x + l * ux - nx, y + l * uy - ny), (x - nx, y - ny)],
                             closed=True, fc="lightgray" if head_mag else "tab:red", ec="k",
                             lw=0.8))
        ax.plot([x], [y], "ko", ms=3)
        ax.plot(xs, ys, color="0.6", lw=0.6)
        psi = eps * math.sin(o["t"][i])
        L_ar = 0.11 * min(xlim[1] - xlim[0], ylim[1] - ylim[0])
        x0, y0 = xlim[0] + 0.06 * (xlim[1] - xlim[0]), ylim[1] - 0.2 * (ylim[1] - ylim[0])
        ax.annotate("", xy=(x0 + L_ar * math.cos(psi), y0 + L_ar * math.sin(psi)),
                    xytext=(x0, y0), arrowprops=dict(arrowstyle="->", color="tab:purple"))
        ax.text(x0, y0 - 0.1 * (ylim[1] - ylim[0]), "B", color="tab:purple", fontsize=8)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal")
        ax.set_title(f"t = {o['t'][i] / (2 * math.pi):.3f} T", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.set_xlabel(f"x [{unit}]", fontsize=8)
    for ax in axes.ravel()[len(idx):]:
        ax.axis("off")
    for row in axes:
        row[0].set_ylabel(f"y [{unit}]", fontsize=8)
    X = o["V"] * scale * 2 * math.pi / w  # displacement per cycle
    fig.suptitle(title + f"\none period T of the steady state (full model): X = {X:.3g} "
                 f"{unit} per cycle (grey: the joint's path)", fontsize=9)
    path = path or f"stroke_{name}.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run(args):
    spec = getattr(args, "swimmer", None)
    name = _design_name(spec)
    path = draw(spec, os.path.join(args.out, f"stroke_{name}.png"))
    print(f"wrote {path}")
    return 0


def _design_name(spec):
    if spec is None:
        return "fig2a"
    base = os.path.basename(str(spec))
    return os.path.splitext(base)[0].lower()


#: the script's options beyond --out (``(flag, argparse kwargs)`` pairs)
EXTRA = (("--swimmer", dict(
        default="dreyfus", help="a preset name (default dreyfus) or a .toml/.json file")),)
