"""Chain benchmark: the collocation engine on the N-link filament against time integration.

One run, on one fixed random set of filament designs (``Chain.filament``: Sp log-uniform in
[1, 10], Mn uniform in [0.5, 8], delta uniform in [3, 20], mh = 0, kappa0 = 2, gamma = 3,
epsilon = 0.3; numpy RNG with a fixed seed), for N = 1, 2, 4, 8, 16, 32, 64 links:

1. **jaxswim**: ``jax.jit(jax.vmap(steady_state(Chain.filament(N, ...), Collocation(n=10))))``
   over a batch whose size falls with N (so that each timing takes a few seconds): compile
   time (ahead-of-time ``lower().compile()``), then designs/s as the median of 3 repeats after
   a warm-up call. Also, at N = 16, the batch API ``steady_state_batch(Filament(16), ...)`` on
   the same designs.
2. **diffrax**: vmapped ``diffeqsolve`` of ``jaxswim.vector_field`` with Kvaerno5 and
   ``PIDController(rtol=1e-8, atol=1e-10)`` from rest over 30 periods; V is the mean of x'
   over the last period, ``(x(30 T) - x(29 T)) / T``. One timed call after an ahead-of-time
   compile, on the first few designs of the set.
3. **scipy**: a Python loop of ``solve_ivp`` (LSODA, same tolerances, 30 periods from rest),
   right-hand side and Jacobian from jitted ``jaxswim.vector_field`` / its ``jacfwd``
   turned into numpy (compiled before the clock starts).

For N >= 32 a peer is skipped when one design is predicted to take over 60 s; the prediction
(recorded, with the reason, in the output) scales the time of one design at the largest
measured N (for vmapped diffrax: the whole call's, an upper bound) by the power law of seconds
per design through the two largest measured N. A peer that runs but takes over 60 s per
design is kept and flagged.

Then, for each N: the peers' V against the engine's (relative difference; for designs whose
slowest mode has not decayed in 30 periods this is the transient, not an error of either
method), the ratios of rates, and the exponent of the engine's cost (1 / rate) against N,
a least-squares line in log-log over N = 8..64. Finally the paper's swimmer (N = 1, case 'i',
``steady_state_batch("i", omega, alpha, delta, 3.0, 0.4)``) on 4096 random designs (omega
log-uniform in [0.05, 5], alpha in [0.1, 100], delta in [0.3, 10]), median of 3.

Results go to ``benchmarks/results/chain.json`` (a plot of rate against N to
``benchmarks/results/chain_rates.png``) and a markdown table to stdout.

BLAS threads: the engine's LU factorisations (and diffrax's and scipy's linear solves) run in
OpenBLAS, through numpy/scipy and jaxlib's CPU LAPACK kernels. OpenBLAS's worker threads spin
while they wait, and on a 2-core machine shared with other jobs that made LU-bound timings
10-50x slower and erratic from one repeat to the next (N = 32, 16 designs: 2-12 s per call
with the default threading against a steady 0.26 s with one thread, measured alternately
under the same load). The benchmark therefore sets ``OPENBLAS_NUM_THREADS=1`` unless it is
already set; the value used is recorded (``machine.openblas_num_threads``). To measure
OpenBLAS's default threading, run it with ``OPENBLAS_NUM_THREADS=<cores>``.

``--paper-baseline DIR`` also times the paper's swimmer with the ``jaxswim`` package found in
``DIR`` (e.g. an older commit unpacked by ``git archive <commit> jaxswim | tar -x -C DIR``),
alternating fresh subprocesses of it and of this tree, so the two rates share the machine's
load.

Usage::

    python benchmarks/chain.py            # full run (about 7-10 minutes on 2 cores)
    python benchmarks/chain.py --quick    # smoke test: N <= 4, small batches, no files
"""

from __future__ import annotations

import os

# before numpy, scipy or jax load OpenBLAS (see the module docstring)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import jaxswim  # noqa: E402,I001  (switches JAX to float64 before jax is used)
import diffrax  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import jaxlib  # noqa: E402
import scipy  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from _common import source_info  # noqa: E402  (benchmarks/_common.py)

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "chain.json"
PLOT = HERE / "results" / "chain_rates.png"

