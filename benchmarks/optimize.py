"""Design optimisation benchmark: jaxswim.optimize against scipy on Table I, case (i).

Problems (leading order, gamma = 3, all in log-parameters, same bounds as jaxswim's defaults):

- ``V``: maximise V over (omega, alpha, delta);
- ``X``: maximise X over (omega, delta) at alpha = 10.88;
- ``eta``: maximise eta over (omega, alpha, delta) (optimum at the lower bound of omega).

Methods, all from the same start (omega, alpha, delta) = (1, 1, 1):

- jaxswim ``optimize`` with one start (``start=``) and with its default 8 random starts;
  timed warm (after a first, compiling call, whose time is reported separately);
- scipy ``minimize(method='Nelder-Mead')`` (xatol 1e-10, fatol 1e-15, bounds);
- scipy ``minimize(method='L-BFGS-B')`` with finite-difference gradients (ftol 1e-15,
  gtol 1e-10), on the same jitted closed-form objective ``-log f``.

Errors are relative to a reference optimum (jaxswim, 3 starts, gtol = 1e-12). Writes
``results/optimize.json`` and prints a markdown table.

Second part, ``optimize(method='lbfgs')`` against ``optimize(method='newton')`` (projected
Newton on the exact Hessian) on the nine Table I problems (cases i, ii, iii: V; X at
alpha = alpha_v; eta), leading order, 8 random starts (seed 0) each, and on case (i)'s V at
epsilon = 0.3 with the full model: iterations and evaluations of the returned start, the
median warm wall time of 5 calls, the first (compiling) call, the final projected gradient
``|d log f / d log p|``, the status, and the relative difference of the two optima. Writes
``results/optimize_methods.json``.

    python benchmarks/optimize.py            # both parts
    python benchmarks/optimize.py methods    # the L-BFGS / Newton comparison only
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import scipy
from scipy.optimize import minimize

import jaxswim as js

cf = js.closed_form
HERE = os.path.dirname(os.path.abspath(__file__))
PROBLEMS = {
    "V": dict(objective="V", fix={}, f=cf.speed),
    "X": dict(objective="X", fix={"alpha": 10.88}, f=cf.displacement),
    "eta": dict(objective="eta", fix={}, f=cf.efficiency),
}
PARAMS = ("omega", "alpha", "delta")
START = dict(omega=1.0, alpha=1.0, delta=1.0)


def scipy_problem(spec):
    free = [p for p in PARAMS if p not in spec["fix"]]
    f = spec["f"]

    @jax.jit
    def neg_log(x):
        p = dict(spec["fix"])
        for name, xi in zip(free, x):
            p[name] = jnp.exp(xi)
        return -jnp.log(f(p["omega"], p["alpha"], p["delta"], 3.0))

    count = [0]

    def fun(x):
        count[0] += 1
        return float(neg_log(jnp.asarray(x)))

    bounds = [tuple(np.log(js._optimize.DEFAULT_BOUNDS[p])) for p in free]
    x0 = np.log([START[p] for p in free])
    fun(x0)  # compile
    return free, fun, count, bounds, x0


def rel_err(got, ref):
    return max(abs(got[k] / ref[k] - 1) for k in ref)


def machine():
    return dict(platform=platform.platform(), processor=platform.processor(),
                cpus=os.cpu_count(), jax=jax.__version__, scipy=scipy.__version__,
                backend=jax.default_backend())


def methods():
    """L-BFGS against projected Newton on the Table I problems (and one full-model one)."""
    problems, first = [], {}
    for case in ("i", "ii", "iii"):
        t0 = time.perf_counter()
        alpha_v = js.optimize("V", case).alpha
        # the first call compiles L-BFGS (leading order) for all problems below
        first.setdefault(("lbfgs", "leading-order"), time.perf_counter() - t0)
        problems += [(case, "V", {}, {}), (case, "X", {"alpha": alpha_v}, {}),
                     (case, "eta", {}, {})]
    problems.append(("i", "V", {}, dict(model="full", epsilon=0.3)))
    rows = []
    for case, obj, fix, extra in problems:
        kw = dict(fix=fix, throw=False, **extra)
        row = dict(case=case, objective=obj, fix=fix, model=extra.get("model", "leading-order"),
                   epsilon=extra.get("epsilon"))
        res = {}
        for method in ("lbfgs", "newton"):
            key = (method, row["model"])
            t0 = time.perf_counter()
            r = js.optimize(obj, case, method=method, **kw)
            if key not in first:
                first[key] = time.perf_counter() - t0
            times = []
            for _ in range(5):
                t0 = time.perf_counter()
                r = js.optimize(obj, case, method=method, **kw)
                times.append(time.perf_counter() - t0)
            res[method] = r
            row[method] = dict(iterations=r.iterations, evaluations=r.evaluations,
                               evaluations_all_starts=int(np.sum(r.starts["evaluations"])),
                               median_seconds=statistics.median(times), grad_norm=r.grad_norm,
                               status=r.status, value=r.value, design=r.design,
                               at_bound=r.at_bound)
        row["design_rel_diff"] = max(abs(res["newton"].design[k] / res["lbfgs"].design[k] - 1)
                                     for k in res["lbfgs"].design)
        row["value_rel_diff"] = abs(res["newton"].value / res["lbfgs"].value - 1)
        rows.append(row)
        print(f"{case:>3} {obj:<4} {row['model']:<13} " + "  ".join(
            f"{m}: it {row[m]['iterations']:>3} ev {row[m]['evaluations']:>3} "
            f"{1e3 * row[m]['median_seconds']:7.1f} ms |g| {row[m]['grad_norm']:.1e} "
            f"{row[m]['status']}" for m in ("lbfgs", "newton"))
            + f"  diff {row['design_rel_diff']:.1e}", flush=True)
    out = dict(machine=machine(), rows=rows,
               first_call_seconds={f"{m} ({mod})": s for (m, mod), s in first.items()})
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "optimize_methods.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=2, default=float)
    lines = ["| case | objective | model | iterations L-BFGS / Newton | evaluations (best "
             "start) | warm time [ms], median of 5 | final gradient L-BFGS / Newton | status "
             "L-BFGS / Newton | optima rel. diff. |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        a, b = r["lbfgs"], r["newton"]
        model = r["model"] + (f", eps {r['epsilon']:g}" if r["epsilon"] else "")
        lines.append(f"| {r['case']} | {r['objective']} | {model} | {a['iterations']} / "
                     f"{b['iterations']} | {a['evaluations']} / {b['evaluations']} | "
                     f"{1e3 * a['median_seconds']:.1f} / {1e3 * b['median_seconds']:.1f} | "
                     f"{a['grad_norm']:.1e} / {b['grad_norm']:.1e} | {a['status']} / "
                     f"{b['status']} | {r['design_rel_diff']:.1e} |")
    print("\n".join(lines))
    print("first-call (compiling) seconds:", json.dumps(out["first_call_seconds"]))
    print(f"wrote {path}")


def main():
    out = dict(machine=machine(), problems={})
    rows = []
    for name, spec in PROBLEMS.items():
        # (3 starts: a batch size of its own, so the timed calls below compile afresh)
        ref = js.optimize(spec["objective"], "i", fix=spec["fix"], gtol=1e-12, n_starts=3,
                          throw=False)
        free = [p for p in PARAMS if p not in spec["fix"]]
        ref_p = {p: getattr(ref, p) for p in free}
        ref_v = ref.value
        res = dict(reference=dict(ref_p, value=ref_v, at_bound=ref.at_bound), methods={})

        def record(method, seconds, evals, p, value, ok, extra=None):
            r = dict(seconds=seconds, evaluations=int(evals), params=p, value=value,
                     param_rel_err=rel_err(p, ref_p), value_rel_err=abs(value / ref_v - 1),
                     success=bool(ok))
            r.update(extra or {})
            res["methods"][method] = r
            rows.append((name, method, r))

        # jaxswim: compile once (first call), then time warm calls
        for label, kw in (("jaxswim optimize, 1 start", dict(start=dict(START))),
                          ("jaxswim optimize, 8 starts", dict(n_starts=8))):
            kw = {**kw, "fix": spec["fix"], "throw": False}
            t0 = time.perf_counter()
            js.optimize(spec["objective"], "i", **kw)
            first = time.perf_counter() - t0
            reps = 5
            t0 = time.perf_counter()
            for _ in range(reps):
                r = js.optimize(spec["objective"], "i", **kw)
            sec = (time.perf_counter() - t0) / reps
            evals = int(np.sum(r.starts["evaluations"]))
            record(label, sec, evals, {p: getattr(r, p) for p in free}, r.value, r.converged,
                   dict(first_call_seconds=first, iterations=r.iterations,
                        grad_norm=r.grad_norm, at_bound=r.at_bound,
                        note="evaluations = value+gradient evaluations, all starts"))

        for method, opts in (("Nelder-Mead", dict(xatol=1e-10, fatol=1e-15, maxfev=20000,
                                                  maxiter=20000)),
                             ("L-BFGS-B", dict(ftol=1e-15, gtol=1e-10, maxfun=20000))):
            free_, fun, count, bounds, x0 = scipy_problem(spec)
            reps = 3
            t0 = time.perf_counter()
            for _ in range(reps):
                count[0] = 0
                sr = minimize(fun, x0, method=method, bounds=bounds, options=opts)
            sec = (time.perf_counter() - t0) / reps
            p = {k: float(np.exp(v)) for k, v in zip(free_, sr.x)}
            label = f"scipy {method}" + (" (FD gradients)" if method == "L-BFGS-B" else "")
            record(label, sec, count[0], p, float(math.exp(-sr.fun)), sr.success,
                   dict(message=str(sr.message)))
        out["problems"][name] = res

    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "optimize.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=2, default=float)
    lines = ["| problem | method | time [ms] | objective evaluations | max rel. err. params |"
             " rel. err. value | converged |",
             "|---|---|---:|---:|---:|---:|---|"]
    for name, method, r in rows:
        lines.append(f"| {name} | {method} | {1e3 * r['seconds']:.1f} | {r['evaluations']} | "
                     f"{r['param_rel_err']:.1e} | {r['value_rel_err']:.1e} | "
                     f"{'yes' if r['success'] else 'no'} |")
    print("\n".join(lines))
    first = {n: {m: r["first_call_seconds"] for m, r in p["methods"].items()
                 if "first_call_seconds" in r} for n, p in out["problems"].items()}
    print("\nfirst-call (compiling) seconds of jaxswim:", json.dumps(first))
    print(f"wrote {path}")


if __name__ == "__main__":
    part = sys.argv[1] if len(sys.argv) > 1 else "all"
    if part not in ("all", "scipy", "methods"):
        sys.exit(f"usage: python benchmarks/optimize.py [all|scipy|methods]; got {part!r}")
    if part in ("all", "scipy"):
        main()
    if part in ("all", "methods"):
        methods()
