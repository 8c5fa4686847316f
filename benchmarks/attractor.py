"""The attractor from rest: the full-period collocation after a loose transient against Newton
shooting on the period map after the same transient (issue 27, item 8).

For each design, in one run and one process: ``jaxswim._simulate.collocation_from_rest``
(30 periods from rest at rtol 1e-7 by the default solver, Dopri8 where the model is not
stiff, else Kvaerno5 (before 2026-12-22: Kvaerno5 always), then Newton on the full-period
collocation from the next period's node values, with the Floquet multipliers) and
``shooting_from_rest`` (30 periods at rtol 1e-12, then Newton shooting with forward-mode
sensitivities), both timed on their first call (compilation included: the call a user
makes) and again on a second design 1% away (compiled: the cost of the arithmetic alone).
The speeds are compared: the two engines share nothing but the model.

Designs: the paper's default (case i, (omega, alpha, delta) = (0.5, 10, 2)) and case iii's
Table I speed optimum (two stable orbits), both at epsilon = 3, and the 4- and 8-link
filaments (Sp 3, Mn 2, delta 10) at epsilon = 3, whose symmetric orbits are unstable.
``--quick`` runs the two one-link designs only. The 8-link filament's shooting (about 10
minutes a call on 2 cores) runs once; its compiled time is its first call less the
collocation's compile time, an upper bound (its own program is larger).

Results go to ``benchmarks/results/attractor.json`` (``attractor_quick.json`` with
``--quick``) and, as a markdown table, to stdout and to ``benchmarks/README.md`` (between
the ``attractor`` markers: the latest run, quick or not).

Usage::

    python benchmarks/attractor.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

import jaxswim as js
from jaxswim import _simulate

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import replace_section, source_info  # noqa: E402

PERIODS = 30


def designs(quick: bool):
    """(label, model, its 1%-perturbed twin, whether to run shooting)."""
    def paper(case, d, f=1.0):
        return js.Swimmer.nondimensional(case, d[0] * f, d[1], d[2], 3.0, 3.0)

    def fil(n, f=1.0):
        return js.Chain.filament(n, 3.0 * f, 2.0, 10.0, epsilon=3.0)

    rows = [("case i, (0.5, 10, 2)", paper("i", (0.5, 10.0, 2.0)),
             paper("i", (0.5, 10.0, 2.0), 1.01), True),
            ("case iii, Table I V optimum", paper("iii", (13.614, 8.7735, 4.9233)),
             paper("iii", (13.614, 8.7735, 4.9233), 1.01), True)]
    if not quick:  # the 8-link shooting takes about 10 minutes a call: its first call only
        rows += [("filament, 4 links", fil(4), fil(4, 1.01), True),
                 ("filament, 8 links", fil(8), fil(8, 1.01), "once")]
    return rows


def timed(fn, *a):
    t = time.perf_counter()
    out = fn(*a)
    float(out.V)
    return out, time.perf_counter() - t


def compile_estimate(row):
    """The shooting's compiled time where only its first call is run: the first call less
    the collocation's compile time (first call less compiled) of the same design, a lower
    bound on the shooting's own (its program is larger)."""
    c = row["collocation"]
    return c["first_call_s"] - c["compiled_s"]


def radius(ss):
    return float(np.max(np.abs(np.asarray(ss.floquet))))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the two one-link designs only")
    args = ap.parse_args(argv)
    js.enable_compilation_cache()
    rows = []
    for label, sw, twin, shoot in designs(args.quick):
        row = {"design": label}
        for name, fn, run in (("collocation", _simulate.collocation_from_rest, True),
                              ("shooting", _simulate.shooting_from_rest, shoot)):
            if not run:
                continue
            ss, first = timed(fn, sw, PERIODS)
            again = (timed(fn, twin, PERIODS)[1] if run is True
                     else first - compile_estimate(row))
            row[name] = dict(V=float(ss.V), P=float(ss.P), status=ss.status_name(),
                             floquet_radius=radius(ss), method=ss.method,
                             first_call_s=first, compiled_s=again)
            print(f"{label}: {name}: V = {float(ss.V):.10e} ({ss.status_name()}, |mu| = "
                  f"{radius(ss):.4f}), {first:.1f} s first call, {again:.1f} s compiled",
                  flush=True)
        if "shooting" in row:
            c, s = row["collocation"], row["shooting"]
            row["V_rel_difference"] = abs(c["V"] / s["V"] - 1)
            row["speedup_first_call"] = s["first_call_s"] / c["first_call_s"]
            row["speedup_compiled"] = s["compiled_s"] / c["compiled_s"]
        rows.append(row)
    out = dict(benchmark="attractor", quick=args.quick, periods=PERIODS,
               machine=platform.platform(), python=platform.python_version(),
               **source_info(HERE.parent / "jaxswim"), rows=rows)
    name = "attractor_quick.json" if args.quick else "attractor.json"
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / name).write_text(json.dumps(out, indent=1))
    lines = ["| design | collocation from rest: first call, compiled | shooting from rest: "
             "first call, compiled | speed-up (compiled) | V | V relative difference |",
             "|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        c, s = r["collocation"], r.get("shooting")
        sh = "not run" if s is None else f"{s['first_call_s']:.1f} s, {s['compiled_s']:.1f} s"
        sp = "" if s is None else f"{r['speedup_compiled']:.1f}x"
        dv = "" if s is None else f"{r['V_rel_difference']:.1e}"
        lines.append(f"| {r['design']} | {c['first_call_s']:.1f} s, {c['compiled_s']:.1f} s "
                     f"| {sh} | {sp} | {c['V']:.6e} | {dv} |")
    caption = (f"`python benchmarks/attractor.py{' --quick' if args.quick else ''}` "
               f"(results/{name}); 2 CPUs, jax {js._config.jax.__version__}, 30 periods of "
               "transient; first call with compilation, then a design 1% away:\n\n")
    table = caption + "\n".join(lines)
    print(table)
    replace_section(HERE / "README.md", "<!-- attractor:begin -->",
                    "<!-- attractor:end -->", table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