SEED = 20050901  # Dreyfus et al., Nature 437, 862 (2005)
EPSILON, NODES, PERIODS = 0.3, 10, 30
RTOL, ATOL = 1e-8, 1e-10
PEER_LIMIT_S = 60.0  # skip a peer at N >= 32 when one design would take longer
BOX = dict(sp=(1.0, 10.0), mn=(0.5, 8.0), delta=(3.0, 20.0))
PAPER_BOX = dict(omega=(0.05, 5.0), alpha=(0.1, 100.0), delta=(0.3, 10.0))
PAPER_PREVIOUS = 2.4e4  # designs/s of the paper's swimmer on this machine before the chain model

FULL = dict(ns=(1, 2, 4, 8, 16, 32, 64),
            batch={1: 256, 2: 256, 4: 256, 8: 256, 16: 64, 32: 16, 64: 4},
            peers={1: 4, 2: 4, 4: 4, 8: 2, 16: 2, 32: 1, 64: 1},
            repeats=3, n_paper=4096, batch_api_n=16, fit_from=8)
QUICK = dict(ns=(1, 2, 4), batch={1: 64, 2: 64, 4: 32}, peers={1: 2, 2: 2, 4: 1},
             repeats=3, n_paper=512, batch_api_n=4, fit_from=1)

_T0 = time.perf_counter()


