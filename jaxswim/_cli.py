"""Command-line interface: ``jaxswim leading-order | simulate | sweep``.

Readable output by default, ``--json`` for machines. Bad input exits with code 2 and one
line on stderr. The JSON keys are a stable interface.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np
from ._hydro import DEFAULT_BEADS, KINDS as HYDRODYNAMICS, hydro_json


# Fig. 2(a) of the paper: the default design of `jaxswim simulate`.
FIG2A = dict(case="i", omega=0.5, alpha=10.0, delta=2.0, gamma=3.0, epsilon=0.4)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2, no usage dump
        raise _UsageError(f"{self.prog}: error: {message}")


class _UsageError(Exception):
    pass


def _build_parser():
    p = _Parser(prog="jaxswim", description="Cargo-towing magnetic microswimmer simulator "
                "(Gutman & Or 2016): leading order, full steady state, sweeps.")
    p.add_argument("--no-cache", action="store_true",
                   help="do not use the persistent compilation cache (default: "
                   "$JAXSWIM_CACHE_DIR, else ~/.cache/jaxswim/jax)")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def hydro(sp):
        sp.add_argument("--hydrodynamics", default="rft", metavar="rft|interacting|beads",
                        help="drag model: resistive-force theory (rft, default), the bead "
                        "model with cargo-tail interaction (interacting), or the same beads "
                        "without it (beads)")
        sp.add_argument("--beads", type=int, default=None,
                        help="spheres per link of the bead models (default "
                        f"{DEFAULT_BEADS})")
        sp.add_argument("--table", type=int, default=None,
                        help="two-body bead models: tabulate the drag at this many "
                        "Chebyshev nodes in the bend (default: no table, the drag "
                        "evaluated directly)")
        sp.add_argument("--extrapolate", action="store_true",
                        help="bead models: the Richardson extrapolation of the drag from "
                        "--beads and twice as many spheres per link (the limit of many "
                        "spheres, to the next order; tabulated with --table)")

    def wall(sp, unit):
        sp.add_argument("--wall", type=float, default=None, metavar="H",
                        help=f"height of the stroke plane over a no-slip wall, in {unit} "
                        "(default: no wall)")

    def tail_in_space(sp):  # the filament preset's parameters (conical, near-wall)
        sp.add_argument("--links", type=int, required=True, help="number of links N >= 1")
        sp.add_argument("--sp", type=float, required=True,
                        help="sperm number L (zeta_n omega_0/A)^1/4 at the unit frequency")
        sp.add_argument("--mn", type=float, required=True, help="magnetoelastic number m B0 "
                        "L^2/A (the tail's moment per length, along it)")
        sp.add_argument("--delta", type=float, required=True, help="L / r (inf: no cargo)")
        sp.add_argument("--mh", type=float, default=0.0,
                        help="head moment h_head B0 L/A, along the cargo's axis (default 0)")
        sp.add_argument("--kappa0", type=float, default=2.0,
                        help="base spring k_0 = kappa0 A/l (default 2)")
        sp.add_argument("--gamma", type=float, default=3.0, help="slenderness (default 3)")

    def design(sp, need_eps):
        sp.add_argument("--case", default=FIG2A["case"], help="i, ii or iii (default i)")
        sp.add_argument("--omega", type=float, default=FIG2A["omega"],
                        help="frequency in units of 1/t_m (default 0.5)")
        sp.add_argument("--alpha", type=float, default=FIG2A["alpha"],
                        help="stiffness t_m/t_k (default 10)")
        sp.add_argument("--delta", type=float, default=FIG2A["delta"],
                        help="size ratio l/r (default 2)")
        sp.add_argument("--gamma", type=float, default=3.0, help="slenderness (default 3)")
        wall(sp, "the case's length unit")
        if need_eps:
            sp.add_argument("--epsilon", type=float, default=FIG2A["epsilon"],
                            help="field amplitude [rad] (default 0.4)")
        sp.add_argument("--json", action="store_true", help="print JSON")
        hydro(sp)

    lo = sub.add_parser("leading-order", help="epsilon^2 coefficients of V, X, P, eta")
    design(lo, need_eps=False)
    sim = sub.add_parser("simulate", help="full nonlinear periodic steady state")
    design(sim, need_eps=True)
    sim.add_argument("--engine", choices=("collocation", "shooting"), default="collocation",
                     help="collocation (fast, default) or diffrax shooting (reference)")
    sim.add_argument("--max-steps", type=int, default=None,
                     help="--engine shooting: step budget of each diffrax solve (default "
                     "200000; at most 8 solves); a spent budget ends with status "
                     "integrator_failed")
    sim.add_argument("--grad", action="store_true",
                     help="also d(V, X, P, eta)/d(omega, alpha, delta)")
    sim.add_argument("--stability-3d", action="store_true",
                     help="also the Floquet multipliers of the orbit in space (out-of-plane "
                     "tilts and twists; RFT only): JSON keys stable_3d, out_of_plane_radius, "
                     "neutral_modes")
    sim.add_argument("--wall-reaction", action="store_true",
                     help="with --wall and a bead model: also the mean force along the wall's "
                     "normal (positive: away from it) and torques about the in-plane axes that "
                     "hold the stroke in its plane (JSON keys wall_normal_force, wall_torque)")
    sim.add_argument("--throw", action="store_true", help="exit with code 1 and the reason when the result failed (default: report its "
                    "status and reason, exit 0)")
    sim.add_argument("--grad-method", default="implicit",
                     choices=("implicit", "reverse", "forward", "fd"),
                     help="implicit function theorem through the collocation (default), "
                     "reverse or forward mode through diffrax over one period of the orbit, "
                     "or central finite differences")
    fil = sub.add_parser("filament", help="a flexible magnetic tail of N links with a cargo")
    fil.add_argument("--links", type=int, required=True, help="number of links N >= 1")
    fil.add_argument("--sp", type=float, required=True, help="sperm number L (zeta_n omega/A)^1/4")
    fil.add_argument("--mn", type=float, required=True, help="magnetoelastic number m B0 L^2/A")
    fil.add_argument("--delta", type=float, required=True,
                     help="L / r (inf: no cargo)")
    fil.add_argument("--mh", type=float, default=0.0, help="head moment h_head B0 L/A (default 0)")
    fil.add_argument("--kappa0", type=float, default=2.0,
                     help="base spring k_0 = kappa0 A/l (default 2)")
    fil.add_argument("--gamma", type=float, default=3.0, help="slenderness (default 3)")
    fil.add_argument("--epsilon", type=float, default=None, help="field amplitude [rad]")
    fil.add_argument("--model", choices=("leading-order", "full"), default=None,
                     help="leading-order (epsilon^2 coefficients) or full (values at epsilon); "
                     "default full when --epsilon is given, else leading-order")
    fil.add_argument("--grad", action="store_true", help="also d(V, X, P, eta)/d(sp, mn, delta)")
    att = fil.add_mutually_exclusive_group()
    att.add_argument("--attractor", action="store_true",
                     help="--model full: also check a stable orbit against the attractor "
                     "reached from rest (two stable orbits can coexist at large epsilon); an "
                     "unstable orbit is always replaced by the attractor (a transient from "
                     "rest, then the full-period collocation: under a minute for 8 links)")
    att.add_argument("--no-attractor", action="store_true",
                     help="--model full: report the orbit found even where it is unstable "
                     "(status 'unstable'), without the search from rest")
    fil.add_argument("--stability-3d", action="store_true",
                     help="--model full: also the Floquet multipliers of the orbit in space "
                     "(out-of-plane tilts and twists; RFT and a cargo only): JSON keys "
                     "stable_3d, out_of_plane_radius, neutral_modes")
    fil.add_argument("--throw", action="store_true", help="exit with code 1 and the reason when the result failed (default: report its "
                    "status and reason, exit 0)")
    fil.add_argument("--json", action="store_true", help="print JSON")
    hydro(fil)
    wall(fil, "units of the tail length L")
    sw = sub.add_parser("sweep", help="evaluate a grid of designs, write CSV")
    sw.add_argument("--case", default=None, help="i, ii or iii (default i)")
    sw.add_argument("--links", type=int, default=None,
                    help="sweep the N-link filament (parameters --sp --mn --delta [--mh "
                    "--kappa0 --gamma] --epsilon) instead of a paper case")
    sw.add_argument("--conical", action="store_true",
                    help="sweep the --links N filament in space under a rotating or conical "
                    "field instead (parameters --sp --mn --delta [--mh --kappa0 --gamma] "
                    "--cone --omega; no --epsilon): its synchronous state")
    sw.add_argument("--helix", action="store_true",
                    help="sweep rigid helices instead (parameters --radius --pitch --turns "
                    "[--gamma --cargo] --B0 --omega [--cone], --moment MX,MY,MZ; no "
                    "--epsilon): the mean motion, synchronous or stepped out")
    for name in ("radius", "pitch", "turns", "cargo", "B0"):
        sw.add_argument(f"--{name}", default=None, metavar="LO:HI:N[:log]",
                        help=f"the helix's {name} (with --helix)")
    sw.add_argument("--moment", default=None, metavar="MX,MY,MZ",
                    help="the helix's magnetic moment in its body frame (with --helix; "
                    "default 1,0,0)")
    sw.add_argument("--cone", default=None, metavar="C or LO:HI:N[:log]",
                    help="the field's cone angle [rad] (with --conical or --helix)")
    sw.add_argument("--epsilon", default=None, metavar="E or LO:HI:N[:log]",
                    help="the field's amplitude (required, except with --conical or --helix)")
    sw.add_argument("--gamma", default="3", metavar="G or LO:HI:N[:log]")
    for name in ("omega", "alpha", "delta", "sp", "mn"):
        sw.add_argument(f"--{name}", default=None, metavar="LO:HI:N[:log]")
    sw.add_argument("--mh", default="0", metavar="MH or LO:HI:N[:log]")
    sw.add_argument("--kappa0", default="2", metavar="K or LO:HI:N[:log]")
    sw.add_argument("--out", required=True, help="output file, .csv or .parquet")
    sw.add_argument("--chunk", type=int, default=None,
                    help="designs per compiled call (default: from the free memory)")
    sw.add_argument("--resume", action="store_true",
                    help="finish an interrupted sweep: compute only the missing chunks")
    sw.add_argument("--sample", choices=("random", "sobol"), default=None,
                    help="sample the ranges instead of a grid (needs --n)")
    sw.add_argument("--n", type=int, default=None, help="number of sampled designs")
    sw.add_argument("--seed", type=int, default=0, help="seed of the sample")
    sw.add_argument("--coordinator", default=None, metavar="HOST:PORT",
                    help="jax.distributed coordinator (multi-process sweeps)")
    sw.add_argument("--num-processes", type=int, default=1)
    sw.add_argument("--process-id", type=int, default=0)
    sw.add_argument("--throw", action="store_true",
                    help="exit with code 1 (after writing --out) when any design failed")
    hydro(sw)
    wall(sw, "the family's length unit (the case's, or L for --links)")
    sw.add_argument("--stability", action="store_true",
                    help="check each orbit's Floquet multipliers: an unstable orbit gets status "
                    "'unstable' (default: off; 'converged' then means the orbit solves the "
                    "equations)")
    sw.add_argument("--json", action="store_true", help="print a JSON summary")
    op = sub.add_parser("optimize", help="maximise V, X or eta over (omega, alpha, delta), or "
                        "over (sp, mn, delta) of the N-link filament with --links N")
    op.add_argument("--case", default=None, help="i, ii or iii (default i)")
    op.add_argument("--helix", action="store_true",
                    help="optimise a rigid helix instead: --free among radius, pitch, turns, "
                    "cargo (default pitch,turns), the others held at --fix NAME=VALUE or "
                    "their defaults (radius 1, pitch 2 pi, turns 2, cargo 1); maximises the "
                    "speed at the step-out frequency, or at --omega")
    op.add_argument("--conical", action="store_true",
                    help="optimise a flexible tail of --links N (default 16) in space under "
                    "a rotating or conical field instead: --free among sp, mn, mh, delta, "
                    "kappa0, cone (default sp), starting from --sp, --mn, --delta, --mh, "
                    "--kappa0, --cone (defaults 3, 2, 10, 0, 2, pi/2) at --omega (default 1); "
                    "maximises |V| (or eta) of the synchronous state")
    op.add_argument("--hold-moments", action="store_true",
                    help="--conical only: a free sp is the tail's stiffness, its moments and "
                    "the field held (mn and mh follow sp^4)")
    op.add_argument("--twist", type=float, default=None,
                    help="--conical only: twist over bending stiffness (default 2/3)")
    op.add_argument("--moment", default=None, metavar="MX,MY,MZ",
                    help="--helix only: the moment in the body frame (default 1,0,0)")
    op.add_argument("--B0", type=float, default=None, help="--helix only: field (default 1)")
    op.add_argument("--omega", type=float, default=None,
                    help="--helix only: maximise the synchronous speed at this frequency "
                    "(default: the speed at the step-out frequency)")
    op.add_argument("--cone", type=float, default=None,
                    help="--helix only: cone angle [rad] (default pi/2)")
    op.add_argument("--links", type=int, default=None,
                    help="optimise the N-link filament's (sp, mn, delta) instead of a paper case")
    op.add_argument("--mh", type=float, default=None,
                    help="--links only: head moment h_head B0 L/A (default 0)")
    op.add_argument("--kappa0", type=float, default=None,
                    help="--links only: base spring k_0 = kappa0 A/l (default 2)")
    op.add_argument("--free", default=None, metavar="PROFILES",
                    help="--links only: optimise per-link profiles instead, a comma-separated "
                    "list of stiffness, magnetisation, attachment (the magnetic moment and the "
                    "interior compliance are kept; JSON keys profiles, uniform, gain), and "
                    "any of sp, mn, delta to optimise with them (within --bounds); with "
                    "--waveform K, profiles and waveform together")
    op.add_argument("--sp", type=float, default=None,
                    help="--free only: the uniform filament's sperm number (default 3)")
    op.add_argument("--mn", type=float, default=None,
                    help="--free only: its magnetoelastic number (default 2)")
    op.add_argument("--delta", type=float, default=None,
                    help="--free only: its tail-to-cargo ratio L/r (default 10)")
    op.add_argument("--bounds-ratio", default=None, metavar="LO:HI",
                    help="--free only: every profile value within [LO, HI] times its uniform "
                    "value (default 0.1:10)")
    op.add_argument("--waveform", type=int, default=None, metavar="K",
                    help="also optimise the field's waveform: K harmonics (2K Fourier "
                    "coefficients; JSON keys waveform, sinusoid, gain)")
    op.add_argument("--space", action="store_true",
                    help="with --waveform K and --links N: optimise a drive in space instead, "
                    "a bias B0 along x and two transverse coils of K harmonics each under "
                    "|B_perp| <= --epsilon B0 (default 1), for the filament (--sp, --mn, "
                    "--delta: defaults 3, 2, 10); reports the gains over the best planar "
                    "drive and the planar sinusoid (js.optimize_drive_in_space)")
    op.add_argument("--constraint", default=None, metavar="peak|rms",
                    help="--waveform only: bound max|psi| (peak, default) or the RMS of psi by "
                    "the sinusoid's")
    op.add_argument("--actuation", default=None, metavar="direction|coils",
                    help="--waveform only: rotate a field of constant magnitude (direction, "
                    "default) or add a coil field B_y(t) to a fixed B_x (coils)")
    op.add_argument("--parity", default=None, metavar="all|odd",
                    help="--waveform only: all harmonics (default) or odd ones only "
                    "(half-wave symmetric: the half-period fast path)")
    op.add_argument("--objective", choices=("V", "X", "eta"), default="V",
                    help="quantity to maximise (default V; V, X in the swimming direction)")
    op.add_argument("--model", choices=("leading-order", "full"), default="leading-order",
                    help="leading-order (epsilon^2 coefficients, default) or full steady state")
    op.add_argument("--epsilon", type=float, default=None,
                    help="field amplitude [rad]; required with --model full, only then")
    op.add_argument("--gamma", type=float, default=3.0, help="slenderness (default 3)")
    hydro(op)
    wall(op, "the family's length unit (the case's, or L for --links)")
    op.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                    help="hold a parameter fixed, e.g. --fix alpha=10.88 (repeatable)")
    op.add_argument("--bounds", action="append", default=[], metavar="NAME=LO:HI",
                    help="bounds of a parameter, e.g. --bounds delta=0.5:5 (repeatable)")
    op.add_argument("--starts", type=int, default=None,
                    help="number of random starts (default 8; with --free 1, the uniform "
                    "filament)")
    op.add_argument("--seed", type=int, default=0, help="seed of the starts (default 0)")
    op.add_argument("--tolerance", action="store_true",
                    help="also report the exact Hessian of log f at the optimum and each "
                    "parameter's tolerance (the relative change that costs 1%%); JSON keys "
                    "hessian, tolerance, principal")
    op.add_argument("--method", choices=("lbfgs", "newton"), default="lbfgs",
                    help="lbfgs (default) or newton (projected Newton on the exact Hessian)")
    op.add_argument("--throw", action="store_true",
                    help="exit with code 1 and the reason when the optimiser did not converge "
                    "(default: report status and reason, exit 0)")
    op.add_argument("--json", action="store_true", help="print JSON")
    rp = sub.add_parser("reproduce", help="reproduce a result of the paper")
    from ._experiments import NAMES as EXPERIMENTS

    rp.add_argument("what", choices=("table1",) + EXPERIMENTS,
                    help="table1: the optima of Table I; fig2a, fig2b: Fig. 2 of the paper; "
                    "table2, stroke, filament, profiles, waveforms, hydrodynamics: the "
                    "project's experiments (PNG and CSV files; matplotlib needed)")
    rp.add_argument("--out", default="experiments", help="output folder (default experiments)")
    rp.add_argument("--json", action="store_true", help="table1: print the rows as JSON")
    rp.add_argument("--quick", action="store_true",
                    help="profiles, waveforms, hydrodynamics: a short smoke run")
    hx = sub.add_parser("helix", help="a rigid magnetic helix (optionally towing a cargo) "
                        "under a rotating or conical field")
    hx.add_argument("--radius", type=float, required=True, help="helix radius R")
    hx.add_argument("--pitch", type=float, required=True,
                    help="pitch P per turn (> 0 right-handed, < 0 left-handed)")
    hx.add_argument("--turns", type=float, required=True, help="number of turns n (> 0)")
    hx.add_argument("--gamma", type=float, required=True,
                    help="RFT slenderness: c_t = 2 pi mu / gamma, c_n = 2 c_t")
    hx.add_argument("--cargo", type=float, default=0.0,
                    help="cargo sphere radius r (default 0: no cargo)")
    hx.add_argument("--moment", default="1,0,0", metavar="MX,MY,MZ",
                    help="magnetic moment in the helix's body frame (default 1,0,0)")
    hx.add_argument("--B0", type=float, required=True, help="field magnitude")
    hx.add_argument("--omega", type=float, required=True, help="field frequency [rad/time]")
    hx.add_argument("--cone", type=float, default=math.pi / 2,
                    help="cone angle [rad] (default pi/2: rotating in the x-y plane)")
    hx.add_argument("--mu", type=float, default=1.0, help="viscosity (default 1)")
    hx.add_argument("--start", choices=("rest", "aligned"), default="rest",
                    help="the equilibrium's start: the state reached from rest (default) or "
                    "the axis along the field's axis")
    hx.add_argument("--step-out", action="store_true",
                    help="also the step-out frequency of the swimmer's branch")
    hx.add_argument("--grad", action="store_true",
                    help="gradients of V (and of the step-out frequency) in the design "
                    "(synchronous states only)")
    hx.add_argument("--json", action="store_true", help="print JSON")
    cn = sub.add_parser("conical", help="a flexible magnetic tail of N links in space under "
                        "a rotating or conical field (its synchronous relative equilibrium)")
    tail_in_space(cn)
    cn.add_argument("--cone", type=float, required=True,
                    help="cone angle [rad] in [0, pi] (pi/2: the field rotates in the x-y "
                    "plane; 0: a constant field)")
    cn.add_argument("--omega", type=float, default=1.0,
                    help="field frequency in units of the unit frequency of --sp (default 1)")
    cn.add_argument("--twist", type=float, default=None,
                    help="twist over bending stiffness (default 2/3: an isotropic circular "
                    "rod, Poisson's ratio 0.5)")
    cn.add_argument("--grad", action="store_true",
                    help="also dV/d(sp, mn, mh, cone, omega) (exact, implicit function)")
    cn.add_argument("--shape", action="store_true",
                    help="also the joints' positions in the turning frame (JSON key joints)")
    cn.add_argument("--mean", action="store_true",
                    help="also the mean motion from rest, synchronous or stepped out "
                    "(js.mean_in_space: Hann-windowed means over doubling windows; JSON key "
                    "mean)")
    cn.add_argument("--throw", action="store_true", help="exit with code 1 and the reason "
                    "when the result failed (default: report its status and reason, exit 0)")
    cn.add_argument("--json", action="store_true", help="print JSON")
    nw = sub.add_parser("near-wall", help="a flexible magnetic tail of N links in space over "
                        "a no-slip wall: its normal drift, tilt and trapping height")
    tail_in_space(nw)
    nw.add_argument("--epsilon", type=float, default=1.0,
                    help="transverse field over the bias, B_perp / B0 (default 1)")
    nw.add_argument("--heights", required=True, metavar="H1,H2,...",
                    help="joint 0's heights over the wall in units of L, comma-separated, "
                    "visited in this order (far to near follows one branch)")
    nw.add_argument("--drive", default="planar", metavar="planar|circular|circular-reversed",
                    help="planar: B0 (1, eps sin t, 0), the stroke parallel to the wall "
                    "(default); circular: B0 (1, eps sin t, eps cos t), a conical field "
                    "about the bias; circular-reversed: B0 (1, eps sin t, -eps cos t)")
    nw.add_argument("--tilt", type=float, default=0.0,
                    help="the bias's elevation over the wall's plane [rad] (a misaligned "
                    "coil; default 0)")
    nw.add_argument("--json", action="store_true", help="print JSON")
    ft = sub.add_parser("fit", help="fit a model's unknown parameters to measured speeds "
                        "(SI units), with standard errors and profile-likelihood intervals")
    ft.add_argument("data", metavar="DATA.csv",
                    help="CSV with columns f [Hz] or omega [rad/s], V [m/s], and optionally "
                    "V_err [m/s], B0 [T], epsilon [rad]")
    ft.add_argument("--model", required=True, metavar="paper-i|paper-ii|paper-iii|filament",
                    help="the paper's swimmer (magnetisation case i, ii, iii) or the filament")
    ft.add_argument("--links", type=int, default=8, help="filament links N (default 8)")
    ft.add_argument("--free", required=True, metavar="NAMES",
                    help="comma-separated parameters to fit, e.g. bending_stiffness,"
                    "magnetisation (docs/guides/fitting.md lists the names and units)")
    ft.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE[,...]",
                    help="fixed parameters in SI (repeatable or comma-separated), e.g. "
                    "length=5e-5,cargo_radius=5e-6,B0=5e-3,epsilon=0.5")
    ft.add_argument("--guess", action="append", default=[], metavar="NAME=VALUE[,...]",
                    help="starting values of free parameters (default: a typical design at "
                    "the median frequency)")
    ft.add_argument("--order", choices=("full", "leading"), default="full",
                    help="the full periodic steady state (default) or the epsilon^2 leading "
                    "order")
    ft.add_argument("--starts", type=int, default=4, help="number of starts (default 4)")
    ft.add_argument("--seed", type=int, default=0, help="seed of the starts (default 0)")
    ft.add_argument("--no-intervals", action="store_true",
                    help="skip the profile-likelihood intervals")
    ft.add_argument("--plot", metavar="FIG.png",
                    help="draw the data, the fit and its 95%% band (needs matplotlib)")
    ft.add_argument("--throw", action="store_true",
                    help="exit 1 when the fit fails (default: a warning)")
    ft.add_argument("--json", action="store_true", help="print JSON")
    hydro(ft)
    swp = sub.add_parser("swimmer", help="Table II predictions of a real swimmer (SI units)")
    swp.add_argument("name", nargs="?", help="preset name (see --list)")
    swp.add_argument("--list", action="store_true", help="list the presets")
    swp.add_argument("--file", help="a TOML or JSON file of SI values (see docs/guides/real-swimmers.md)")
    swp.add_argument("--model", choices=("leading-order", "full"), default="leading-order",
                     help="leading-order (eps^2, as the paper; default) or the full nonlinear "
                     "steady state at the swimmer's own epsilon")
    swp.add_argument("--json", action="store_true", help="print JSON (µm/s, µm)")
    return p


def _fmt(x):
    return f"{x: .6e}"


def _leading(args):
    import jaxswim as js
    from ._metrics import RESULTS

    sw = js.Swimmer.nondimensional(args.case, args.omega, args.alpha, args.delta, args.gamma)
    sw = _with_wall(sw.replace(hydrodynamics=_hydrodynamics(args)), args)
    lo = js.leading_order(sw)
    out = {"case": js._model.canonical_case(args.case), "omega": args.omega,
           "alpha": args.alpha, "delta": args.delta, "gamma": args.gamma,
           **_wall_json(args), "hydrodynamics": hydro_json(sw.hydrodynamics), "V": float(lo.V),
           "X": float(lo.X), "P": float(lo.P), "eta": float(lo.eta),
           "V_error": float(lo.V_error)}
    _check_finite(out)
    out.update(status=RESULTS.name(lo.status), reason=RESULTS.message(lo.status))
    if args.json:
        print(json.dumps(out))
    else:
        print(f"leading order, case ({out['case']}): omega={args.omega:g} alpha={args.alpha:g}"
              f" delta={args.delta:g} gamma={args.gamma:g}, status {out['status']}")
        print("coefficients of epsilon^2, normalised units of the case (Table I):")
        for k in ("V", "X", "P", "eta"):
            print(f"  {k:<4}{_fmt(out[k])}")
        if out["reason"]:
            print(f"  {out['reason']}")
    return 0


def _with_wall(sw, args):
    """The swimmer over the wall of ``--wall`` (a :class:`Chain`), or ``sw`` without one."""
    if getattr(args, "wall", None) is None:
        return sw
    if not math.isfinite(args.wall) or args.wall <= 0:
        raise ValueError(f"--wall must be a positive finite height; got --wall={args.wall}")
    try:
        return sw.chain().replace(wall=args.wall)
    except ValueError as e:
        raise ValueError(f"--wall: {e}") from None


def _wall_json(args):
    """``{"wall": H}`` where ``--wall`` is given (the key is absent without a wall)."""
    return {} if getattr(args, "wall", None) is None else {"wall": args.wall}


def _simulate(args):
    import jaxswim as js
    from jaxswim import _simulate as _sim

    case = js._model.canonical_case(args.case)
    sw = _with_wall(js.Swimmer.nondimensional(case, args.omega, args.alpha, args.delta,
                                              args.gamma, args.epsilon).replace(
        hydrodynamics=_hydrodynamics(args)), args)
    if args.wall_reaction:  # checked before anything is computed
        if args.wall is None:
            raise ValueError("--wall-reaction needs --wall H (the stroke over a wall)")
        if sw.hydrodynamics.kind == "rft":
            raise ValueError("--wall-reaction needs --hydrodynamics interacting or beads (in "
                             "resistive-force theory the out-of-plane force is zero by "
                             "construction)")
    if args.max_steps is not None:
        if args.engine != "shooting":
            raise ValueError(f"--max-steps applies only to --engine shooting; got "
                             f"--max-steps={args.max_steps}")
        if args.max_steps < 1:
            raise ValueError(f"--max-steps must be >= 1; got --max-steps={args.max_steps}")
    budget = {} if args.max_steps is None else {"max_steps": args.max_steps}
    first = (js.steady_state(sw, throw=False, stability=True) if args.engine == "collocation"
             else js.shooting_steady_state(sw, throw=False, **budget))
    ss, why = _sim.resolve_attractor(sw, first, verify=None if args.engine == "collocation"
                                     else False, engine=args.engine, **budget)
    earlier = _report_attractor(first, why)
    out = {"case": case, "omega": args.omega, "alpha": args.alpha, "delta": args.delta,
           "gamma": args.gamma, "epsilon": args.epsilon, **_wall_json(args),
           "hydrodynamics": hydro_json(sw.hydrodynamics), "V": float(ss.V), "X": float(ss.X),
           "P": float(ss.P), "eta": float(ss.eta),
           "V_error": None if ss.V_error is None else float(ss.V_error),
           "status": ss.status_name(), "reason": ss.reason(), "engine": ss.method,
           # multipliers that are not finite (expm overflow in the stiffest corner) say nothing
           "stable": None if ss.stable is None or _radius(ss) is None else bool(ss.stable),
           "floquet_radius": _radius(ss)}
    if why is not None:
        out["unstable_orbit" if why == "unstable" else "other_stable_orbit"] = earlier
    _report_status(out, args.throw, f"residual {float(ss.residual):.1e}")
    if args.stability_3d:
        out.update(_stability_3d(sw, why))
    if args.wall_reaction:
        re = js.wall_reaction(sw)
        out.update(wall_normal_force=float(re.mean_normal_force),
                   wall_torque=[float(v) for v in re.mean_torque],
                   wall_reaction_status=re.status_name())
    if args.grad and why is not None:
        # the gradients differentiate the collocation orbit, which is not the one reported
        out["grad"] = None
        out["grad_reason"] = (f"refused: the gradients would be those of the "
                              f"{'unstable' if why == 'unstable' else 'other'} orbit found "
                              f"first (V = {earlier['V']:.6g}), not of the attractor reported")
        print(f"jaxswim: warning: --grad {out['grad_reason']}", file=sys.stderr)
    elif args.grad:
        grad = js.metric_gradients(case, args.omega, args.alpha, args.delta, args.gamma,
                                   args.epsilon, method=args.grad_method)
        out["grad"] = {k: {p: float(v) for p, v in g.items()} for k, g in grad.items()}
        bad = [f"d{k}/d{p}" for k, g in out["grad"].items() for p, v in g.items()
               if not math.isfinite(v)]
        if bad:
            raise RuntimeError(f"non-finite gradient {', '.join(bad)} (method "
                               f"{args.grad_method})")
    if args.json:
        print(_dumps(out))
        return 0
    lo = js.leading_order(sw)  # only the readable table shows it
    e2 = args.epsilon**2
    print(f"steady state, case ({case}): omega={args.omega:g} alpha={args.alpha:g} "
          f"delta={args.delta:g} gamma={args.gamma:g} epsilon={args.epsilon:g}")
    print(f"engine {ss.method}, drag {sw.hydrodynamics!r}, status {out['status']} "
          f"(residual {float(ss.residual):.1e})")
    if out["stable"] is not None:
        print(f"orbit {'stable' if out['stable'] else 'UNSTABLE'} (largest Floquet multiplier "
              f"|mu| = {out['floquet_radius']:.4g})")
    elif ss.floquet is not None:
        print("orbit stability unknown (the Floquet multipliers are not finite)")
    print(f"  {'':<4}{'full model':>14}{'leading order':>15}{'ratio':>12}")
    for k, lv in (("V", lo.V), ("X", lo.X), ("P", lo.P), ("eta", lo.eta)):
        lv = float(lv) * e2
        ratio = out[k] / lv if lv != 0 else math.nan
        print(f"  {k:<4}{_fmt(out[k]):>14}{_fmt(lv):>15} {ratio:>11.6g}")
    print("  (normalised units of the case; leading order = epsilon^2 x coefficient)")
    if out["V_error"] is not None:
        print(f"  (error estimate of V: {out['V_error']:.2e}"
              + ("; larger than 1e-3 |V|: V is round-off" if out["status"] == "imprecise"
                 else "") + ")")
    if args.stability_3d and out["stable_3d"] is None:
        print(f"  stability in space {out['stable_3d_reason']}")
    elif args.stability_3d:
        print(f"  in space: {'stable' if out['stable_3d'] else 'UNSTABLE'} out of the plane "
              f"(largest out-of-plane |mu| = {out['out_of_plane_radius']:.4g}; "
              f"{out['neutral_modes']} neutral mode(s), |mu| = 1)")
    if args.grad and out["grad"] is None:
        print(f"  gradients {out['grad_reason']}")
    elif args.grad:
        print(f"  gradients d/d(omega, alpha, delta), method {args.grad_method}:")
        for k, g in out["grad"].items():
            print(f"    {k:<4}" + "".join(f"{_fmt(v):>15}" for v in g.values()))
    return 0


def _hydrodynamics(args):
    """The drag model of ``--hydrodynamics`` and ``--beads`` (RFT where the command has
    neither flag)."""
    from ._hydro import Hydrodynamics, as_hydrodynamics

    kind = getattr(args, "hydrodynamics", "rft")
    beads = getattr(args, "beads", None)
    if kind not in HYDRODYNAMICS:
        raise ValueError("--hydrodynamics must be one of " + ", ".join(HYDRODYNAMICS)
                         + f"; got --hydrodynamics={kind}")
    if beads is not None and kind == "rft":
        raise ValueError(f"--beads applies only to --hydrodynamics interacting or beads; got "
                         f"--beads={beads}")
    if beads is not None and beads < 1:
        raise ValueError(f"--beads must be >= 1; got --beads={beads}")
    table = getattr(args, "table", None)
    if table is not None and (kind == "rft" or not 1 <= table <= 256):
        raise ValueError("--table applies only to --hydrodynamics interacting or beads, "
                         f"with 1 to 256 nodes; got --table={table}")
    ext = bool(getattr(args, "extrapolate", False))
    if ext and kind == "rft":
        raise ValueError("--extrapolate applies only to --hydrodynamics interacting or "
                         "beads; got --extrapolate with --hydrodynamics rft")
    return as_hydrodynamics(Hydrodynamics(kind, DEFAULT_BEADS if beads is None else beads,
                                          table or 0, ext))


def _family(args):
    """The model family of ``--case`` (a paper case, default i) or ``--links N`` (the
    filament), with the drag model of ``--hydrodynamics``; both at once is refused."""
    from ._design import Filament, PaperCase

    hyd = _hydrodynamics(args)
    if args.links is None:
        return _wall_family(PaperCase, "i" if args.case is None else args.case, hyd, args)
    if args.case is not None:
        raise ValueError(f"--case applies to the paper's swimmer, not to --links; got "
                         f"--case={args.case}")
    return _wall_family(Filament, args.links, hyd, args)


def _planar_wall_only(args):
    """``--wall`` with ``--helix`` or ``--conical`` is refused: swimmers in space have no
    wall yet."""
    if args.wall is not None and (args.helix or args.conical):
        flag = "--helix" if args.helix else "--conical"
        raise ValueError(f"--wall applies to planar swimmers only (the helix and the chain in "
                         f"space have no wall yet); got --wall={args.wall} with {flag}")


def _wall_family(cls, which, hyd, args):
    """The family ``cls(which, hyd)`` over the wall of ``--wall`` (a bad height, or a wall
    with a bead model, is one ``ValueError`` naming the flag)."""
    h = getattr(args, "wall", None)
    if h is not None and (not math.isfinite(h) or h <= 0):
        raise ValueError(f"--wall must be a positive finite height; got --wall={h}")
    try:
        return cls(which, hyd, h)
    except ValueError as e:
        if h is None:
            raise
        raise ValueError(f"--wall: {e}") from None


def _sweep_family(args):
    """The family of a sweep; parameters of the other family are refused."""
    helix_flags = [n for n in ("radius", "pitch", "turns", "cargo", "B0", "moment")
                   if getattr(args, n) is not None]
    _planar_wall_only(args)
    if args.helix:
        return _helix_sweep_family(args)
    if helix_flags:
        raise ValueError(f"--{helix_flags[0]} applies only to --helix; got "
                         f"--{helix_flags[0]}={getattr(args, helix_flags[0])}")
    if args.conical:
        return _conical_sweep_family(args)
    if args.cone is not None:
        raise ValueError(f"--cone applies only to --conical or --helix; got --cone={args.cone}")
    if args.epsilon is None:
        raise ValueError("sweep needs --epsilon (a number or LO:HI:N[:log]); got none")
    fam = _family(args)
    if args.links is not None:
        wrong = [n for n in ("omega", "alpha") if getattr(args, n) is not None]
    else:
        wrong = [n for n in ("sp", "mn") if getattr(args, n) is not None]
        wrong += [n for n, d in (("mh", "0"), ("kappa0", "2")) if getattr(args, n) != d]
    if wrong:
        raise ValueError(f"--{wrong[0]} is not a parameter of {fam.describe()}; got "
                         f"--{wrong[0]}={getattr(args, wrong[0])}")
    missing = [n for n in fam.design if getattr(args, n) is None]
    if missing:
        raise ValueError(f"{fam.describe()} needs --{missing[0]} (a number or LO:HI:N[:log]); "
                         "got none")
    return fam


def _helix_sweep_family(args):
    """The :class:`HelixFamily` of ``sweep --helix``; the family's defaults fill
    ``--cargo`` and ``--cone``."""
    from ._design import HelixFamily

    for flag, bad in (("--conical", args.conical), ("--links", args.links is not None),
                      ("--case", args.case is not None), ("--epsilon", args.epsilon is not None),
                      ("--alpha", args.alpha is not None), ("--stability", args.stability),
                      *((f"--{n}", getattr(args, n) is not None)
                        for n in ("sp", "mn", "delta")),
                      ("--mh", args.mh != "0"), ("--kappa0", args.kappa0 != "2")):
        if bad:
            raise ValueError(f"{flag} does not apply to --helix (a rigid helix: --radius "
                             "--pitch --turns --gamma --cargo --B0 --omega --cone)")
    if _hydrodynamics(args).kind != "rft":
        raise ValueError("--helix has RFT drag only; got --hydrodynamics="
                         f"{args.hydrodynamics}")
    moment = (1.0, 0.0, 0.0)
    if args.moment is not None:
        try:
            moment = tuple(float(v) for v in args.moment.split(","))
        except ValueError:
            moment = ()
        if len(moment) != 3:
            raise ValueError(f"--moment must be MX,MY,MZ; got --moment={args.moment}")
    fam = HelixFamily(moment)
    for n in fam.params:
        if getattr(args, n) is None and n in fam.defaults:
            setattr(args, n, repr(fam.defaults[n]))
    missing = [n for n in fam.params if getattr(args, n) is None]
    if missing:
        raise ValueError(f"{fam.describe()} needs --{missing[0]} (a number or LO:HI:N[:log]); "
                         "got none")
    return fam


def _conical_sweep_family(args):
    """The :class:`ConicalFilament` of ``sweep --conical``."""
    from ._design import ConicalFilament

    if args.links is None:
        raise ValueError("--conical needs --links N (the filament in space); got none")
    for flag, bad in (("--case", args.case is not None), ("--epsilon", args.epsilon is not None),
                      ("--alpha", args.alpha is not None), ("--stability",
                                                            args.stability)):
        if bad:
            why = (" (its synchronous state is always checked for stability)"
                   if flag == "--stability" else "")
            raise ValueError(f"{flag} does not apply to --conical{why}")
    if _hydrodynamics(args).kind != "rft":
        raise ValueError("--conical has RFT drag only; got --hydrodynamics="
                         f"{args.hydrodynamics}")
    fam = ConicalFilament(args.links)
    missing = [n for n in fam.params if n not in fam.defaults and getattr(args, n) is None]
    if missing:
        raise ValueError(f"{fam.describe()} needs --{missing[0]} (a number or "
                         "LO:HI:N[:log]); got none")
    return fam


def _sweep(args):
    from jaxswim import _sweep as sweep

    fam = _sweep_family(args)
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0; got --seed={args.seed}")
    if args.n is not None and args.sample is None:
        raise ValueError(f"--n applies only with --sample random|sobol; got --n={args.n}")
    if args.num_processes < 1:
        raise ValueError(f"--num-processes must be >= 1; got --num-processes={args.num_processes}")
    if not 0 <= args.process_id < args.num_processes:
        raise ValueError(f"--process-id must lie in [0, --num-processes); got --process-id="
                         f"{args.process_id} with --num-processes={args.num_processes}")
    sweep.check_out(args.out, args.resume)
    ranges = {n: sweep.parse_range(n, getattr(args, n), need_n=args.sample is None,
                                   sample=args.sample is not None)
              for n in fam.params}
    for n, (lo, hi, _, _) in ranges.items():
        if not (math.isfinite(lo) and math.isfinite(hi)) and n not in fam.design:
            raise ValueError(f"--{n} must be finite; got --{n}={getattr(args, n)}")
    designs = sweep.design_list(ranges, sample=args.sample, n=args.n, seed=args.seed)
    pidx, pcount = 0, 1
    if args.num_processes > 1 or args.coordinator:
        import jax

        if not args.coordinator:
            raise ValueError("--num-processes > 1 needs --coordinator HOST:PORT")
        jax.distributed.initialize(coordinator_address=args.coordinator,
                                   num_processes=args.num_processes,
                                   process_id=args.process_id)
        pidx, pcount = jax.process_index(), jax.process_count()
    from ._metrics import STATUS_NAMES

    summary = sweep.run_sweep(fam, designs, args.out, chunk=args.chunk, resume=args.resume,
                              progress=sys.stderr.isatty() and not args.json,
                              process_index=pidx, process_count=pcount,
                              stability=args.stability)
    if pcount > 1:
        import jax

        jax.distributed.shutdown()
    if pidx != 0:
        return 0
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{summary['designs']} designs ({summary['computed']} computed, "
              f"{summary['reused']} reused) in {summary['seconds']:.2f} s: "
              + ", ".join(f"{summary[k]} {k}" for k in STATUS_NAMES.values()
                          if k in ("converged", "invalid") or summary.get(k))
              + f"; wrote {args.out}")
        for reason, count in summary["reasons"].items():
            print(f"  {count} x {reason}")
    if args.throw and summary["failed"]:
        first = next(iter(summary["reasons"]), "see the status column")
        raise RuntimeError(f"{summary['failed']} of {summary['designs']} designs failed "
                           f"(written to {args.out}); e.g. {first}")
    return 0


def _filament(args):
    import jax
    import jax.numpy as jnp

    from ._batch import design_metrics
    from ._collocation import Collocation, default_nodes
    from ._design import Filament, drag_json
    from ._metrics import RESULTS

    fam = _wall_family(Filament, args.links, _hydrodynamics(args), args)
    model = args.model or ("full" if args.epsilon is not None else "leading-order")
    if model == "full" and args.epsilon is None:
        raise ValueError("--model full needs --epsilon (the field amplitude); got none")
    if model == "leading-order" and args.epsilon is not None:
        raise ValueError("--epsilon applies only to --model full (the leading order is "
                         f"epsilon-free); got --epsilon={args.epsilon!r}")
    for flag in ("attractor", "no_attractor", "stability_3d"):
        if getattr(args, flag) and model != "full":
            name = "--" + flag.replace("_", "-")
            raise ValueError(f"{name} applies only to --model full (the leading order has no "
                             f"orbit to check); got {name} without --epsilon")
    eps = 0.0 if args.epsilon is None else args.epsilon
    p = fam.check(dict(sp=args.sp, mn=args.mn, delta=args.delta, mh=args.mh,
                       kappa0=args.kappa0, gamma=args.gamma, epsilon=eps))
    if model == "full":
        config = Collocation(n=default_nodes(abs(eps)))

        def metrics(q):
            V, X, P, eta, status = design_metrics(fam, q, config)
            return jnp.stack([V, X, P, eta]), status
    else:
        from ._leading_order import leading_order

        def metrics(q):
            lo = leading_order(fam.chain(q))
            return jnp.stack([lo.V, lo.X, lo.P, lo.eta]), lo.status

        from ._programs import Stored

        # the chain's construction and the expansion as one stored program (jaxswim._programs)
        metrics = Stored(metrics, "filament-leading-order", repr(fam))

    q = {k: jnp.asarray(v) for k, v in p.items()}
    out = {"links": fam.links, **{k: p[k] for k in fam.params}, "model": model}
    out["epsilon"] = args.epsilon
    out.update(drag_json(fam))
    if math.isinf(out["delta"]):
        out["delta"] = "inf"
    why = None
    if model == "full":
        # as simulate: the orbit's stability, and the attractor from rest where it is not
        # the orbit found (docs/theory/stability.md)
        import jaxswim as js
        from . import _simulate as _sim

        ch = fam.chain(p)
        first = js.steady_state(ch, config, throw=False, stability=True)
        ss, why = first, None
        if not args.no_attractor:
            ss, why = _sim.resolve_attractor(ch, first, verify=args.attractor, config=None)
        vals = [ss.V, ss.X, ss.P, ss.eta]
        status = int(ss.status)
        out.update(stable=None if ss.stable is None or _radius(ss) is None
                   else bool(ss.stable), floquet_radius=_radius(ss), engine=ss.method)
        if args.stability_3d:
            if math.isinf(p["delta"]):
                raise ValueError("--stability-3d needs a cargo (the spatial monodromy of a "
                                 "tail without one is not built); got --delta=inf")
            out.update(_stability_3d(ch, why))
        other = _report_attractor(first, why)
        if other is not None:
            out["unstable_orbit" if why == "unstable" else "other_stable_orbit"] = other
        elif out["stable"] is False:  # (stable is None where the multiplier is not finite)
            print(f"jaxswim: warning: the periodic orbit found is unstable (Floquet |mu| = "
                  f"{_radius(first):.4g}): it is not the one a swimmer settles on; without "
                  "--no-attractor it is replaced by the attractor reached from rest",
                  file=sys.stderr)
    else:
        vals, status = metrics(q)
    out.update({k: float(v) for k, v in zip(("V", "X", "P", "eta"), vals)})
    out["status"] = RESULTS.name(status)
    out["reason"] = RESULTS.message(status)
    _report_status(out, args.throw)
    if args.grad and why is not None:
        out["grad"] = None
        out["grad_reason"] = ("refused: the gradients would be those of the orbit found "
                              f"first (V = {other['V']:.6g}), not of the attractor reported")
        print(f"jaxswim: warning: --grad {out['grad_reason']}", file=sys.stderr)
    elif args.grad:
        names = fam.design

        def sub(x):
            return metrics({**q, **dict(zip(names, x))})[0]

        jac = np.asarray(jax.jit(jax.jacfwd(sub))(jnp.stack([q[k] for k in names])))
        out["grad"] = {m: {k: float(jac[i, j]) for j, k in enumerate(names)}
                       for i, m in enumerate(("V", "X", "P", "eta"))}
        bad = [f"d{m}/d{k}" for m, g in out["grad"].items() for k, v in g.items()
               if not math.isfinite(v)]
        if bad:
            raise RuntimeError(f"non-finite gradient {', '.join(bad)}")
    if args.json:
        print(_dumps(out))
        return 0
    what = (f"values at epsilon={eps:g}" if model == "full" else "coefficients of epsilon^2")
    print(f"{fam.links}-link filament: Sp={p['sp']:g} Mn={p['mn']:g} delta={p['delta']:g} "
          f"Mh={p['mh']:g} kappa0={p['kappa0']:g} gamma={p['gamma']:g}")
    print(f"{model} model, {what}, drag {fam.hydrodynamics!r}, status {out['status']}")
    print("  (units: V in L omega, X in L, P in zeta_n L^3 omega^2)")
    for k in ("V", "X", "P", "eta"):
        print(f"  {k:<4}{_fmt(out[k])}")
    if out.get("stable") is not None:
        print(f"  orbit {'stable' if out['stable'] else 'UNSTABLE'} (largest Floquet "
              f"multiplier |mu| = {out['floquet_radius']:.4g}; engine {out['engine']})")
    if "stable_3d" in out and out["stable_3d"] is None:
        print(f"  stability in space {out['stable_3d_reason']}")
    elif "stable_3d" in out:
        print(f"  in space: {'stable' if out['stable_3d'] else 'UNSTABLE'} out of the plane "
              f"(largest out-of-plane |mu| = {out['out_of_plane_radius']:.4g}; "
              f"{out['neutral_modes']} neutral mode(s), |mu| = 1)")
    if out.get("grad"):
        print("  gradients d/d(sp, mn, delta):")
        for k, g in out["grad"].items():
            print(f"    {k:<4}" + "".join(f"{_fmt(v):>15}" for v in g.values()))
    return 0


def _parse_assignments(flag, items, split_range, names=("omega", "alpha", "delta")):
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            form = "NAME=LO:HI" if split_range else "NAME=VALUE"
            raise ValueError(f"--{flag} must be {form}; got --{flag} {item!r}")
        if name not in names:
            raise ValueError(f"--{flag} names must be {', '.join(names[:-1])} or {names[-1]};"
                             f" got --{flag} {item!r}")
        if name in out:
            raise ValueError(f"--{flag} {name} given twice; got --{flag} {item!r}")
        try:
            if split_range:
                lo, hi = text.split(":")
                out[name] = (float(lo), float(hi))
            else:
                out[name] = float(text)
        except ValueError:
            form = "LO:HI with numbers" if split_range else "a number"
            raise ValueError(f"--{flag} {name} must be {form}; got --{flag} {item!r}") from None
    return out


def _checked_output(args, res, why):
    """``res.to_dict()`` of a profile, waveform or drive-in-space optimisation, after the
    ``--throw`` and finite-value checks (of the keys it has)."""
    out = res.to_dict()
    if args.throw and not res.converged:
        raise RuntimeError(f"optimize did not converge: {why}")
    for k in ("value", "V", "X", "P", "eta", "gain", "gain_planar", "gain_sinusoid"):
        if k in out and not math.isfinite(out[k]):
            raise RuntimeError(f"optimizer produced non-finite {k}")
    return out


def _optimize_space_drive(args):
    import jaxswim as js

    if args.waveform is None:
        raise ValueError("--space needs --waveform K (the harmonics of each transverse coil)")
    if args.links is None:
        raise ValueError("--space needs --links N (the filament in space)")
    for flag in ("case", "free", "constraint", "actuation", "parity", "bounds_ratio", "fix",
                 "bounds", "tolerance"):
        if getattr(args, flag, None):
            raise ValueError(f"--{flag.replace('_', '-')} does not apply with --space; got "
                             f"--{flag.replace('_', '-')}={getattr(args, flag)!r}")
    if args.objective not in ("V", "eta") or args.model != "leading-order":
        raise ValueError("--space maximises |V| or eta of the periodic orbit in space "
                         "(--objective V or eta, no --model)")
    if args.hydrodynamics != "rft":
        raise ValueError(f"--space uses RFT only; got --hydrodynamics={args.hydrodynamics}")
    eps = 1.0 if args.epsilon is None else args.epsilon
    if not (math.isfinite(eps) and eps > 0):
        raise ValueError(f"--epsilon must be positive and finite; got --epsilon={eps!r}")
    p = dict(sp=3.0 if args.sp is None else args.sp, mn=2.0 if args.mn is None else args.mn,
             delta=10.0 if args.delta is None else args.delta)
    tail = js.Chain.filament(args.links, p["sp"], p["mn"], p["delta"], gamma=args.gamma,
                             **{k: getattr(args, k) for k in ("mh", "kappa0")
                                if getattr(args, k) is not None})
    res = js.optimize_drive_in_space(tail, args.waveform, epsilon=eps,
                                     objective=args.objective,
                                     n_starts=4 if args.starts is None else args.starts,
                                     seed=args.seed,
                                     progress=sys.stderr.isatty() and not args.json)
    out = _checked_output(args, res, f"{res.status}: {res.message}")
    out.update(links=args.links, gamma=args.gamma, **p)
    if args.json:
        print(_dumps(out))
        return 0
    print(f"{args.links}-link filament (Sp={p['sp']:g}, Mn={p['mn']:g}, delta={p['delta']:g}) "
          f"in space, maximise {'|V|' if res.objective == 'V' else 'eta'} over B = B0 (1, "
          f"eps w_y, eps w_z), {res.harmonics} harmonics, |w| <= 1, eps = {eps:g}:")
    print(f"  {'':<6}{'space':>13}{'planar':>13}{'sinusoid':>13}")
    for k in ("V", "P", "eta"):
        print(f"  {k:<6}{_fmt(out[k])}{_fmt(res.planar[k])}{_fmt(res.sinusoid[k])}")
    print(f"  gain over the best planar drive {res.gain_planar:.6g}, over the planar sinusoid "
          f"{res.gain_sinusoid:.6g}")
    print("  drive (rows k = 1..K; columns y, z; coefficients of B / B0):")
    for k in range(res.harmonics):
        a, b = out["drive"]["a"][k], out["drive"]["b"][k]
        print(f"    k={k + 1}  sin {a[1]:9.4f}{a[2]:9.4f}   cos {b[1]:9.4f}{b[2]:9.4f}")
    print(f"  status {res.status} (SLSQP: {res.message}; {res.iterations} iterations, "
          f"{res.evaluations} evaluations; {res.seconds:.0f} s)")
    return 0


NEAR_WALL_DRIVES = ("planar", "circular", "circular-reversed")


def _near_wall(args):
    import jaxswim as js

    try:
        heights = [float(v) for v in args.heights.split(",")]
    except ValueError:
        raise ValueError("--heights must be comma-separated numbers; got "
                         f"--heights={args.heights!r}") from None
    if args.drive not in NEAR_WALL_DRIVES:
        raise ValueError(f"--drive must be one of {', '.join(NEAR_WALL_DRIVES)}; got "
                         f"--drive={args.drive!r}")
    for flag in ("epsilon", "tilt"):
        v = getattr(args, flag)
        if not math.isfinite(v) or (flag == "epsilon" and v <= 0):
            rule = "positive and finite" if flag == "epsilon" else "finite"
            raise ValueError(f"--{flag} must be {rule}; got --{flag}={v!r}")
    tail = js.Chain.filament(args.links, args.sp, args.mn, args.delta, mh=args.mh,
                             kappa0=args.kappa0, gamma=args.gamma, epsilon=args.epsilon)
    eps = args.epsilon
    tilt = args.tilt
    c = [math.cos(tilt), 0.0, math.sin(tilt)]
    z = {"planar": 0.0, "circular": eps, "circular-reversed": -eps}[args.drive]
    field = js.SpaceDrive(c=c, a=[[0.0, eps, 0.0]], b=[[0.0, 0.0, z]], B0=tail.B0,
                          omega=tail.omega)
    res = js.wall_drift_in_space(tail, field, heights=heights,
                                 progress=sys.stderr.isatty() and not args.json)
    out = res.to_dict()
    out.update(links=args.links, sp=args.sp, mn=args.mn, delta=args.delta, mh=args.mh,
               kappa0=args.kappa0, gamma=args.gamma, epsilon=eps, drive=args.drive,
               tilt_of_bias=tilt)
    if args.json:
        for z_ in out["zeros"]:
            z_.pop("state")
        print(_dumps(out))
        return 0
    print(f"{args.links}-link filament (Sp={args.sp:g}, Mn={args.mn:g}, delta={args.delta:g}) "
          f"in space over a wall, {args.drive} drive, eps = {eps:g}, bias elevation "
          f"{tilt:g} rad:")
    print(f"  {'h / L':>9}{'V_z':>14}{'V':>14}{'tilt [rad]':>13}{'max |mu|':>10}  status")
    for i, h in enumerate(res.heights):
        print(f"  {h:9.4g}{res.drift[i]:14.6e}{res.V[i]:14.6e}{res.tilt[i]:13.4e}"
              f"{res.largest_multiplier[i]:10.4f}  {res.status_name()[i]}")
    for z_ in res.zeros:
        print(f"  zero of V_z at h = {z_['height']:.8g} L: dV_z/dh = {z_['slope']:.4e}, "
              f"{'stable (traps)' if z_['stable'] else 'unstable (repels)'}")
    print(f"  verdict: {res.verdict} ({res.seconds:.0f} s)")
    return 0


def _optimize_waveform(args):
    import jaxswim as js

    if args.free is None:
        for flag in ("bounds_ratio", "sp", "mn", "delta"):
            if getattr(args, flag) is not None:
                raise ValueError(f"--{flag.replace('_', '-')} applies only with --free; got "
                                 f"--{flag.replace('_', '-')}={getattr(args, flag)!r}")
    elif args.links is None:
        raise ValueError(f"--free needs --links N (a filament); got --free={args.free!r}")
    if args.tolerance or args.method != "lbfgs":
        raise ValueError("--tolerance and --method do not apply with --waveform (SLSQP)")
    family = _family(args)
    constants = ({k: v for k, v in (("mh", args.mh), ("kappa0", args.kappa0)) if v is not None}
                 if args.links is not None else None)
    if args.links is None:
        for k in ("mh", "kappa0"):
            if getattr(args, k) is not None:
                raise ValueError(f"--{k} applies only with --links; got --{k}="
                                 f"{getattr(args, k)!r}")
    fix = _parse_assignments("fix", args.fix, False, family.design)
    fix.update({k: getattr(args, k) for k in ("sp", "mn", "delta")
                if getattr(args, k, None) is not None})
    bounds = _parse_assignments("bounds", args.bounds, True, family.design)
    if args.starts is not None and args.starts < 1:
        raise ValueError(f"--starts must be >= 1; got --starts={args.starts}")
    extra = {} if args.free is None else dict(free=args.free,
                                               bounds_ratio=_bounds_ratio(args))
    res = js.optimize(args.objective, family, model=args.model, epsilon=args.epsilon,
                      gamma=args.gamma, fix=fix, bounds=bounds, constants=constants,
                      n_starts=args.starts, seed=args.seed, waveform=args.waveform,
                      constraint=args.constraint, actuation=args.actuation,
                      parity=args.parity, progress=sys.stderr.isatty() and not args.json,
                      throw=False, **{k: v for k, v in extra.items() if v is not None})
    out = _checked_output(args, res, f"{res.status}: {res.message}")
    if args.json:
        print(json.dumps(out))
        return 0
    w = out["waveform"]
    units = ("coefficients of epsilon^2" if args.model == "leading-order"
             else f"values at epsilon={args.epsilon:g}")
    print(f"maximum of {out['objective']} over a {res.harmonics}-harmonic waveform "
          f"({w['parity']} harmonics, {w['constraint']} bound, {w['actuation']}), "
          f"{family.describe()}, {out['model']} model:")
    for k in family.design:
        print(f"  {k:<6}{_fmt(out[k])}{' (fixed)' if k in res.fixed else ''}")
    print(f"metrics ({units}):")
    print(f"  {'':<6}{'waveform':>13}{'sinusoid':>13}")
    for k in ("V", "X", "P", "eta"):
        print(f"  {k:<6}{_fmt(out[k])}{_fmt(res.sinusoid[k])}")
    print(f"gain: {res.gain:.6g} ({out['objective']} waveform / best sinusoid)")
    print(f"waveform psi(tau) = sum_k a_k sin(k tau) + b_k cos(k tau) ({w['units']}); peak "
          f"{w['peak']:.6g}, rms {w['rms']:.6g}:")
    print("  a     " + "".join(f"{v:9.4f}" for v in w["a"]))
    print("  b     " + "".join(f"{v:9.4f}" for v in w["b"]))
    if res.profiles is not None:
        print(f"profiles ({', '.join(res.free)}): k_j of joint j = 0..N-1 in units A/l, h_j "
              "of link j = 1..N in units m l")
        print("  k     " + "".join(f"{v:8.3g}" for v in res.profiles["k"]))
        print("  h     " + "".join(f"{v:8.3g}" for v in res.profiles["h"]))
    print(f"converged: {'yes' if res.converged else 'NO'} (SLSQP: {res.message}; "
          f"{res.iterations} iterations, {res.evaluations} evaluations)")
    return 0


def _bounds_ratio(args):
    """``--bounds-ratio LO:HI`` as a pair (None: the default)."""
    if args.bounds_ratio is None:
        return None
    try:
        lo, hi = args.bounds_ratio.split(":")
        return float(lo), float(hi)
    except ValueError:
        raise ValueError("--bounds-ratio must be LO:HI with numbers; got --bounds-ratio "
                         f"{args.bounds_ratio!r}") from None


def _optimize_profiles(args):
    import jaxswim as js

    if args.links is None:
        raise ValueError(f"--free needs --links N (a filament); got --free={args.free!r}")
    for flag, value in (("fix", args.fix), ("tolerance", args.tolerance)):
        if value:
            raise ValueError(f"--{flag} does not apply with --free (the uniform filament is "
                             "--sp/--mn/--delta; profile bounds are --bounds-ratio)")
    family = _family(args)
    fix = {k: getattr(args, k) for k in ("sp", "mn", "delta") if getattr(args, k) is not None}
    constants = {k: getattr(args, k) for k in ("mh", "kappa0") if getattr(args, k) is not None}
    bounds = _parse_assignments("bounds", args.bounds, True, family.design)
    res = js.optimize(args.objective, family, free=args.free, fix=fix, bounds=bounds,
                      constants=constants, model=args.model, epsilon=args.epsilon,
                      gamma=args.gamma, bounds_ratio=_bounds_ratio(args),
                      n_starts=1 if args.starts is None else args.starts, seed=args.seed,
                      method=args.method, progress=sys.stderr.isatty() and not args.json,
                      throw=False)
    out = _checked_output(args, res, f"{res.status}: {res.reason} (|grad| "
                          f"{res.grad_norm:.1e} after {res.iterations} iterations)")
    if args.json:
        print(json.dumps(out))
        return 0
    units = ("coefficients of epsilon^2" if args.model == "leading-order"
             else f"values at epsilon={args.epsilon:g}")
    print(f"maximum of {out['objective']} over the {', '.join(res.free)} profile"
          f"{'s' if len(res.free) > 1 else ''} of the {res.links}-link filament (sp="
          f"{out['sp']:g}, mn={out['mn']:g}, delta={out['delta']:g}), {out['model']} model, "
          f"ratios within [{res.bounds_ratio[0]:g}, {res.bounds_ratio[1]:g}]:")
    print(f"metrics ({units}, units L omega, L, zeta_n L^3 omega^2):")
    print(f"  {'':<6}{'optimal':>14}{'uniform':>14}")
    for k in ("V", "X", "P", "eta"):
        print(f"  {k:<6}{_fmt(out[k])}{_fmt(res.uniform[k])}")
    print(f"gain: {res.gain:.6g} ({out['objective']} optimal / uniform)")
    print("profiles: k_j of joint j = 0..N-1 (k_0 the attachment) in units A/l; h_j of link "
          "j = 1..N in units m l")
    print("  k     " + "".join(f"{v:8.3g}" for v in res.k))
    print("  h     " + "".join(f"{v:8.3g}" for v in res.h))
    print(f"converged: {'yes' if res.converged else 'NO'} (projected |d log {out['objective']}"
          f"/d y| = {res.grad_norm:.1e} after {res.iterations} iterations, {res.evaluations} "
          f"evaluations); budgets kept to {max(res.residuals.values(), default=0.0):.1e}")
    if not res.converged:
        print(f"status: {res.status}: {res.reason}")
    return 0


HELIX_START = dict(radius=1.0, pitch=2 * math.pi, turns=2.0, cargo=1.0)


def _optimize_helix(args):
    import jaxswim as js
    from ._helix_design import HELIX_DESIGN, optimize_helix

    for flag in ("case", "links", "waveform", "epsilon", "sp", "mn", "delta", "mh", "kappa0",
                 "bounds_ratio", "constraint", "actuation", "parity", "starts", "beads",
                 "table"):
        if getattr(args, flag, None) is not None:
            raise ValueError(f"--{flag.replace('_', '-')} does not apply with --helix; got "
                             f"--{flag.replace('_', '-')}={getattr(args, flag)!r}")
    if args.objective != "V" or args.model != "leading-order" or args.tolerance:
        raise ValueError("--helix maximises the speed V (--objective V, no --model, no "
                         "--tolerance)")
    if args.hydrodynamics != "rft":
        raise ValueError(f"--helix uses RFT only; got --hydrodynamics={args.hydrodynamics}")
    free = tuple((args.free or "pitch,turns").split(","))
    fix = _parse_assignments("fix", args.fix, False, HELIX_DESIGN)
    clash = [k for k in fix if k in free]
    if clash:
        raise ValueError(f"--fix {clash[0]} is also --free; got --free={','.join(free)}")
    bounds = _parse_assignments("bounds", args.bounds, True, HELIX_DESIGN)
    p = dict(HELIX_START, **fix)
    moment = _moment_arg(args.moment or "1,0,0")
    h = js.Helix(p["radius"], p["pitch"], p["turns"], args.gamma, cargo=p["cargo"],
                 moment=moment)
    B0 = 1.0 if args.B0 is None else args.B0
    cone = math.pi / 2 if args.cone is None else args.cone
    f = js.RotatingField(B0, 1e-3 if args.omega is None else args.omega, cone=cone)
    res = optimize_helix(h, f, free=free, bounds=bounds,
                         objective="step_out_speed" if args.omega is None else "V",
                         method=args.method, throw=False)
    out = res.to_dict()
    out.update(gamma=args.gamma, moment=moment, B0=B0, cone=cone, free=list(free))
    if args.throw and not res.converged:
        raise RuntimeError(f"optimize did not converge: {res.status}: {res.reason}")
    if args.json:
        print(_dumps(out))
        return 0
    print(f"rigid helix, maximise {res.objective} over {', '.join(free)}: {res.status}"
          f" ({res.iterations} iterations)")
    for k, v in res.design.items():
        print(f"  {k:<7}{v: .6g}{'   (free)' if k in free else ''}")
    print(f"  V      {res.V: .6e} at omega {res.omega: .6e}")
    if res.at_bound:
        print(f"  at a bound: {', '.join(res.at_bound)}")
    return 0


def _moment_arg(text):
    try:
        moment = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--moment must be three numbers MX,MY,MZ; got --moment={text}") from None
    if len(moment) != 3:
        raise ValueError(f"--moment must be three numbers MX,MY,MZ; got --moment={text}")
    return moment


def _optimize_conical(args):
    import jaxswim as js
    from ._chain3d import TWIST_RATIO
    from ._space_design import SPACE_DESIGN

    if args.helix:
        raise ValueError("--conical and --helix are two different swimmers; give one")
    for flag in ("case", "waveform", "epsilon", "bounds_ratio", "constraint", "actuation",
                 "parity", "starts", "beads", "table", "moment", "B0"):
        if getattr(args, flag, None) is not None:
            raise ValueError(f"--{flag.replace('_', '-')} does not apply with --conical; got "
                             f"--{flag.replace('_', '-')}={getattr(args, flag)!r}")
    if args.objective not in ("V", "eta") or args.model != "leading-order" or args.tolerance:
        raise ValueError("--conical maximises |V| or eta of the synchronous state (--objective "
                         "V or eta, no --model, no --tolerance)")
    if args.hydrodynamics != "rft":
        raise ValueError(f"--conical uses RFT only; got --hydrodynamics={args.hydrodynamics}")
    if args.fix:
        raise ValueError("--conical holds what is not --free at --sp, --mn, --delta, --mh, "
                         "--kappa0, --cone; got --fix")
    links = 16 if args.links is None else args.links
    free = tuple((args.free or "sp").split(","))
    bounds = _parse_assignments("bounds", args.bounds, True, SPACE_DESIGN)
    start = {k: v for k, v in (("sp", 3.0 if args.sp is None else args.sp),
                               ("mn", 2.0 if args.mn is None else args.mn),
                               ("delta", 10.0 if args.delta is None else args.delta),
                               ("mh", args.mh), ("kappa0", args.kappa0),
                               ("gamma", args.gamma)) if v is not None}
    cone = math.pi / 2 if args.cone is None else args.cone
    omega = 1.0 if args.omega is None else args.omega
    for name, v in (("cone", cone), ("omega", omega)):
        if not math.isfinite(v) or v < 0 or (name == "omega" and v == 0) or (
                name == "cone" and v > math.pi):
            rule = "within [0, pi] rad" if name == "cone" else "positive and finite"
            raise ValueError(f"--{name} must be {rule}; got --{name}={v!r}")
    twist = TWIST_RATIO if args.twist is None else args.twist
    res = js.optimize_in_space(js.Filament(links), js.RotatingField(1.0, omega, cone), start,
                               free=free, bounds=bounds, objective=args.objective,
                               hold_moments=args.hold_moments, twist=twist,
                               method=args.method, throw=False)
    out = res.to_dict()
    out.update(gamma=args.gamma, free=list(free))
    if args.throw and not res.converged:
        raise RuntimeError(f"optimize did not converge: {res.status}: {res.reason}")
    if args.json:
        print(_dumps(out))
        return 0
    print(f"{links}-link tail in space, maximise {'|V|' if res.objective == 'V' else 'eta'} "
          f"over {', '.join(free)}{' (moments held)' if res.hold_moments else ''} at omega "
          f"{omega:g}: {res.status} ({res.iterations} iterations, {res.evaluations} "
          "evaluations)")
    for k, v in res.design.items():
        print(f"  {k:<7}{v: .6g}{'   (free)' if k in free else ''}")
    print("  (units: V in L omega_0, P in zeta_n L^3 omega_0^2)")
    for k in ("V", "P", "eta"):
        print(f"  {k:<7}{_fmt(out[k])}")
    if out["gain"] is not None:
        print(f"  gain over the start: {out['gain']:.6g}")
    if res.at_bound:
        print(f"  at a bound: {', '.join(res.at_bound)}")
    if res.reason:
        print(f"  {res.reason}")
    return 0


def _optimize(args):
    import jaxswim as js

    _planar_wall_only(args)
    if args.conical:
        return _optimize_conical(args)
    if args.hold_moments or args.twist is not None:
        raise ValueError("--hold-moments and --twist apply only with --conical")
    if args.helix:
        return _optimize_helix(args)
    for flag in ("moment", "B0", "omega", "cone"):
        if getattr(args, flag) is not None:
            raise ValueError(f"--{flag} applies only with --helix; got --{flag}="
                             f"{getattr(args, flag)!r}")
    if args.space:
        return _optimize_space_drive(args)
    if args.waveform is not None:
        return _optimize_waveform(args)
    for flag in ("constraint", "actuation", "parity"):
        if getattr(args, flag) is not None:
            raise ValueError(f"--{flag} applies only with --waveform K; got --{flag}="
                             f"{getattr(args, flag)!r}")
    if args.free is not None:
        return _optimize_profiles(args)
    for flag in ("sp", "mn", "delta", "bounds_ratio"):
        if getattr(args, flag) is not None:
            raise ValueError(f"--{flag.replace('_', '-')} applies only with --free; got "
                             f"--{flag.replace('_', '-')}={getattr(args, flag)!r}")
    if args.starts is None:
        args.starts = 8
    family = _family(args)
    if args.links is not None:
        constants = {k: v for k, v in (("mh", args.mh), ("kappa0", args.kappa0))
                     if v is not None}
    else:
        for k in ("mh", "kappa0"):
            if getattr(args, k) is not None:
                raise ValueError(f"--{k} applies only with --links; got --{k}="
                                 f"{getattr(args, k)!r}")
        constants = None
    fix = _parse_assignments("fix", args.fix, False, family.design)
    bounds = _parse_assignments("bounds", args.bounds, True, family.design)
    if args.model == "full" and args.epsilon is None:
        raise ValueError("--model full needs --epsilon (the field amplitude); got none")
    if args.model == "leading-order" and args.epsilon is not None:
        raise ValueError("--epsilon applies only to --model full (the leading order is "
                         f"epsilon-free); got --epsilon={args.epsilon!r}")
    if args.starts < 1:
        raise ValueError(f"--starts must be >= 1; got --starts={args.starts}")
    res = js.optimize(args.objective, family, model=args.model, epsilon=args.epsilon,
                      gamma=args.gamma, fix=fix, bounds=bounds, n_starts=args.starts,
                      seed=args.seed, progress=sys.stderr.isatty() and not args.json,
                      constants=constants, tolerance=args.tolerance, method=args.method,
                      throw=False)
    out = res.to_dict()
    if args.throw and not res.converged:
        raise RuntimeError(f"optimize did not converge: {res.status}: {res.reason} "
                           f"(|grad| {res.grad_norm:.1e} after {res.iterations} iterations)")
    for k in family.design + ("value", "V", "X", "P", "eta"):
        if not math.isfinite(out[k]):
            raise RuntimeError(f"optimizer produced non-finite {k}")
    if args.json:
        print(json.dumps(out))
        return 0
    units = ("coefficients of epsilon^2" if args.model == "leading-order"
             else f"values at epsilon={args.epsilon:g}")
    print(f"maximum of {out['objective']}, {family.describe()}, {out['model']} model, "
          f"gamma={args.gamma:g}, {args.starts} starts:")
    for k in family.design:
        tag = " (fixed)" if k in fix else (" (at bound)" if k in res.at_bound else "")
        print(f"  {k:<6}{_fmt(out[k])}{tag}")
    print(f"metrics ({units}, normalised units of {family.describe()}):")
    for k in ("V", "X", "P", "eta"):
        print(f"  {k:<6}{_fmt(out[k])}")
    print(f"converged: {'yes' if out['converged'] else 'NO'} (|d log {out['objective']}/d log p|"
          f" = {out['grad_norm']:.1e} after {out['iterations']} {res.method} iterations, "
          f"{out['evaluations']} evaluations)")
    if not res.converged:
        print(f"status: {res.status}: {res.reason}")
    if res.tolerance is not None:
        print("tolerance (relative change of one parameter that costs 1% of the objective):")
        for k, t in res.tolerance.items():
            print(f"  {k:<6}" + ("none within the quadratic model" if t is None else f"{t:+.3g}"))
    if res.note:
        print(f"note: {res.note}")
    return 0


def _swimmer(args):
    from . import _predict, _presets

    if args.list:
        if args.name or args.file:
            raise ValueError("--list takes no swimmer; got "
                             + (f"name={args.name!r}" if args.name else f"--file={args.file!r}"))
        rows = [{"name": p.key, "case": p.case, "title": p.title, "source": p.source,
                 "missing": list(p.missing)} for p in _presets.PRESETS.values()]
        if args.json:
            print(json.dumps(rows))
        else:
            for r in rows:
                miss = f"  (missing: {', '.join(r['missing'])})" if r["missing"] else ""
                print(f"{r['name']:<9} case ({r['case']}){'':<{4 - len(r['case'])}}"
                      f"{r['title']}{miss}")
        return 0
    if (args.name is None) == (args.file is None):
        raise ValueError("swimmer needs exactly one of NAME, --file or --list; got "
                         + ("both" if args.name else "neither"))
    p = (_presets.load_swimmer_file(args.file) if args.file is not None
         else _presets.preset(args.name))
    pred = _predict.predict(p, args.model)
    if args.json:
        print(json.dumps(pred.as_json()))
    else:
        print(_predict.format_prediction(pred))
    return 0


def _assignments(flag, items):
    """``NAME=VALUE[,NAME=VALUE...]`` flags (repeatable) as a dict of floats."""
    out = {}
    for item in items:
        for part in item.split(","):
            name, sep, text = part.partition("=")
            name = name.strip()
            if not sep or not name:
                raise ValueError(f"--{flag} must be NAME=VALUE; got --{flag} {part!r}")
            if name in out:
                raise ValueError(f"--{flag} {name} given twice; got --{flag} {part!r}")
            try:
                out[name] = float(text)
            except ValueError:
                raise ValueError(f"--{flag} {name} must be a number; got --{flag} "
                                 f"{part!r}") from None
    return out


def _fit(args):
    from . import _fit

    if args.model not in _fit.MODELS:
        raise ValueError(f"--model must be one of {', '.join(_fit.MODELS)}; got "
                         f"--model={args.model}")
    if args.links < 1:
        raise ValueError(f"--links must be >= 1; got --links={args.links}")
    if args.links != 8 and args.model != "filament":
        raise ValueError(f"--links applies to --model filament only; got --links="
                         f"{args.links} with --model {args.model}")
    if args.starts < 1:
        raise ValueError(f"--starts must be >= 1; got --starts={args.starts}")
    if args.plot is not None:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise ValueError("--plot needs matplotlib (pip install 'jaxswim[plot]')") from None
    data = _fit.load_fit_data(args.data)
    free = [s.strip() for s in args.free.split(",") if s.strip()]
    progress = None if args.json else (lambda m: print(f"  {m}", file=sys.stderr))
    res = _fit.fit(data, args.model, free, _assignments("fix", args.fix),
                   guess=_assignments("guess", args.guess), links=args.links,
                   hydrodynamics=_hydrodynamics(args), order=args.order, starts=args.starts,
                   seed=args.seed, intervals=not args.no_intervals, progress=progress)
    if args.plot is not None:
        _fit.plot_fit(res, args.plot)
    out = res.to_dict()
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        print(_fit.format_fit(res))
    if res.status != "converged":
        if args.throw:
            raise RuntimeError(f"the fit failed: {res.status}: {res.reason}")
        print(f"jaxswim: warning: the fit failed ({res.status}: {res.reason}); the values "
              "are not trustworthy", file=sys.stderr)
    elif not res.identifiable.get("all", True):
        print(f"jaxswim: warning: {res.identifiable['message']}", file=sys.stderr)
    return 0


def _reproduce(args):
    import jaxswim as js

    path = os.path.join(args.out, "table1.csv")
    if not os.path.isdir(args.out):
        raise ValueError(f"--out must be an existing folder; got --out={args.out!r}")
    if args.what != "table1":
        from . import _experiments

        if args.json:
            raise ValueError(f"--json applies to table1 only; got --json with {args.what}")
        opts = {"out": args.out}
        if args.quick:
            if not any(flag == "--quick" for flag, _ in _experiments.load(args.what).EXTRA):
                raise ValueError(f"--quick does not apply to {args.what}")
            opts["quick"] = True
        return _experiments.run(args.what, argparse.Namespace(**opts))
    show = (lambda m: print(f"  {m} ...", file=sys.stderr)) if sys.stderr.isatty() else None
    rows = js.table1(progress=show)
    from ._optimize import write_table1

    write_table1(rows, path)
    if args.json:
        print(json.dumps(rows))
        return 0
    print("Table I (leading order, gamma = 3): this model beside the paper "
          "(only case (i) is printed there)")
    print(f"  {'case':<5}{'optimum':<8}{'quantity':<19}{'model':>14}{'paper':>12}"
          f"{'rel. diff':>11}  note")
    for r in rows:
        paper = r["paper"] if isinstance(r["paper"], str) else f"{r['paper']:.6g}"
        rel = "" if r["rel_diff"] is None else f"{r['rel_diff']:+.2e}"
        print(f"  {r['case']:<5}{r['objective']:<8}{r['quantity']:<19}{r['model']:>14.6g}"
              f"{paper:>12}{rel:>11}  {r['note']}")
    print("  (V, X in case (iii) are negative: it swims towards its head; rel. diff compares "
          "magnitudes with the printed, rounded values)")
    print(f"wrote {path}")
    return 0


def _report_status(out, throw, detail=""):
    """A converged result must be finite; a failed one warns on stderr with its reason, or,
    with ``--throw``, exits 1 (``RuntimeError``)."""
    if out["status"] == "converged":
        _check_finite(out)
        return
    extra = f" ({detail})" if detail else ""
    if throw:
        raise RuntimeError(f"the steady state failed: {out['status']}: {out['reason']}{extra}")
    print(f"jaxswim: warning: the steady state failed ({out['status']}: {out['reason']}"
          f"{extra}); the values are not trustworthy", file=sys.stderr)


_CONICAL_GRAD = ("sp", "mn", "mh", "cone", "omega")


def _conical_metrics(q, links, twist, grad):
    """The conical command's numbers from the design ``q`` (a dict of arrays): one stored
    program per signature (``jaxswim._programs``)."""
    import jax
    import jax.numpy as jnp

    from ._chain import Chain
    from ._chain_space import steady_state_in_space
    from ._helix import RotatingField

    def state(x):
        p = {**q, **dict(zip(_CONICAL_GRAD, x))}
        ch = Chain.filament(links, p["sp"], p["mn"], p["delta"], mh=p["mh"],
                            kappa0=p["kappa0"], gamma=p["gamma"])
        return steady_state_in_space(ch, RotatingField(1.0, p["omega"], p["cone"]),
                                     twist=twist)

    x = jnp.stack([q[k] for k in _CONICAL_GRAD])
    if grad:  # the state once, as the primal of its own derivative
        dV, ss = jax.jacfwd(lambda y: (lambda s: (s.V, s))(state(y)), has_aux=True)(x)
    else:
        ss = state(x)
    out = dict(V=ss.V, P=ss.P, P_dissipation=ss.P_dissipation, eta=ss.eta, spin=ss.spin,
               radius=ss.radius, status=ss.status, steps=ss.steps, residual=ss.residual,
               stable=ss.stable, max_real=jnp.max(jnp.real(ss.eigenvalues)),
               joints=ss.joints, followed=ss.followed)
    if grad:
        out["grad"] = dV
    return out


def _conical(args):
    import jax.numpy as jnp

    from ._chain import filament_reasons
    from ._chain3d import TWIST_RATIO
    from ._metrics import RESULTS
    from ._programs import Stored

    twist = TWIST_RATIO if args.twist is None else args.twist
    if not (math.isfinite(twist) and twist > 0):
        raise ValueError(f"--twist must be positive and finite; got --twist={args.twist!r}")
    for name in ("cone", "omega"):
        v = getattr(args, name)
        if not math.isfinite(v) or v < 0 or (name == "omega" and v == 0) or (
                name == "cone" and v > math.pi):
            rule = "within [0, pi] rad" if name == "cone" else "positive and finite"
            raise ValueError(f"--{name} must be {rule}; got --{name}={v!r}")
    from ._chain import check_links

    links = check_links(args.links)
    p = dict(sp=args.sp, mn=args.mn, delta=args.delta, mh=args.mh, kappa0=args.kappa0,
             gamma=args.gamma, epsilon=0.0)
    bad = [r for r in filament_reasons({k: np.asarray(v, float) for k, v in p.items()})
           if r]
    if bad:
        raise ValueError(bad[0])
    q = {k: jnp.asarray(float(v)) for k, v in p.items() if k != "epsilon"}
    q.update(cone=jnp.asarray(args.cone), omega=jnp.asarray(args.omega))
    fn = Stored(_conical_metrics, "conical", f"links={links} twist={twist!r} "
                f"grad={bool(args.grad)}")
    r = fn(q, links, float(twist), bool(args.grad))
    status = int(r["status"])
    V = float(r["V"])
    out = {"links": links, **{k: p[k] for k in ("sp", "mn", "delta", "mh", "kappa0",
                                                  "gamma")},
           "cone": args.cone, "omega": args.omega, "twist": twist, "V": V,
           "X": V * 2 * math.pi / args.omega, "velocity": [0.0, 0.0, V],
           "P": float(r["P"]), "P_dissipation": float(r["P_dissipation"]),
           "eta": float(r["eta"]), "spin": float(r["spin"]), "radius": float(r["radius"]),
           "regime": "synchronous" if status == 0 else None,
           "stable": bool(r["stable"]), "max_real_eigenvalue": float(r["max_real"]),
           "followed": bool(r["followed"]),
           "steps": int(r["steps"]), "residual": float(r["residual"]),
           "status": RESULTS.name(status), "reason": RESULTS.message(status)}
    if math.isinf(out["delta"]):
        out["delta"] = "inf"
    if args.shape:
        out["joints"] = np.asarray(r["joints"]).tolist()
    if args.grad:
        g = np.asarray(r["grad"])
        out["grad"] = ({"V": {k: float(v) for k, v in zip(_CONICAL_GRAD, g)}}
                       if status == 0 else None)
    if args.mean:
        from ._chain import Chain
        from ._chain_space import mean_in_space
        from ._helix import RotatingField

        ch = Chain.filament(links, p["sp"], p["mn"], p["delta"], mh=p["mh"],
                            kappa0=p["kappa0"], gamma=p["gamma"])
        m = mean_in_space(ch, RotatingField(1.0, args.omega, args.cone), twist=twist)
        ms = int(m.status)
        out["mean"] = {k: float(getattr(m, k)) for k in ("V", "V_error", "V_plain", "P",
                                                         "eta", "speed", "turns")}
        out["mean"].update(velocity=[float(v) for v in np.asarray(m.velocity)],
                           windows=int(m.windows), status=RESULTS.name(ms),
                           reason=RESULTS.message(ms))
        if args.throw and ms != 0:
            raise RuntimeError(f"the mean motion: {RESULTS.name(ms)}: {RESULTS.message(ms)}")
    _report_status(out, args.throw, f"residual {out['residual']:.1e} after "
                   f"{out['steps']} steps" + ("; the mean motion is under 'mean'"
                                             if args.mean else ""))
    if args.json:
        print(_dumps(out))
        return 0
    if args.mean:
        mo = out["mean"]
        print(f"mean motion from rest: V={mo['V']:.10g} (+- {mo['V_error']:.1e}), "
              f"P={mo['P']:.6g}, {mo['windows']} windows, {mo['turns']:.0f} turns; status "
              f"{mo['status']}")
    print(f"{links}-link tail in space: Sp={p['sp']:g} Mn={p['mn']:g} delta={p['delta']:g} "
          f"Mh={p['mh']:g} kappa0={p['kappa0']:g} gamma={p['gamma']:g} twist={twist:.4g}")
    print(f"conical field: cone={args.cone:g} rad, omega={args.omega:g}; status "
          f"{out['status']} ({out['steps']} steps)")
    print("  (units: V in L omega_0, P in zeta_n L^3 omega_0^2)")
    for k in ("V", "X", "P", "eta", "spin", "radius"):
        print(f"  {k:<7}{_fmt(out[k])}")
    print(f"  largest real part of the eigenvalues {_fmt(out['max_real_eigenvalue'])} "
          f"({'stable' if out['stable'] else 'UNSTABLE'})")
    if out["followed"]:
        print("  (the equilibrium reached from rest was unstable: this one was reached by "
              "leaving it along its unstable mode)")
    if out.get("grad"):
        print("  dV/d: " + ", ".join(f"{k} {_fmt(v)}" for k, v in out["grad"]["V"].items()))
    if out["reason"]:
        print(f"  {out['reason']}")
    return 0


def _helix(args):
    import jax

    import jaxswim as js

    moment = _moment_arg(args.moment)
    h = js.Helix(args.radius, args.pitch, args.turns, args.gamma, cargo=args.cargo,
                 moment=moment, mu=args.mu)
    f = js.RotatingField(args.B0, args.omega, cone=args.cone)
    ss = js.helix_steady_state(h, f, start=args.start)
    out = {"radius": args.radius, "pitch": args.pitch, "turns": args.turns,
           "gamma": args.gamma, "cargo": args.cargo, "moment": moment, "B0": args.B0,
           "omega": args.omega, "cone": args.cone, "mu": args.mu, "V": float(ss.V),
           "X": float(ss.V) * 2 * math.pi / args.omega, "velocity": [float(v) for v in np.asarray(ss.velocity)], "spin": float(ss.spin),
           "P": float(ss.P), "eta": float(ss.eta), "regime": ss.regime_name(),
           "V_error": float(ss.V_error), "status": ss.status_name(), "reason": ss.reason(),
           "stable": bool(ss.stable) if bool(ss.synchronous) else None,
           "slip_period": None if bool(ss.synchronous) else float(ss.slip_period)}
    red = js.helix_reduced(h, f)
    out["reduced"] = {"V": float(red.V_mean), "spin": float(red.spin),
                      "step_out_omega": float(red.step_out_omega)}
    names = ("radius", "pitch", "turns", "cargo", "gamma")
    if args.step_out:
        so = js.helix_step_out(h, f, start=args.start)
        out["step_out_omega"] = float(so.omega)
        out["step_out_V"] = float(so.V)
        out["step_out_status"] = so.status_name()
    if args.grad and not bool(ss.synchronous):
        out["grad"] = None
        out["grad_reason"] = ("refused: the swimmer has stepped out (asynchronous); the "
                              "gradients are those of a synchronous equilibrium")
        print(f"jaxswim: warning: --grad {out['grad_reason']}", file=sys.stderr)
    elif args.grad:
        gV = jax.grad(lambda hh: js.helix_steady_state(hh, f, start=args.start,
                                                       asynchronous=False).V)(h)
        out["grad"] = {"V": {k: float(getattr(gV, k)) for k in names}}
        if args.step_out:
            gs = jax.grad(lambda hh: js.helix_step_out(hh, f, start=args.start).omega)(h)
            out["grad"]["step_out_omega"] = {k: float(getattr(gs, k)) for k in names}
    _report_status(out, False, f"residual {float(ss.residual):.1e}")
    if args.json:
        print(_dumps(out))
        return 0
    print(f"rigid helix: R={args.radius:g} P={args.pitch:g} n={args.turns:g} "
          f"gamma={args.gamma:g} cargo={args.cargo:g} m=({args.moment}); field B0={args.B0:g} "
          f"omega={args.omega:g} cone={args.cone:g}")
    print(f"regime {out['regime']}, status {out['status']} ({ss.method})")
    for k in ("V", "spin", "P", "eta"):
        print(f"  {k:<5}{_fmt(out[k])}")
    print(f"  velocity ({', '.join(_fmt(v) for v in out['velocity'])})")
    if args.step_out:
        print(f"  step-out frequency {_fmt(out['step_out_omega'])} "
              f"({out['step_out_status']})")
    print(f"  reduced axisymmetric model: V {_fmt(out['reduced']['V'])}, step-out "
          f"{_fmt(out['reduced']['step_out_omega'])}")
    if out.get("grad"):
        for k, g in out["grad"].items():
            print(f"  d{k}/d: " + ", ".join(f"{p} {_fmt(v)}" for p, v in g.items()))
    if out["reason"]:
        print(f"  {out['reason']}")
    return 0


def _stability_3d(sw, why):
    """The JSON keys of the orbit's stability in space (``js.stability_in_space``)."""
    import jaxswim as js

    if sw.hydrodynamics.kind != "rft":
        raise ValueError(f"--stability-3d needs --hydrodynamics rft (the chain in space has "
                         f"RFT drag only); got --hydrodynamics={sw.hydrodynamics.kind}")
    if why is not None:  # the collocation orbit is not the one reported
        return {"stable_3d": None, "stable_3d_reason": "refused: the orbit reported is not "
                "the collocation orbit the spatial monodromy starts from"}
    r = js.stability_in_space(sw)
    mu = np.abs(np.asarray(r["out_of_plane"]))
    rest = mu[np.abs(mu - 1) > 1e-9]
    return {"stable_3d": bool(r["stable_3d"]), "neutral_modes": int(r["neutral"]),
            "out_of_plane_radius": float(rest.max()) if rest.size else None}


