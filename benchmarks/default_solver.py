"""The default time integrator by stiffness against the former default, Kvaerno5, side by side.

``jaxswim._simulate.default_solver(controller, model)`` is Dopri8 where the model's stiffness
(``max |eig(df/da)| T`` at rest, ``_simulate.stiffness``) is at most 1e4, else Kvaerno5
(``docs/theory/stability.md``, "The default solver"). Before 2026-12-22 it was Kvaerno5 for
every model. For each model, in one process, each call is timed on its first call
(compilation included: the call a user makes) and as the median of ``REPS`` more (compiled):

- ``simulate``: ``PERIODS`` periods from rest at the default tolerances (rtol 1e-10), with
  its steps, rejected steps and the final position's relative difference between the two;
- ``shooting_steady_state`` (rtol 1e-12) and ``attracting_steady_state`` (its transient from
  rest at rtol 1e-7) for the one-link swimmers, with the speed's relative difference.

A 12-link filament (stiffness 7e4: Kvaerno5 both ways) is the control. Writes
``benchmarks/results/default_solver.json`` and the table of docs/benchmarks.md, "The default
solver".

    python benchmarks/default_solver.py [REPS]
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

from _common import replace_section, source_info

HERE = Path(__file__).resolve().parent
PERIODS = 5


def models(js):
    return {
        "paper swimmer (i), epsilon 0.4": js.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, 3.0, 0.4),
        "Table I (i) speed optimum, epsilon 3": js.Swimmer.nondimensional(
            "i", 0.5713, 10.879, 1.7017, 3.0, 3.0),
        "case (ii), omega 0.05, epsilon 1": js.Swimmer.nondimensional(
            "ii", 0.05, 0.5, 0.5, 3.0, 1.0),
        "4-link filament, Sp 3, epsilon 0.8": js.Chain.filament(4, 3.0, 2.0, 10.0, epsilon=0.8),
        "12-link filament, Sp 3, epsilon 0.8": js.Chain.filament(12, 3.0, 2.0, 10.0,
                                                                epsilon=0.8),
    }


def timed(fn, reps):
    t0 = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t0
    runs = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t0)
    return out, dict(first=first, compiled=statistics.median(runs), runs=runs)


def main(reps=3):

    import jaxswim as js
    from jaxswim import _simulate as sim

    out = dict(machine=dict(platform=platform.platform(), cpus=os.cpu_count(),
                            python=platform.python_version(), load_average=os.getloadavg()),
               source=source_info(HERE.parent / "jaxswim"), reps=reps, periods=PERIODS,
               results={})
    former_transient = sim.transient_solvers
    for name, m in models(js).items():
        T = 2 * math.pi / float(m.omega)
        ctrl = sim.default_controller()
        chosen = type(sim.default_solver(ctrl, m)).__name__
        row = dict(stiffness=sim.stiffness(m), solver=chosen)
        sims = {}
        for label, solver in (("Kvaerno5", sim.default_solver(ctrl)), ("default", None)):
            tr, t = timed(lambda s=solver: sim.simulate(m, PERIODS * T, solver=s,
                                                         max_steps=2_000_000), reps)
            sims[label] = float(tr.q[-1, 0])
            row[f"simulate {label}"] = dict(t, steps=int(tr.stats["num_steps"]),
                                            rejected=int(tr.stats["num_rejected_steps"]))
        row["simulate x difference"] = abs(sims["default"] / sims["Kvaerno5"] - 1)
        if isinstance(m, js.Swimmer):
            col = js.steady_state(m)
            tight = sim.default_controller(1e-12, 1e-14)
            for label, solver in (("Kvaerno5", sim.default_solver(tight)), ("default", None)):
                sh, t = timed(lambda s=solver: js.shooting_steady_state(m, solver=s), reps)
                row[f"shooting {label}"] = dict(t, V_vs_collocation=abs(float(sh.V / col.V) - 1))
            for label in ("Kvaerno5", "default"):
                if label == "Kvaerno5":  # the former transient: Kvaerno5 whatever the model
                    sim.transient_solvers = lambda model, c: (sim.default_solver(c),)
                try:
                    att, t = timed(lambda: js.attracting_steady_state(m), reps)
                finally:
                    sim.transient_solvers = former_transient
                row[f"attractor {label}"] = dict(t, V=float(att.V), method=att.method)
        out["results"][name] = row
        print(name, json.dumps(row, indent=1), flush=True)
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "default_solver.json").write_text(json.dumps(out, indent=2))

    lines = ["| model | stiffness | default | call | Kvaerno5: first / compiled [s] | "
             "default: first / compiled [s] | compiled ratio | steps (rejected): Kvaerno5, "
             "default | relative difference |", "|---|---:|---|---|---:|---:|---:|---|---:|"]
    for name, r in out["results"].items():
        for call in ("simulate", "shooting", "attractor"):
            if f"{call} default" not in r:
                continue
            a, b = r[f"{call} Kvaerno5"], r[f"{call} default"]
            steps = (f"{a['steps']} ({a['rejected']}), {b['steps']} ({b['rejected']})"
                     if call == "simulate" else "")
            diff = (r["simulate x difference"] if call == "simulate" else
                    b["V_vs_collocation"] if call == "shooting" else abs(b["V"] / a["V"] - 1))
            what = {"simulate": f"simulate, {PERIODS} periods",
                    "shooting": "shooting (V against collocation)",
                    "attractor": "attracting_steady_state"}[call]
            lines.append(f"| {name} | {r['stiffness']:.3g} | {r['solver']} | {what} | "
                         f"{a['first']:.2f} / {a['compiled']:.3f} | "
                         f"{b['first']:.2f} / {b['compiled']:.3f} | "
                         f"{a['compiled'] / b['compiled']:.1f} | {steps} | {diff:.1e} |")
    load = ", ".join(f"{x:.2f}" for x in out["machine"]["load_average"])
    table = "\n".join(lines) + (
        f"\n\n(compiled: the median of {reps} calls after the first; the relative difference "
        "of simulate is of the final position between the two solvers, of shooting the "
        "default's V against the collocation's, of the attractor between the two; "
        f"{out['machine']['cpus']} CPUs, load average {load} at the start; commit "
        f"{(out['source']['git_commit'] or '?')[:7]}; `results/default_solver.json`)")
    print(table)
    replace_section(HERE.parent / "docs" / "benchmarks.md", "<!-- default-solver:begin -->",
                    "<!-- default-solver:end -->", table)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