def log(msg: str) -> None:
    print(f"[{time.perf_counter() - _T0:6.1f} s] {msg}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- designs
def make_designs(n: int, seed: int = SEED) -> dict:
    """The benchmark box: ``sp, mn, delta`` arrays of ``n`` designs (the same for every N)."""
    rng = np.random.default_rng(seed)
    lo, hi = BOX["sp"]
    return dict(sp=np.exp(rng.uniform(np.log(lo), np.log(hi), n)),
                mn=rng.uniform(*BOX["mn"], n), delta=rng.uniform(*BOX["delta"], n))


def paper_designs(n: int, seed: int = SEED + 1) -> dict:
    rng = np.random.default_rng(seed)
    return {k: np.exp(rng.uniform(np.log(lo), np.log(hi), n)) for k, (lo, hi) in
            PAPER_BOX.items()}


def subset(d: dict, m: int) -> dict:
    return {k: v[:m] for k, v in d.items()}


def args_of(d: dict):
    return tuple(jnp.asarray(d[k]) for k in ("sp", "mn", "delta"))


def median_time(fn, repeats: int, cpu: list | None = None) -> tuple[float, list[float]]:
    """Median wall time of ``fn()`` (which must block until its result is ready); the
    process CPU time of each repeat (all threads) is appended to ``cpu`` if given."""
    times = []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
    return statistics.median(times), times


def aot(fn, *args) -> tuple:
    """Ahead-of-time compile ``jax.jit(fn)`` for ``args``: ``(compiled, seconds)``."""
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    return compiled, time.perf_counter() - t0


def chain(N, sp, mn, delta):
    return jaxswim.Chain.filament(N, sp, mn, delta, epsilon=EPSILON)


# --------------------------------------------------------------------------- 1. engine
def bench_engine(N: int, d: dict, repeats: int) -> dict:
    config = jaxswim.Collocation(n=NODES)

    def one(sp, mn, delta):
        ss = jaxswim.steady_state(chain(N, sp, mn, delta), config, throw=False)
        return ss.V, ss.status

    args = args_of(d)
    f, compile_s = aot(jax.vmap(one), *args)
    jax.block_until_ready(f(*args))  # warm-up
    cpu = []
    t, times = median_time(lambda: jax.block_until_ready(f(*args)), repeats, cpu)
    V, status = map(np.asarray, f(*args))
    n = V.size
    # best of the repeats and CPU time (both cores' threads summed) as noise indicators on
    # a shared machine: the load of other processes inflates wall times, not CPU time
    return dict(designs=n, seconds=t, times=times, designs_per_s=n / t,
                best_designs_per_s=n / min(times), cpu_seconds=cpu,
                designs_per_cpu_s=n / statistics.median(cpu), compile_s=compile_s,
                status_counts=np.bincount(status, minlength=3).tolist(), V=V)


def bench_solvers(N: int, d: dict, repeats: int) -> dict:
    """Newton's two linear solvers (``DenseSolve``, ``FourierSolve``) on the same designs, the
    calls alternated so that both see the same load; the default (``auto_solver``) is one."""
    fns, out = {}, {}
    for name, solver in (("dense", jaxswim.DenseSolve()), ("fourier", jaxswim.FourierSolve())):
        config = jaxswim.Collocation(n=NODES, solver=solver)

        def one(sp, mn, delta, config=config):
            ss = jaxswim.steady_state(chain(N, sp, mn, delta), config, throw=False)
            return ss.V, ss.status

        fns[name], _ = aot(jax.vmap(one), *args_of(d))
        jax.block_until_ready(fns[name](*args_of(d)))
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, f in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(f(*args_of(d)))
            times[k].append(time.perf_counter() - t0)
    V = {k: np.asarray(f(*args_of(d))[0]) for k, f in fns.items()}
    n = d["sp"].size
    for k in fns:
        out[k] = dict(times=times[k], designs_per_s=n / statistics.median(times[k]))
    out["fourier_over_dense"] = out["fourier"]["designs_per_s"] / out["dense"]["designs_per_s"]
    out["V_max_rel_diff"] = float(np.max(np.abs(V["fourier"] - V["dense"]) / np.abs(V["dense"])))
    out["default"] = type(jaxswim.Collocation().solver_for(N)).__name__
    return out


def bench_batch_api(N: int, d: dict, repeats: int) -> dict:
    """The user-facing batch API on the same designs (validation, padding, chunking)."""
    from jaxswim._design import Filament

    family = getattr(jaxswim, "Filament", Filament)
    n = d["sp"].size

    def call():
        return jaxswim.steady_state_batch(family(N), sp=d["sp"], mn=d["mn"], delta=d["delta"],
                                          epsilon=EPSILON, chunk=n)

    t0 = time.perf_counter()
    res = call()
    t_first = time.perf_counter() - t0
    t, times = median_time(call, repeats)
    return dict(N=N, designs=n, seconds=t, times=times, designs_per_s=n / t,
                first_call_s=t_first, compile_s=t_first - t,
                status_counts=np.bincount(res["status"], minlength=3).tolist(), V=res["V"])


# --------------------------------------------------------------------------- 2. diffrax
def _diffrax_one(N):
    T = 2 * math.pi  # omega = 1

    def one(sp, mn, delta):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(jaxswim.vector_field), diffrax.Kvaerno5(), 0.0, PERIODS * T,
            1e-3 * T, jnp.zeros(N + 5), args=chain(N, sp, mn, delta),
            saveat=diffrax.SaveAt(ts=jnp.array([(PERIODS - 1) * T, PERIODS * T])),
            stepsize_controller=diffrax.PIDController(rtol=RTOL, atol=ATOL),
            max_steps=2_000_000,  # the default 4096 is far too few (up to ~1e5 are taken)
            throw=False)
        V = (sol.ys[1, 0] - sol.ys[0, 0]) / T
        return (V, sol.stats["num_steps"], sol.stats["num_rejected_steps"],
                sol.result == diffrax.RESULTS.successful)

    return one


def bench_diffrax(N: int, d: dict) -> dict:
    args = args_of(d)
    f, compile_s = aot(jax.vmap(_diffrax_one(N)), *args)
    t0 = time.perf_counter()
    out = jax.block_until_ready(f(*args))
    t = time.perf_counter() - t0
    V, steps, rejected, ok = map(np.asarray, out)
    n = V.size
    return dict(designs=n, seconds=t, designs_per_s=n / t, compile_s=compile_s, vmapped=True,
                # under vmap every lane steps until the slowest one finishes
                steps=steps.tolist(), rejected_steps=rejected.tolist(),
                lane_efficiency=float(steps.mean() / steps.max()),
                all_successful=bool(ok.all()), V=V)


