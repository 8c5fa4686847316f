"""Gradient sanity benchmark: every way of differentiating the swimmer, against each other.

Derivatives of the steady-state ``V, X, P, eta`` with respect to ``omega, alpha, delta,
epsilon`` (gamma = 3) on a fixed set of designs (the three cases, epsilon 0.05 to 1.0, a slow
transient, and the stiff corner omega = 5e-5, alpha = 1.9e-3, delta = 2.15), by every method
of :func:`jaxswim._gradients.metric_gradients`:

- ``implicit``: jacfwd through the collocation engine (implicit-function theorem);
- ``reverse`` / ``forward``: jacrev (RecursiveCheckpointAdjoint) / jacfwd (ForwardMode)
  through ONE diffrax period started on the (differentiable) collocation orbit, with
  Kvaerno5 (the package default) and with Dopri8;
- ``naive``: jacrev through N periods from rest (Dopri8), means over the last one;
- ``fd``: central differences of the collocation metrics at relative steps 1e-2 .. 1e-10;
- ``closed_form`` (case i): eps^2 times the derivative of the paper's leading-order formulas.

Reference: ``fd_best`` = central differences at the best step, chosen per entry WITHOUT
looking at any other method: the step of the sweep whose estimate is closest to both of its
neighbours (the bottom of the truncation / round-off valley). ``rel_err_vs_fd`` is
``|g - fd_best| / |fd_best|`` per entry; ``rel_err_vs_implicit`` likewise against
``implicit``.

Cost: seconds of one call of the compiled kernel (all 16 derivatives and the 4 values at
once) after compilation (median of up to 3 calls for calls under 1 s, else one call),
compile time (``jit(...).lower(...).compile()``, one per kernel: all designs, cases, period
counts, steps and tolerances are traced and share it; ``fd`` is 2k+1 = 9 calls of the
``implicit`` kernel and has no kernel of its own), and memory: XLA's
``memory_analysis().temp_size_in_bytes`` of that compiled kernel (scratch buffers,
checkpoints included; not the process RSS).

Usage::

    python benchmarks/gradients.py              # full run (~5 min on 2 cores)
    python benchmarks/gradients.py --quick      # smoke test (Dopri8 only, no stiff corner)
    python benchmarks/gradients.py --json FILE  # write the results to FILE
    python benchmarks/gradients.py --report-only results/gradients.json  # redraw only

Writes ``benchmarks/results/gradients.json`` (quick: ``gradients_quick.json``), the plots
``benchmarks/results/gradients_*.png`` (if matplotlib is installed) and the tables between
the markers of ``benchmarks/GRADIENTS.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import jaxswim as js  # noqa: I001  (switches JAX to float64 before jax is used)
import diffrax
import jax
import jax.numpy as jnp

from jaxswim._gradients import METRICS, gradient_function

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
DOC = HERE / "GRADIENTS.md"
BEGIN, END = "<!-- gradients:begin -->", "<!-- gradients:end -->"

GAMMA = 3.0
PARAMS = ("omega", "alpha", "delta", "epsilon")
N_NODES = 26  # resolves epsilon up to 1.6, so FD steps around epsilon = 1 stay resolved
MAX_STEPS = 500_000
FD_STEPS = tuple(10.0 ** -k for k in range(2, 11))  # 1e-2 .. 1e-10 relative
TOL = dict(rtol=1e-10, atol=1e-12)  # time-domain tolerances (stiff corner: see STIFF_TOL)
STIFF_TOL = {"kvaerno5": dict(rtol=1e-8, atol=1e-10), "dopri8": dict(rtol=1e-10, atol=1e-12)}
NAIVE_PERIODS_TABLE = 20  # periods from rest for the 'naive' rows of the main table
NAIVE_PERIODS_TABLE_STIFF = 2

DESIGNS = [  # name, case, omega, alpha, delta, epsilon
    dict(name="i-mid", case="i", omega=0.5, alpha=10.0, delta=2.0, epsilon=0.4),
    dict(name="i-eps0.05", case="i", omega=0.5, alpha=10.0, delta=2.0, epsilon=0.05),
    dict(name="i-eps1", case="i", omega=0.5, alpha=10.0, delta=2.0, epsilon=1.0),
    dict(name="i-slow", case="i", omega=2.0, alpha=1.0, delta=2.0, epsilon=0.4),
    dict(name="ii-eps1", case="ii", omega=1.0, alpha=5.0, delta=1.5, epsilon=1.0),
    dict(name="iii-mid", case="iii", omega=1.0, alpha=5.0, delta=1.5, epsilon=0.4),
    dict(name="stiff", case="i", omega=5e-5, alpha=1.9e-3, delta=2.15, epsilon=0.4),
]
EPS_SWEEP = (0.025, 0.05, 0.1, 0.2, 0.4, 0.8)  # on i-mid
NAIVE_SWEEP = {"i-mid": (2, 5, 10, 20, 40, 80), "i-slow": (2, 5, 10, 20, 40, 80, 160),
               "iii-mid": (2, 5, 10, 20, 40), "stiff": (1, 2, 3)}
NAIVE_STIFF_TOL = dict(rtol=1e-8, atol=1e-10)


def pvec(d, eps=None):
    return np.array([d["omega"], d["alpha"], d["delta"], GAMMA,
                     d["epsilon"] if eps is None else eps])


def is_stiff(d):
    return d["name"] == "stiff"


# --------------------------------------------------------------------------- kernels
class Kernel:
    """One compiled gradient kernel, its compile time and memory."""

    def __init__(self, method, solver="kvaerno5", **tol):
        self.method, self.solver = method, solver
        self.fn = gradient_function(method, PARAMS, solver=solver, n_nodes=N_NODES,
                                    max_steps=MAX_STEPS, **(tol or TOL))
        p = pvec(DESIGNS[0])
        t0 = time.perf_counter()
        if method == "fd":  # 2k+1 calls of the implicit kernel: warm its jit cache instead
            self.fn(0, p)
            self.compile_s = time.perf_counter() - t0
            self.compiled = None
            mem = self.fn.lower(0, p).compile().memory_analysis()
        else:
            self.compiled = self.fn.lower(0, p).compile()
            self.compile_s = time.perf_counter() - t0
            mem = self.compiled.memory_analysis()
        self.temp_bytes = None if mem is None else int(mem.temp_size_in_bytes)

    def __call__(self, d, *, eps=None, periods=20.0, fd_step=1e-5, rtol=None, atol=None,
                 time_it=True):
        case_id = js.CASES.index(d["case"])
        if self.compiled is None:
            call = lambda: self.fn(case_id, pvec(d, eps), periods, fd_step)  # noqa: E731
        else:
            args = list(self.fn._args(case_id, pvec(d, eps), periods, fd_step))
            if rtol is not None:
                args[4], args[5] = jnp.asarray(rtol), jnp.asarray(atol)
            call = lambda: self.compiled(*args)  # noqa: E731
        times = []
        for _ in range(3 if time_it else 1):
            t0 = time.perf_counter()
            vals, jac, ok, steps = call()
            jac.block_until_ready()
            times.append(time.perf_counter() - t0)
            if times[0] > 1.0:
                break
        return dict(values=np.asarray(vals), jac=np.asarray(jac), ok=bool(ok),
                    steps=int(steps), seconds=statistics.median(times))


def closed_form_jacobian(d, eps=None):
    """eps^2 d(closed form)/d(omega, alpha, delta) and d/d eps = 2 eps (closed form)."""
    eps = d["epsilon"] if eps is None else eps
    fs = [js.closed_form.speed, js.closed_form.displacement, js.closed_form.power,
          js.closed_form.efficiency]
    q = jnp.array([d["omega"], d["alpha"], d["delta"]])
    jac, vals = [], []
    for f in fs:
        g = np.asarray(jax.grad(lambda q, f=f: f(q[0], q[1], q[2], GAMMA))(q))
        v = float(f(q[0], q[1], q[2], GAMMA))
        jac.append(np.concatenate([eps**2 * g, [2 * eps * v]]))
        vals.append(eps**2 * v)
    return np.array(vals), np.array(jac)


def best_fd(sweep):
    """Per entry, the step of the sweep closest to both neighbours; sweep (k, 4, 4)."""
    s = np.asarray(sweep)
    prev, cur, nxt = s[:-2], s[1:-1], s[2:]
    spread = np.maximum(np.abs(cur - prev), np.abs(cur - nxt))
    k = np.argmin(spread, axis=0) + 1  # (4, 4)
    best = np.take_along_axis(s, k[None], axis=0)[0]
    return best, np.asarray(FD_STEPS)[k]


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-300)


def row_rel(a, b):
    """Max over entries of |a - b| relative to each metric's largest |b| (rows = metrics)."""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b) / np.max(np.abs(b), axis=1, keepdims=True)))