def _radius(ss):
    """Largest Floquet multiplier modulus of a steady state (None if not computed)."""
    if ss.floquet is None:
        return None
    r = float(np.max(np.abs(np.asarray(ss.floquet))))
    return r if math.isfinite(r) else None


def _report_attractor(first, why):
    """Where :func:`~jaxswim._simulate.resolve_attractor` replaced the orbit found ``first``
    (``why`` ``"unstable"`` or ``"multistable"``), warn on stderr and return that orbit's
    metrics, its stability and multiplier for the JSON; ``None`` where it was kept."""
    if why is None:
        return None
    mu = _radius(first)
    if why == "unstable":  # the orbit found is not the one the swimmer settles on
        print(f"jaxswim: warning: the periodic orbit found first ({first.method}) is unstable "
              f"(Floquet |mu| = {'not finite' if mu is None else f'{mu:.4g}'}); reporting the "
              "attractor reached from rest", file=sys.stderr)
    else:
        print(f"jaxswim: warning: two stable orbits: the symmetric one ({first.method}, "
              f"V = {float(first.V):.6g}) is not reached from rest; reporting the attractor "
              "reached from rest", file=sys.stderr)
    return {**{k: float(getattr(first, k)) for k in ("V", "X", "P", "eta")},
            "stable": why == "multistable", "floquet_radius": mu}