# --------------------------------------------------------------------------- 3. scipy
def bench_scipy(N: int, d: dict) -> dict:
    rhs_j = jax.jit(jaxswim.vector_field)
    jac_j = jax.jit(jax.jacfwd(jaxswim.vector_field, argnums=1))
    y0 = np.zeros(N + 5)
    T = 2 * math.pi
    n = d["sp"].size
    V, secs, nfev, njev = np.empty(n), np.empty(n), np.empty(n, int), np.empty(n, int)
    compile_s = None
    for i in range(n):
        ch = chain(N, d["sp"][i], d["mn"][i], d["delta"][i])

        def rhs(t, y, ch=ch):
            return np.asarray(rhs_j(t, y, ch))

        def jac(t, y, ch=ch):
            return np.asarray(jac_j(t, y, ch))

        t0 = time.perf_counter()
        rhs(0.0, y0), jac(0.0, y0)  # compiles on the first design (same shapes after)
        if compile_s is None:
            compile_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, PERIODS * T), y0, method="LSODA", rtol=RTOL, atol=ATOL,
                        jac=jac, t_eval=[(PERIODS - 1) * T, PERIODS * T])
        secs[i] = time.perf_counter() - t0
        assert sol.status == 0, sol.message
        V[i] = (sol.y[0, 1] - sol.y[0, 0]) / T
        nfev[i], njev[i] = sol.nfev, sol.njev
    t = float(secs.sum())
    return dict(designs=n, seconds=t, designs_per_s=n / t, method="LSODA (jac: jitted jacfwd)",
                compile_s=compile_s, seconds_per_design=secs.tolist(), nfev=nfev.tolist(),
                njev=njev.tolist(), V=V)


def predicted_seconds(rows: dict, N: int) -> float | None:
    """Seconds for one design at ``N``: the time of the whole call at the largest measured N
    (for vmapped diffrax, one design alone costs between the call's time / designs and the
    call's time; the upper end is taken, since a lane's cost is set by its own steps), scaled
    by the power law of seconds per design through the two largest measured N."""
    ns = sorted(k for k, v in rows.items() if v.get("designs_per_s"))
    if len(ns) < 2:
        return None
    (n1, n2) = ns[-2:]
    s1, s2 = 1 / rows[n1]["designs_per_s"], 1 / rows[n2]["designs_per_s"]
    p = math.log(s2 / s1) / math.log(n2 / n1)
    one = rows[n2]["seconds"] if rows[n2].get("vmapped") else s2
    return one * (N / n2) ** max(p, 0.0)


# --------------------------------------------------------------------------- 4. paper
def bench_paper(n: int, repeats: int) -> dict:
    d = paper_designs(n)

    def call():
        return jaxswim.steady_state_batch("i", d["omega"], d["alpha"], d["delta"], 3.0, 0.4)

    t0 = time.perf_counter()
    call()
    t_first = time.perf_counter() - t0
    cpu = []
    t, times = median_time(call, repeats, cpu)
    res = call()
    return dict(designs=n, seconds=t, times=times, designs_per_s=n / t,
                best_designs_per_s=n / min(times), cpu_seconds=cpu,
                designs_per_cpu_s=n / statistics.median(cpu),
                first_call_s=t_first, compile_s=t_first - t, previous_designs_per_s=PAPER_PREVIOUS,
                ratio_to_previous=(n / t) / PAPER_PREVIOUS,
                status_counts=np.bincount(res["status"], minlength=3).tolist())


_PAPER_PROBE = """
import json, os, statistics, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
import jaxswim
n, repeats, seed = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
rng = np.random.default_rng(seed)
box = json.loads(sys.argv[5])
d = {k: np.exp(rng.uniform(np.log(lo), np.log(hi), n)) for k, (lo, hi) in box.items()}
call = lambda: jaxswim.steady_state_batch("i", d["omega"], d["alpha"], d["delta"], 3.0, 0.4)
call()
ts = []
for _ in range(repeats):
    t0 = time.perf_counter(); call(); ts.append(time.perf_counter() - t0)
print(json.dumps(dict(path=os.path.dirname(jaxswim.__file__), times=ts,
                      designs_per_s=n / statistics.median(ts))))
"""