# --------------------------------------------------------------------------- run
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, default=None, help="results file")
    ap.add_argument("--quick", action="store_true", help="small smoke test")
    ap.add_argument("--report-only", type=Path, default=None, metavar="JSON",
                    help="redraw the plots and GRADIENTS.md tables from a results file")
    args = ap.parse_args(argv)
    if args.report_only is not None:
        data = json.loads(args.report_only.read_text())
        write_doc(data, make_plots(data))
        return data
    quick = args.quick
    out_json = args.json or RESULTS / ("gradients_quick.json" if quick else "gradients.json")
    t_start = time.perf_counter()
    load = list(os.getloadavg())

    designs = [d for d in DESIGNS if not quick or d["name"] in ("i-mid", "iii-mid")]
    solvers = ("dopri8",) if quick else ("kvaerno5", "dopri8")

    print("compiling kernels ...", flush=True)
    kernels = {"implicit": Kernel("implicit"), "fd": Kernel("fd")}
    for s in solvers:
        kernels[f"reverse/{s}"] = Kernel("reverse", s)
        kernels[f"forward/{s}"] = Kernel("forward", s)
    naive = Kernel("naive", "dopri8")  # shares the reverse/dopri8 program
    kernel_info = {k: dict(compile_seconds=v.compile_s, temp_bytes=v.temp_bytes)
                   for k, v in kernels.items()}
    kernel_info["fd"]["note"] = "9 calls of the implicit kernel; 'compile' = its jit warm-up"
    kernel_info["naive/dopri8"] = dict(compile_seconds=naive.compile_s,
                                       temp_bytes=naive.temp_bytes,
                                       note="same program as reverse/dopri8")
    for k, v in kernel_info.items():
        print(f"  {k:18s} compile {v['compile_seconds']:6.1f} s  temp {v['temp_bytes']} B")

    rows, summary, fd_sweeps, results = [], [], {}, {}
    for d in designs:
        name, stiff = d["name"], is_stiff(d)
        print(f"design {name} ...", flush=True)
        res = {"implicit": kernels["implicit"](d)}
        sweep = [kernels["fd"](d, fd_step=h, time_it=(h == 1e-5)) for h in FD_STEPS]
        fd_jac = np.stack([r["jac"] for r in sweep])
        best, best_h = best_fd(fd_jac)
        res["fd_best"] = dict(values=sweep[0]["values"], jac=best,
                              ok=all(r["ok"] for r in sweep),
                              seconds=sweep[FD_STEPS.index(1e-5)]["seconds"], steps=0)
        res["fd(1e-5)"] = sweep[FD_STEPS.index(1e-5)]
        fd_sweeps[name] = dict(
            steps=list(FD_STEPS),
            max_rel_err_vs_implicit=[row_rel(j, res["implicit"]["jac"]) for j in fd_jac],
            median_rel_err_vs_implicit=[float(np.median(rel(j, res["implicit"]["jac"])))
                                        for j in fd_jac],
            best_step=best_h.tolist())
        for s in solvers:
            tol = STIFF_TOL[s] if stiff else TOL
            for m in ("reverse", "forward"):
                r = kernels[f"{m}/{s}"](d, **tol)
                r["tol"] = tol
                res[f"{m}/{s}"] = r
        N = NAIVE_PERIODS_TABLE_STIFF if stiff else NAIVE_PERIODS_TABLE
        ntol = NAIVE_STIFF_TOL if stiff else TOL
        r = naive(d, periods=float(N), **ntol)
        r["periods"], r["tol"] = N, ntol
        res[f"naive({N})/dopri8"] = r
        if d["case"] == "i":
            vals, jac = closed_form_jacobian(d)
            res["closed_form"] = dict(values=vals, jac=jac, ok=True, seconds=None, steps=0)
        results[name] = res
        ref, imp = res["fd_best"]["jac"], res["implicit"]["jac"]
        for meth, r in res.items():
            e_fd, e_imp = rel(r["jac"], ref), rel(r["jac"], imp)
            for i, obj in enumerate(METRICS):
                for j, par in enumerate(PARAMS):
                    rows.append(dict(design=name, case=d["case"], stiff=stiff, method=meth,
                                     objective=obj, parameter=par, value=float(r["jac"][i, j]),
                                     rel_err_vs_fd=float(e_fd[i, j]),
                                     rel_err_vs_implicit=float(e_imp[i, j]),
                                     seconds=r["seconds"]))
            kern = meth.split("(")[0] if not meth.startswith("naive") else "naive/dopri8"
            kern = {"fd_best": "fd"}.get(kern, kern)
            summary.append(dict(
                design=name, method=meth, ok=r["ok"], seconds=r["seconds"],
                steps=r.get("steps", 0), tol=r.get("tol"),
                max_rel_err_vs_fd=float(np.max(e_fd)), row_rel_err_vs_fd=row_rel(r["jac"], ref),
                row_rel_err_vs_implicit=row_rel(r["jac"], imp),
                value_rel_err_V=float(rel(r["values"][0], res["implicit"]["values"][0])),
                compile_seconds=kernel_info.get(kern, {}).get("compile_seconds"),
                temp_bytes=kernel_info.get(kern, {}).get("temp_bytes")))
            last = summary[-1]
            print(f"  {meth:18s} ok={r['ok']!s:5s} row err vs fd {last['row_rel_err_vs_fd']:.2e}"
                  f" vs implicit {last['row_rel_err_vs_implicit']:.2e}"
                  + (f"  {r['seconds']:.3f} s" if r["seconds"] is not None else ""), flush=True)

    # ---- epsilon -> 0: every method approaches the closed form at rate eps^2
    print("epsilon sweep ...", flush=True)
    base = DESIGNS[0]
    _, lo = closed_form_jacobian(base, 1.0)  # eps = 1: the coefficient of eps^2 (3 params)
    lo = lo[:, :3]
    eps_methods = {"implicit": dict(k=kernels["implicit"]), "fd(1e-5)": dict(k=kernels["fd"]),
                   "reverse/dopri8": dict(k=kernels["reverse/dopri8"]),
                   "forward/dopri8": dict(k=kernels["forward/dopri8"]),
                   "naive(40)/dopri8": dict(k=naive, periods=40.0)}
    eps_sweep = dict(epsilon=list(EPS_SWEEP), design=base["name"], gap={})
    for meth, spec in eps_methods.items():
        gaps = []
        for e in EPS_SWEEP:
            r = spec["k"](base, eps=e, periods=spec.get("periods", 20.0), time_it=False)
            gaps.append(row_rel(r["jac"][:, :3] / e**2, lo))
        slope = float(np.polyfit(np.log(EPS_SWEEP), np.log(gaps), 1)[0])
        eps_sweep["gap"][meth] = dict(gap=gaps, fitted_rate=slope)
        print(f"  {meth:18s} gap {gaps[0]:.2e} .. {gaps[-1]:.2e}, rate {slope:.2f}")

    # ---- naive: error against the number of periods from rest
    print("naive sweep ...", flush=True)
    naive_sweep = {}
    for name, Ns in NAIVE_SWEEP.items():
        d = next((x for x in designs if x["name"] == name), None)
        if d is None:
            continue
        imp = results[name]["implicit"]
        ntol = NAIVE_STIFF_TOL if is_stiff(d) else TOL
        entry = dict(periods=list(Ns), tol=ntol, grad_row_rel_err=[], value_rel_err_V=[],
                     seconds=[])
        for N in Ns:
            table = results[name].get(f"naive({N})/dopri8")
            r = table if table is not None else naive(d, periods=float(N), time_it=False,
                                                       **ntol)
            entry["grad_row_rel_err"].append(row_rel(r["jac"], imp["jac"]))
            entry["value_rel_err_V"].append(float(rel(r["values"][0], imp["values"][0])))
            entry["seconds"].append(r["seconds"])
        naive_sweep[name] = entry
        print(f"  {name:10s} " + " ".join(f"N={N}:{e:.1e}" for N, e in
                                          zip(Ns, entry["grad_row_rel_err"])), flush=True)

    total = time.perf_counter() - t_start
    meta = dict(machine=f"{os.cpu_count()} CPU cores ({platform.machine()}), "
                        f"{platform.platform()}",
                jax=jax.__version__, diffrax=diffrax.__version__, backend=jax.default_backend(),
                load_average_at_start=load, total_seconds=total, quick=quick,
                params=list(PARAMS), gamma=GAMMA, n_nodes=N_NODES, fd_steps=list(FD_STEPS),
                tol=TOL, stiff_tol=STIFF_TOL, naive_stiff_tol=NAIVE_STIFF_TOL,
                reference="fd_best: central differences of the collocation metrics at the "
                          "per-entry step closest to both neighbours in the 1e-2..1e-10 sweep",
                memory="XLA memory_analysis().temp_size_in_bytes of the compiled kernel",
                seconds="one call of the compiled kernel (all 16 derivatives), after compile")
    data = dict(meta=meta, designs=designs, kernels=kernel_info, rows=rows, summary=summary,
                fd_sweep=fd_sweeps, epsilon_sweep=eps_sweep, naive_sweep=naive_sweep)
    out_json.parent.mkdir(parents=True, exist_ok=True)
    out_json.write_text(json.dumps(finite_or_null(data), indent=1, default=float))
    print(f"wrote {out_json} ({total:.0f} s total)")
    if not quick:
        plots = make_plots(data)
        write_doc(data, plots)
    return data


