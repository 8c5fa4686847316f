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

    python benchmarks/optimize.py
"""

from __future__ import annotations

import json
import math
import os
import platform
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


def main():
    out = dict(machine=dict(platform=platform.platform(), processor=platform.processor(),
                            cpus=os.cpu_count(), jax=jax.__version__, scipy=scipy.__version__,
                            backend=jax.default_backend()), problems={})
    rows = []
    for name, spec in PROBLEMS.items():
        # (3 starts: a batch size of its own, so the timed calls below compile afresh)
        ref = js.optimize(spec["objective"], "i", fix=spec["fix"], gtol=1e-12, n_starts=3)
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
            kw = {**kw, "fix": spec["fix"]}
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
    main()