def bench_paper_baseline(baseline: Path, n: int, repeats: int, rounds: int = 1) -> dict:
    """The paper's swimmer with another jaxswim tree against this one, alternating fresh
    subprocesses (``rounds`` each) so that both see the same load."""
    trees = dict(baseline=Path(baseline).resolve(), current=Path(jaxswim.__file__).resolve().parents[1])
    runs = {k: [] for k in trees}
    for _ in range(rounds):
        for k, path in trees.items():
            out = subprocess.run([sys.executable, "-c", _PAPER_PROBE, str(path), str(n),
                                  str(repeats), str(SEED + 1), json.dumps(PAPER_BOX)],
                                 capture_output=True, text=True, check=True, cwd="/")
            runs[k].append(json.loads(out.stdout.strip().splitlines()[-1]))
    rate = {k: statistics.median([x["designs_per_s"] for x in v]) for k, v in runs.items()}
    return dict(designs=n, rounds=rounds, runs=runs, baseline_designs_per_s=rate["baseline"],
                current_designs_per_s=rate["current"],
                current_over_baseline=rate["current"] / rate["baseline"])


# --------------------------------------------------------------------------- helpers
def rel_diff(x, ref) -> dict:
    e = np.abs(np.asarray(x) / np.asarray(ref) - 1.0)
    return dict(per_design=e.tolist(), median=float(np.median(e)), max=float(np.max(e)))


def fit_exponent(ns, rates) -> float | None:
    ns, rates = np.asarray(ns, float), np.asarray(rates, float)
    if ns.size < 2:
        return None
    return float(np.polyfit(np.log(ns), np.log(1 / rates), 1)[0])


def machine_info() -> dict:
    return dict(cpu_count=os.cpu_count(), processor=platform.processor() or platform.machine(),
                platform=platform.platform(), python=platform.python_version(),
                jax=jax.__version__, jaxlib=jaxlib.__version__, diffrax=diffrax.__version__,
                scipy=scipy.__version__, numpy=np.__version__, jaxswim=jaxswim.__version__,
                backend=jax.default_backend(), devices=[str(x) for x in jax.devices()],
                loadavg=[round(x, 2) for x in os.getloadavg()],
                openblas_num_threads=os.environ.get("OPENBLAS_NUM_THREADS"))


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def fmt(x, spec=".3g") -> str:
    return "-" if x is None else format(x, spec)