def _finite_or_null(v):
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _finite_or_null(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite_or_null(x) for x in v]
    return v


def _dumps(out):
    """Strict JSON: the non-finite values of a failed result (its status says why) as null,
    in nested objects and lists too."""
    return json.dumps(_finite_or_null(out), allow_nan=False)


def _check_finite(out):
    bad = [k for k in ("V", "X", "P", "eta") if not math.isfinite(out[k])]
    if bad:
        raise RuntimeError(f"solver produced non-finite {', '.join(bad)}")


def _warning_line(message, category, filename, lineno, file=None, line=None):
    """Warnings from the CLI as one line, ``jaxswim: warning: ...``."""
    print(f"jaxswim: warning: {message}", file=sys.stderr if file is None else file)


def main(argv=None) -> int:
    import warnings

    # Before jaxlib's LAPACK kernels load scipy's OpenBLAS (which reads it once): its
    # spinning threads slow the LU steps on a small machine (docs/benchmarks.md, "The
    # chain"). A user's own setting wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

    shown, warnings.showwarning = warnings.showwarning, _warning_line
    try:
        return _main(argv)
    finally:
        warnings.showwarning = shown


def _main(argv) -> int:
    try:
        args = _build_parser().parse_args(argv)
        if not args.no_cache:
            from ._config import enable_compilation_cache

            enable_compilation_cache()
        run = {"leading-order": _leading, "simulate": _simulate, "sweep": _sweep,
               "filament": _filament,
               "optimize": _optimize, "reproduce": _reproduce,
               "swimmer": _swimmer, "helix": _helix, "fit": _fit,
               "conical": _conical, "near-wall": _near_wall}[args.command]
        if args.command == "sweep":  # its chunks run under their own watchdogs
            return run(args)
        from ._watchdog import watchdog

        with watchdog(f"'jaxswim {args.command}' call"):
            return run(args)
    except (_UsageError, ValueError) as e:
        print(f"jaxswim: error: {e}".replace("jaxswim: error: jaxswim", "jaxswim"),
              file=sys.stderr)
        return 2
    except RuntimeError as e:
        print(f"jaxswim: solver failure: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("jaxswim: interrupted", file=sys.stderr)
        return 130