# --------------------------------------------------------------------------- report
def make_plots(data):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plots")
        return []
    files = []
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, s in data["fd_sweep"].items():
        ax.loglog(s["steps"], np.asarray(s["max_rel_err_vs_implicit"], dtype=float), "o-",
                  label=name)
    ax.set_xlabel("relative FD step h")
    ax.set_ylabel("max error of central FD vs implicit\n(relative to each metric's largest)")
    ax.invert_xaxis()
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("central differences: truncation (h^2) vs round-off (1/h)")
    fig.tight_layout()
    files.append(RESULTS / "gradients_fd_steps.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    cap = 1e3  # non-finite or larger errors are drawn as crosses at the cap
    for name, s in data["naive_sweep"].items():
        e = np.asarray(s["grad_row_rel_err"], dtype=float)
        bad = ~np.isfinite(e) | (e > cap)
        line, = ax.semilogy(s["periods"], np.where(bad, np.nan, np.maximum(e, 1e-17)), "o-",
                            label=name)
        if bad.any():
            ax.semilogy(np.asarray(s["periods"])[bad], np.full(bad.sum(), cap), "x", ms=10,
                        color=line.get_color(), label=f"{name}: NaN or > {cap:g}")
    ax.set_ylim(1e-13, 3 * cap)
    ax.set_xlabel("periods integrated from rest")
    ax.set_ylabel("max gradient error vs implicit")
    ax.set_xscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("naive reverse mode: the transient left after N periods")
    fig.tight_layout()
    files.append(RESULTS / "gradients_naive_periods.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    eps = np.asarray(data["epsilon_sweep"]["epsilon"])
    for meth, s in data["epsilon_sweep"]["gap"].items():
        ax.loglog(eps, s["gap"], "o-", label=f"{meth} (rate {s['fitted_rate']:.2f})")
    g0 = list(data["epsilon_sweep"]["gap"].values())[0]["gap"]
    ax.loglog(eps, g0[2] * (eps / eps[2]) ** 2, "k--", lw=0.8, label="eps^2")
    ax.set_xlabel("epsilon")
    ax.set_ylabel("gap of d(metric/eps^2)/d(omega, alpha, delta)\nto the closed form")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("leading order is the eps -> 0 limit (design i-mid)")
    fig.tight_layout()
    files.append(RESULTS / "gradients_epsilon_limit.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def finite_or_null(obj):
    """Strict JSON: NaN / inf (e.g. a diverged derivative) become null."""
    if isinstance(obj, dict):
        return {k: finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_null(v) for v in obj]
    if isinstance(obj, (float, np.floating)) and not np.isfinite(obj):
        return None
    return obj


def _fmt(x, f="{:.2e}"):
    if x is None:
        return "-"
    return f.format(x) if np.isfinite(x) else "NaN"


def _err(x, f="{:.2e}"):
    """An error field: null in the JSON means non-finite."""
    return "NaN" if x is None else _fmt(x, f)


def tables(data):
    lines = ["| design | method | ok | max rel. err vs fd_best | row-rel. err vs fd_best | "
             "row-rel. err vs implicit | V rel. err | seconds | diffrax steps |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for s in data["summary"]:
        lines.append(f"| {s['design']} | {s['method']} | {'yes' if s['ok'] else 'NO'} | "
                     f"{_err(s['max_rel_err_vs_fd'])} | {_err(s['row_rel_err_vs_fd'])} | "
                     f"{_err(s['row_rel_err_vs_implicit'])} | {_err(s['value_rel_err_V'])} | "
                     f"{_fmt(s['seconds'], '{:.3g}')} | {s['steps'] or '-'} |")
    lines += ["", "| kernel | compile (s) | XLA temp memory (bytes) | note |",
              "|---|---:|---:|---|"]
    for k, v in data["kernels"].items():
        lines.append(f"| {k} | {v['compile_seconds']:.1f} | {v['temp_bytes']:,} | "
                     f"{v.get('note', '')} |")
    lines += ["", "| epsilon sweep (i-mid): method | " + " | ".join(
        f"eps={e}" for e in data["epsilon_sweep"]["epsilon"]) + " | fitted rate |",
        "|---|" + "---:|" * (len(data["epsilon_sweep"]["epsilon"]) + 1)]
    for m, s in data["epsilon_sweep"]["gap"].items():
        lines.append(f"| {m} | " + " | ".join(_err(g) for g in s["gap"])
                     + f" | {s['fitted_rate']:.2f} |")
    lines += ["", "| naive: design (tol) | periods -> max gradient error vs implicit |",
              "|---|---|"]
    for name, s in data["naive_sweep"].items():
        lines.append(f"| {name} (rtol {s['tol']['rtol']:g}) | " + ", ".join(
            f"{N}: {_err(e, '{:.1e}')}" for N, e in zip(s["periods"], s["grad_row_rel_err"]))
            + " |")
    lines += ["", "| FD step sweep: design | " + " | ".join(f"{h:.0e}" for h in FD_STEPS)
              + " |", "|---|" + "---:|" * len(FD_STEPS)]
    for name, s in data["fd_sweep"].items():
        lines.append(f"| {name} | " + " | ".join(_err(e, "{:.1e}")
                                                 for e in s["max_rel_err_vs_implicit"]) + " |")
    m = data["meta"]
    lines += ["", f"Machine: {m['machine']}, jax {m['jax']}, diffrax {m['diffrax']} on "
                  f"{m['backend']}; load average at start {m['load_average_at_start']}; "
                  f"total run {m['total_seconds']:.0f} s."]
    return "\n".join(lines)


def write_doc(data, plots):
    from _common import replace_section

    body = tables(data)
    if plots:
        body += "\n\n" + "\n".join(f"![{p.stem}](results/{p.name})" for p in plots)
    replace_section(DOC, BEGIN, END, body, default="# Gradients\n")


if __name__ == "__main__":
    main(sys.argv[1:])
