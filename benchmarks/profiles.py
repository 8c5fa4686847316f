"""Profile benchmark: exact gradients through the steady state against CMA-ES and random search.

The problem (issue 13): maximise the mean speed V of the N-link filament (``Sp = 3, Mn = 2,
delta = 10, kappa0 = 2, gamma = 3``; leading order by default, ``--model full --epsilon E``
for the nonlinear steady state) over its stiffness and magnetisation profiles: ``2N - 1``
log-ratios, the magnetic moment and the interior compliance held exactly, every ratio in
``[0.1, 10]``. All three methods start from the uniform filament and see the same feasible
set (the same exact projection, ``jaxswim._profiles.project``), for N = 8, 16, 32:

1. **jaxswim**: ``optimize_profiles`` (projected L-BFGS on the exact gradient), once for the
   wall time, once with ``history=True`` for the curve of its accepted values.
2. **CMA-ES** (``cma``, the reference implementation): start at the uniform filament,
   ``sigma0 = 1`` in the log-ratios (the box is ``[-2.30, 2.30]``; at N = 16, seed 1,
   sigma0 = 0.25 and 0.5 stopped at a lower local optimum, 0.5 % and 0.13 % below, and 1.0
   reached the gradient's optimum), cma's default population ``4 + 3 ln(2N - 1)``, cma's box
   handling plus the projection, ``--cma-seeds`` seeds (default 5), each until cma stops
   (``tolfun``/``tolfunhist`` 1e-12) or ``--budget`` evaluations. A population is evaluated
   as one vmapped call (wall time), and each member counts as one evaluation.
3. **random search**: log-uniform draws in the box, projected, ``--random`` of them (the
   floor).

**Counting.** A jaxswim iteration evaluates the value *and* the gradient. Its cost in value
evaluations, ``r``, is measured at each N: the median time of a jitted value-and-gradient
call over that of a jitted value call (single designs, 5 medians of 50 calls each). The
gradient method's evaluations are multiplied by ``r``.

**Targets** (issue 13): the evaluations jaxswim needs to come within ``1e-6`` (relative) of
its converged optimum ``f*``, against the evaluations CMA-ES needs to come within ``1e-3`` of
``f*``; at least 10x fewer at N = 16, and a gap that grows with N. Where a CMA-ES run never
gets within ``1e-3``, its count is the budget it used and the ratio is a lower bound. The
table also gives CMA-ES's evaluations to ``1e-6``, the gradient method's own accuracy.

Results: ``benchmarks/results/profiles.json``, a plot of the gap to ``f*`` against
evaluations at ``benchmarks/results/profiles.png`` and a markdown table on stdout.

Usage::

    python benchmarks/profiles.py          # the full run (about 10-15 minutes on 2 cores)
    python benchmarks/profiles.py --quick  # smoke test: N = 4, 6, one seed, small budgets
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as in chain.py: LU-bound timings

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import jaxswim  # noqa: E402,I001  (float64 first)
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from _common import source_info  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "profiles.json"
PLOT = HERE / "results" / "profiles.png"
DESIGN = dict(sp=3.0, mn=2.0, delta=10.0)
FREE = ("stiffness", "magnetisation")
RATIO = (0.1, 10.0)
SIGMA0 = 1.0
GRAD_TOL, CMA_TOL = 1e-6, 1e-3
_T0 = time.perf_counter()


def log(msg):
    print(f"[{time.perf_counter() - _T0:6.1f} s] {msg}", file=sys.stderr, flush=True)


def median_time(fn, *args, calls=50, repeats=5):
    jax.block_until_ready(fn(*args))
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(calls):
            jax.block_until_ready(fn(*args))
        out.append((time.perf_counter() - t) / calls)
    return statistics.median(out)


def first_within(evals, values, fstar, tol):
    """The first evaluation count at which ``(fstar - value) / fstar <= tol`` (None: never)."""
    gap = (fstar - np.asarray(values)) / abs(fstar)
    hit = np.flatnonzero(gap <= tol)
    return None if hit.size == 0 else float(np.asarray(evals)[hit[0]])


def run_n(n, args):
    from jaxswim._profiles import objective_fn, optimize_profiles, project

    kw = dict(free=FREE, fix=DESIGN, model=args.model, epsilon=args.epsilon)
    f, size, groups, _ = objective_fn("V", n, **kw)
    lo, hi = jnp.asarray(RATIO[0]), jnp.asarray(RATIO[1])
    feasible = jax.jit(jax.vmap(lambda y: f(project(y, groups, lo, hi))))
    vg = jax.jit(jax.value_and_grad(f))
    y = project(jnp.full(size, 0.01), groups, lo, hi)
    t_value = median_time(f, y)
    t_grad = median_time(vg, y)
    ratio = t_grad / t_value
    log(f"N = {n}: value {t_value * 1e3:.3f} ms, value and gradient {t_grad * 1e3:.3f} ms "
        f"(r = {ratio:.2f})")

    okw = dict(fix=DESIGN, model=args.model, epsilon=args.epsilon, bounds_ratio=RATIO,
               max_iterations=2000, throw=False)
    optimize_profiles("V", n, free=FREE, max_iterations=2, throw=False, fix=DESIGN,
                      model=args.model, epsilon=args.epsilon)  # compile
    t = time.perf_counter()
    res = optimize_profiles("V", n, free=FREE, **okw)
    grad_wall = time.perf_counter() - t
    hist = optimize_profiles("V", n, free=FREE, history=True, **okw).history
    g_evals = hist["evaluations"][:, 0].astype(float)
    g_vals = hist["value"][:, 0]
    fstar = res.value
    g_hit = first_within(g_evals, g_vals, fstar, GRAD_TOL)
    log(f"N = {n}: gradient V* = {fstar:.10g} ({res.status}, |g| {res.grad_norm:.1e}) after "
        f"{res.iterations} iterations, {res.evaluations} evaluations, {grad_wall:.2f} s; "
        f"within {GRAD_TOL:g} after {g_hit} evaluations")
    out = dict(links=n, variables=size, value_s=t_value, value_and_grad_s=t_grad,
               cost_ratio=ratio, uniform_V=res.uniform["V"],
               gradient=dict(V=fstar, gain=res.gain, status=res.status,
                             grad_norm=res.grad_norm, iterations=res.iterations,
                             evaluations=res.evaluations, wall_s=grad_wall,
                             evals_to_tol=g_hit,
                             cost_to_tol=None if g_hit is None else g_hit * ratio,
                             curve=dict(evaluations=(g_evals * ratio).tolist(),
                                        value=g_vals.tolist())),
               cma=[], random=None)

    import cma

    for seed in range(1, args.cma_seeds + 1):
        es = cma.CMAEvolutionStrategy(np.zeros(size), SIGMA0, {
            "bounds": [math.log(RATIO[0]), math.log(RATIO[1])], "seed": seed,
            "verbose": -9, "maxfevals": args.budget, "tolfun": 1e-12, "tolx": 1e-14})
        best, curve_e, curve_v = -math.inf, [], []
        t = time.perf_counter()
        while not es.stop():
            X = es.ask()
            v = np.asarray(feasible(jnp.asarray(np.array(X))))
            es.tell(X, list(-np.where(np.isfinite(v), v, -1e300)))
            best = max(best, float(np.max(v)))
            curve_e.append(es.countevals)
            curve_v.append(best)
        wall = time.perf_counter() - t
        hit = first_within(curve_e, curve_v, fstar, CMA_TOL)
        hit6 = first_within(curve_e, curve_v, fstar, GRAD_TOL)
        log(f"N = {n}: CMA-ES seed {seed}: best {best:.10g} ({(best / fstar - 1):+.2e} vs "
            f"jaxswim) after {es.countevals} evaluations, {wall:.1f} s; within {CMA_TOL:g} "
            f"after {hit}; stop {dict(es.stop())}")
        out["cma"].append(dict(seed=seed, best=best, evaluations=es.countevals, wall_s=wall,
                               popsize=es.popsize, evals_to_tol=hit, evals_to_grad_tol=hit6,
                               stop={k: str(v) for k, v in es.stop().items()},
                               curve=dict(evaluations=curve_e[::max(1, len(curve_e) // 400)],
                                          value=curve_v[::max(1, len(curve_v) // 400)])))

    rng = np.random.default_rng(0)
    best, curve_e, curve_v, done = -math.inf, [], [], 0
    t = time.perf_counter()
    while done < args.random:
        m = min(1000, args.random - done)
        Y = rng.uniform(math.log(RATIO[0]), math.log(RATIO[1]), (m, size))
        v = np.asarray(feasible(jnp.asarray(Y)))
        run_best = np.maximum.accumulate(np.where(np.isfinite(v), v, -np.inf))
        curve_e += list(done + np.arange(1, m + 1, max(1, m // 50)))
        curve_v += list(np.maximum(best, run_best[::max(1, m // 50)]))
        best = max(best, float(run_best[-1]))
        done += m
    out["random"] = dict(best=best, evaluations=done, wall_s=time.perf_counter() - t,
                         curve=dict(evaluations=[float(e) for e in curve_e],
                                    value=[float(v) for v in curve_v]))
    log(f"N = {n}: random search best {best:.6g} ({(best / fstar - 1):+.2e}) in {done}")

    hits = [c["evals_to_tol"] for c in out["cma"]]
    counts = [h if h is not None else float(c["evaluations"]) for h, c in zip(hits, out["cma"])]
    out["cma_evals_to_tol_median"] = statistics.median(counts)
    out["cma_all_reached"] = all(h is not None for h in hits)
    cost = out["gradient"]["cost_to_tol"]
    out["ratio"] = None if cost is None else out["cma_evals_to_tol_median"] / cost
    hits6 = [c["evals_to_grad_tol"] for c in out["cma"]]
    out["cma_evals_to_grad_tol_median"] = statistics.median(
        h if h is not None else float(c["evaluations"]) for h, c in zip(hits6, out["cma"]))
    out["cma_all_reached_grad_tol"] = all(h is not None for h in hits6)
    out["ratio_same_tol"] = (None if cost is None
                             else out["cma_evals_to_grad_tol_median"] / cost)
    return out


def table(r):
    lines = ["| N | variables | r (grad/value cost) | jaxswim: evals to 1e-6 (x r) | "
             "jaxswim wall [s] | CMA-ES: evals to 1e-3 (median) | CMA-ES wall [s] (median) | "
             "ratio | CMA-ES: evals to 1e-6 (median) | ratio at 1e-6 | "
             "CMA best / V* - 1 | random best / V* - 1 | gain over uniform |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n in r["per_N"].values():
        g = n["gradient"]
        cma_best = max(c["best"] for c in n["cma"])
        lb = "" if n["cma_all_reached"] else " (some never; lower bound)"
        lines.append(
            f"| {n['links']} | {n['variables']} | {n['cost_ratio']:.2f} | "
            f"{g['evals_to_tol']:.0f} ({g['cost_to_tol']:.0f}) | {g['wall_s']:.2f} | "
            f"{n['cma_evals_to_tol_median']:.0f}{lb} | "
            f"{statistics.median(c['wall_s'] for c in n['cma']):.1f} | "
            f"{n['ratio']:.1f}x{'+' if not n['cma_all_reached'] else ''} | "
            f"{n['cma_evals_to_grad_tol_median']:.0f}"
            f"{'' if n['cma_all_reached_grad_tol'] else ' (some never; lower bound)'} | "
            f"{n['ratio_same_tol']:.1f}x{'+' if not n['cma_all_reached_grad_tol'] else ''} | "
            f"{cma_best / g['V'] - 1:+.1e} | {n['random']['best'] / g['V'] - 1:+.1e} | "
            f"{g['gain']:.4f} |")
    return "\n".join(lines)


def plot(r, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per = list(r["per_N"].values())
    fig, axes = plt.subplots(1, len(per), figsize=(4.2 * len(per), 3.6), sharey=True)
    for ax, n in zip(np.atleast_1d(axes), per):
        fstar = n["gradient"]["V"]
        gap = lambda v: np.maximum((fstar - np.asarray(v)) / fstar, 1e-16)  # noqa: E731
        c = n["gradient"]["curve"]
        ax.loglog(c["evaluations"], gap(c["value"]), "k-", lw=2, label="jaxswim (gradients)")
        for i, cm in enumerate(n["cma"]):
            ax.loglog(cm["curve"]["evaluations"], gap(cm["curve"]["value"]), "C0-", lw=1,
                      alpha=0.8, label="CMA-ES" if i == 0 else None)
        rc = n["random"]["curve"]
        ax.loglog(rc["evaluations"], gap(rc["value"]), "C3--", lw=1, label="random search")
        ax.axhline(GRAD_TOL, color="0.6", lw=0.6, ls=":")
        ax.axhline(CMA_TOL, color="0.6", lw=0.6, ls=":")
        ax.set_title(f"N = {n['links']} ({n['variables']} variables)")
        ax.set_xlabel("model evaluations (value-equivalent)")
    np.atleast_1d(axes)[0].set_ylabel("(V* - best V) / V*")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle(f"Profile optimisation of the filament (Sp 3, Mn 2, delta 10, {r['model']})",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--links", default="8,16,32")
    ap.add_argument("--model", choices=("leading-order", "full"), default="leading-order")
    ap.add_argument("--epsilon", type=float, default=None)
    ap.add_argument("--cma-seeds", type=int, default=5)
    ap.add_argument("--budget", type=int, default=60000, help="CMA-ES evaluations at most")
    ap.add_argument("--random", type=int, default=20000, help="random-search evaluations")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args(argv)
    if args.quick:
        args.links, args.cma_seeds, args.budget, args.random = "4,6", 1, 3000, 2000
    r = dict(benchmark="profiles", model=args.model, epsilon=args.epsilon, design=DESIGN,
             free=FREE, bounds_ratio=RATIO, sigma0=SIGMA0, grad_tol=GRAD_TOL, cma_tol=CMA_TOL,
             budget=args.budget, random=args.random,
             machine=dict(cpu_count=os.cpu_count(), processor=platform.processor(),
                          openblas_num_threads=os.environ.get("OPENBLAS_NUM_THREADS"),
                          jax=jax.__version__, loadavg_start=os.getloadavg()),
             source=source_info(Path(jaxswim.__file__).parent), per_N={})
    import cma
    r["machine"]["cma"] = cma.__version__
    for n in (int(s) for s in args.links.split(",")):
        r["per_N"][str(n)] = run_n(n, args)
    r["machine"]["loadavg_end"] = os.getloadavg()
    print(table(r))
    if not args.quick:
        Path(args.out).write_text(json.dumps(r, indent=1) + "\n")
        print(f"wrote {args.out}")
        plot(r, PLOT)


if __name__ == "__main__":
    main()