# --------------------------------------------------------------------------- main
def run(s: dict) -> dict:
    d_all = make_designs(max(s["batch"].values()))
    r = dict(settings=dict(s, epsilon=EPSILON, nodes=NODES, periods=PERIODS, rtol=RTOL,
                           atol=ATOL, seed=SEED, box=BOX, peer_limit_s=PEER_LIMIT_S),
             machine=machine_info(), source=source_info(Path(jaxswim.__file__).parent), per_N={})
    dfx_rows, sci_rows = {}, {}
    for N in s["ns"]:
        row = dict(loadavg=[round(x, 2) for x in os.getloadavg()])
        d = subset(d_all, s["batch"][N])
        log(f"N = {N}: jaxswim engine, {s['batch'][N]} designs ...")
        row["jaxswim"] = eng = bench_engine(N, d, s["repeats"])
        log(f"    {eng['designs_per_s']:.3g} designs/s, compile {eng['compile_s']:.1f} s")
        if N >= 2:
            row["solvers"] = sv = bench_solvers(N, d, s["repeats"])
            log(f"    Newton solvers: dense {sv['dense']['designs_per_s']:.3g}, Fourier "
                f"{sv['fourier']['designs_per_s']:.3g} designs/s (V rel. diff. "
                f"{sv['V_max_rel_diff']:.1g}; default {sv['default']})")
        m = s["peers"][N]
        dp = subset(d, m)
        for name, bench, rows in (("diffrax", bench_diffrax, dfx_rows),
                                  ("scipy", bench_scipy, sci_rows)):
            pred = predicted_seconds(rows, N) if N >= 32 else None
            if pred is not None and pred > PEER_LIMIT_S:
                row[name] = dict(skipped=True, predicted_seconds_per_design=pred,
                                 reason=f"one design predicted to take {pred:.0f} s > "
                                        f"{PEER_LIMIT_S:.0f} s (power law through N = "
                                        f"{', '.join(map(str, sorted(rows)[-2:]))})")
                log(f"    {name}: skipped ({row[name]['reason']})")
                continue
            log(f"    {name}, {m} designs ...")
            row[name] = res = bench(N, dp)
            rows[N] = res
            res["V_rel_diff_to_jaxswim"] = rel_diff(res["V"], eng["V"][:m])
            res["jaxswim_rate_over_this"] = eng["designs_per_s"] / res["designs_per_s"]
            if N >= 32 and res["seconds"] / res["designs"] > PEER_LIMIT_S:
                res["over_limit"] = (f"one design took {res['seconds'] / res['designs']:.0f} s"
                                     f" > {PEER_LIMIT_S:.0f} s (the prediction was "
                                     f"{fmt(pred, '.0f')} s); measured anyway")
            log(f"    {res['designs_per_s']:.3g} designs/s ({res['seconds']:.1f} s), V rel. "
                f"diff. max {res['V_rel_diff_to_jaxswim']['max']:.2g}")
        if all("V" in row.get(k, {}) for k in ("diffrax", "scipy")):
            # the two integrators against each other: their error, without the transient
            row["diffrax_vs_scipy_V_rel_diff"] = rel_diff(row["scipy"]["V"], row["diffrax"]["V"])
        if N == s["batch_api_n"]:
            log(f"    batch API steady_state_batch(Filament({N})) ...")
            row["batch_api"] = b = bench_batch_api(N, d, s["repeats"])
            b["max_abs_diff_V_to_vmap"] = float(np.max(np.abs(b["V"] - eng["V"])))
        row["jaxswim"]["V_first"] = eng["V"][:m].tolist()
        r["per_N"][N] = row
    log("paper's swimmer, N = 1, steady_state_batch('i') ...")
    r["paper_swimmer"] = bench_paper(s["n_paper"], s["repeats"])
    if s.get("paper_baseline"):
        log(f"paper's swimmer: baseline tree {s['paper_baseline']} against this one ...")
        r["paper_swimmer"]["baseline"] = bench_paper_baseline(
            s["paper_baseline"], s["n_paper"], s["repeats"])

    fit_ns = [N for N in s["ns"] if N >= s["fit_from"]]
    r["cost_exponent"] = dict(
        N=fit_ns, jaxswim=fit_exponent(fit_ns, [r["per_N"][N]["jaxswim"]["designs_per_s"]
                                               for N in fit_ns]))
    for name, rows in (("diffrax", dfx_rows), ("scipy", sci_rows)):
        ns = [N for N in sorted(rows) if N >= min(4, s["fit_from"]) or len(rows) < 3]
        r["cost_exponent"][name] = dict(N=ns, exponent=fit_exponent(
            ns, [rows[N]["designs_per_s"] for N in ns]))
    r["machine"]["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    r["targets"] = targets(r)
    return r


def targets(r: dict) -> dict:
    out = {}
    row = r["per_N"].get(16) or r["per_N"].get("16")
    if row:
        rate = row["jaxswim"]["designs_per_s"]
        out["N16_rate"] = dict(value=rate, target=500, met=rate >= 500)
        if not row["diffrax"].get("skipped"):
            x = row["diffrax"]["jaxswim_rate_over_this"]
            out["N16_over_diffrax"] = dict(value=x, target=1000, met=x >= 1000)
    e = r["cost_exponent"]["jaxswim"]
    if e is not None:
        out["cost_exponent"] = dict(value=e, target=3, met=e <= 3)
    return out


def cpu_exponent(r: dict) -> float | None:
    """The engine's cost exponent from its CPU time per design (same N as the wall-time fit)."""
    ns = r["cost_exponent"]["N"]
    rows = {int(k): v for k, v in r["per_N"].items()}
    return fit_exponent(ns, [rows[int(N)]["jaxswim"]["designs_per_cpu_s"] for N in ns])


def markdown(r: dict) -> str:
    lines = [
        "| N | batch | jaxswim designs/s | best of 3 | per CPU-s | compile [s] | status (conv/not/inv) | peers designs | "
        "diffrax designs/s | jaxswim/diffrax | diffrax V rel. diff. max | scipy designs/s | "
        "jaxswim/scipy | scipy V rel. diff. max | diffrax vs scipy V max |",
        "|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for N, row in r["per_N"].items():
        e = row["jaxswim"]
        cells = [str(N), str(e["designs"]), fmt(e["designs_per_s"]), fmt(e["best_designs_per_s"]),
                 fmt(e["designs_per_cpu_s"]), fmt(e["compile_s"], ".1f"),
                 "/".join(map(str, e["status_counts"]))]
        peers = [row[k]["designs"] for k in ("diffrax", "scipy") if not row[k].get("skipped")]
        cells.append(str(max(peers)) if peers else "-")
        for k in ("diffrax", "scipy"):
            p = row[k]
            if p.get("skipped"):
                cells += [f"skipped (~{p['predicted_seconds_per_design']:.0f} s/design)", "-", "-"]
            else:
                cells += [fmt(p["designs_per_s"]) + (" (> 60 s/design)" if p.get("over_limit")
                                                     else ""),
                          fmt(p["jaxswim_rate_over_this"]) + "x",
                          fmt(p["V_rel_diff_to_jaxswim"]["max"], ".2g")]
        dvs = row.get("diffrax_vs_scipy_V_rel_diff")
        cells.append(fmt(dvs["max"], ".2g") if dvs else "-")
        lines.append("| " + " | ".join(cells) + " |")
    ce, p, t = r["cost_exponent"], r["paper_swimmer"], r["targets"]
    lines += ["", "| quantity | value |", "|---|---:|",
              f"| cost exponent of jaxswim, 1/rate ~ N^p, N = "
              f"{', '.join(map(str, ce['N']))} | {fmt(ce['jaxswim'], '.2f')} |",
              f"| the same from designs per CPU-second (insensitive to other jobs' load) | "
              f"{fmt(cpu_exponent(r), '.2f')} |"]
    for k in ("diffrax", "scipy"):
        if ce[k]["exponent"] is not None:
            lines.append(f"| cost exponent of {k}, N = {', '.join(map(str, ce[k]['N']))} | "
                         f"{fmt(ce[k]['exponent'], '.2f')} |")
    for N, row in r["per_N"].items():
        if "solvers" in row:
            sv = row["solvers"]
            lines.append(f"| N = {N}: Newton's linear solver, dense LU / Fourier-preconditioned, "
                         f"designs/s (Fourier/dense; V rel. diff.; default) | "
                         f"{fmt(sv['dense']['designs_per_s'])} / "
                         f"{fmt(sv['fourier']['designs_per_s'])} "
                         f"({fmt(sv['fourier_over_dense'], '.2f')}x; "
                         f"{fmt(sv['V_max_rel_diff'], '.1e')}; {sv['default']}) |")
        if "batch_api" in row:
            b = row["batch_api"]
            lines.append(f"| `steady_state_batch(Filament({N}))`, {b['designs']} designs: "
                         f"designs/s (compile s; max abs diff of V to the vmapped engine) | "
                         f"{fmt(b['designs_per_s'])} ({fmt(b['compile_s'], '.1f')}; "
                         f"{fmt(b['max_abs_diff_V_to_vmap'], '.1e')}) |")
    lines += [f"| paper's swimmer (N = 1, case i, eps = 0.4), `steady_state_batch`, "
              f"{p['designs']} designs: designs/s, median (best) of {r['settings']['repeats']} | "
              f"{fmt(p['designs_per_s'])} ({fmt(p['best_designs_per_s'])}); "
              f"{fmt(p['ratio_to_previous'], '.2f')}x the previous {PAPER_PREVIOUS:.2g} |"]
    if "baseline" in p:
        b = p["baseline"]
        lines.append(f"| paper's swimmer, same load, fresh processes alternated: baseline tree "
                     f"`{b['runs']['baseline'][0]['path']}` / this tree, designs/s | "
                     f"{fmt(b['baseline_designs_per_s'])} / {fmt(b['current_designs_per_s'])} "
                     f"({fmt(b['current_over_baseline'], '.2f')}x) |")
    for k, v in t.items():
        lines.append(f"| target {k}: {fmt(v['value'])} vs {v['target']} | "
                     f"{'met' if v['met'] else 'NOT met'} |")
    m = r["machine"]
    lines += ["", f"Machine: {m['cpu_count']} CPU cores ({m['processor']}), jax {m['jax']} on "
              f"{m['backend']}, OPENBLAS_NUM_THREADS={m['openblas_num_threads']}; load average at start "
              f"{m['loadavg']}, at end "
              f"{m['loadavg_end']} (other jobs share the cores: wall times are noisy; the "
              "process's CPU time, all threads, is in 'per CPU-s'). jaxswim: median of "
              f"{r['settings']['repeats']} repeats "
              "after a warm-up; diffrax: one timed call after an ahead-of-time compile; scipy: "
              f"sum of per-design solve times. Peers run from rest for {PERIODS} periods, so "
              "their V differs from the periodic steady state by the transient left; the last "
              "column (the two integrators against each other) shows their own error is far "
              "smaller."]
    return "\n".join(lines)


def plot(r: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    for key, label, mk in (("jaxswim", "jaxswim collocation (jit + vmap)", "o"),
                           ("diffrax", "diffrax Kvaerno5, vmap, 30 periods", "s"),
                           ("scipy", "scipy LSODA loop, 30 periods", "^")):
        pts = [(int(N), row[key]["designs_per_s"]) for N, row in r["per_N"].items()
               if not row[key].get("skipped")]
        if pts:
            ax.loglog(*zip(*pts), mk + "-", label=label)
    ns = np.array([int(N) for N in r["per_N"]], float)
    eng = np.array([row["jaxswim"]["designs_per_s"] for row in r["per_N"].values()])
    ref = eng[ns >= 8][0] * (ns / ns[ns >= 8][0]) ** -3.0 if np.any(ns >= 8) else None
    if ref is not None:
        ax.loglog(ns, ref, "k:", lw=1, label=r"$\propto N^{-3}$")
    ax.set_xlabel("links N")
    ax.set_ylabel("designs / s (CPU, 2 cores)")
    ax.set_title(f"steady state of the N-link filament, epsilon = {EPSILON}", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="smoke test (N <= 4); prints the table, writes JSON only with --output")
    p.add_argument("--output", type=Path, default=None, help="JSON results path")
    p.add_argument("--paper-baseline", type=Path, default=None, metavar="DIR",
                   help="also time the paper's swimmer with the jaxswim package in DIR")
    args = p.parse_args(argv)
    s = dict(QUICK if args.quick else FULL, quick=args.quick,
             paper_baseline=str(args.paper_baseline) if args.paper_baseline else None)
    out = args.output if (args.output or args.quick) else RESULTS
    t0 = time.perf_counter()
    r = run(s)
    r["total_runtime_s"] = time.perf_counter() - t0
    for row in r["per_N"].values():  # keep the JSON small: no per-design V arrays
        for k in ("jaxswim", "diffrax", "scipy", "batch_api"):
            if k in row:
                row[k].pop("V", None)
    table = markdown(r)
    print(table)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(_jsonable(r), indent=2) + "\n")
        log(f"wrote {out}")
    if not args.quick:
        plot(r, PLOT)
        log(f"wrote {PLOT}")
    log(f"total {r['total_runtime_s']:.0f} s")


if __name__ == "__main__":
    main()
