"""Steady-state benchmark: jaxswim's collocation engine against plain time integration.

Everything is measured in one run, after compilation, on one fixed set of designs (case
'i', epsilon = 0.4, gamma = 3; omega log-uniform in [0.05, 2], alpha log-uniform in [1, 30],
delta uniform in [0.5, 5]; numpy RNG with a fixed seed):

1. ``jaxswim.steady_state_batch`` on all designs: designs/s (median of repeats after a warm-up
   call of the same chunk size) and the first-call compile time, measured in a fresh
   subprocess so that no in-process cache hides it.
2. Plain vmapped diffrax, as a naive user would write it: Tsit5, PID(rtol 1e-9, atol 1e-12),
   from rest for 30 periods, V and P from the last period, jitted and vmapped over a subset.
3. A Python loop of ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-9, atol 1e-12), 30
   periods from rest, with a numpy port of the matrix of eq. (6) (checked against
   ``jaxswim.rates`` first).
4. Accuracy of V and eta for each method against ``Collocation(n=40)``, itself checked
   against ``shooting_steady_state`` (Kvaerno5, rtol 1e-12) on a few designs.
5. Cost of ``value_and_grad`` in (omega, alpha, delta) over the value alone (V and eta).
6. The stiff corner (omega = 5e-5, alpha = 1.9e-3, delta = 2.15, each perturbed by up to 1%).
7. Floating-point operations per design from XLA's cost analysis, and the GFLOP/s achieved.
9. ``--hydrodynamics`` (a separate run): the steady state with the bead models
   (``interacting`` and ``beads``, 4 to 12 spheres per link), directly and with the
   two-body drag tabulated in the bend (``HYDRO_TABLES``), next to RFT on the same
   case-(i) designs; their V against 24 spheres per link (the digits converged at each
   resolution) and, for the tables, against the same model untabulated; and a 16-link
   filament (:func:`bench_hydro`). Run it pinned to one core
   (``taskset -c 0``): on two threads XLA's CPU runtime deadlocked on the bead model with
   16 or more spheres per link (docs/guides/hydrodynamics.md).
10. ``--limit`` (a separate run): the interacting two-body steady state with the
   Richardson-extrapolated table (``Hydrodynamics(..., extrapolate=True)``, 12 and 24
   spheres per link) next to RFT and the plain 12-per-link table, and V against the
   extrapolated tables at 48 and 96 per link (:func:`bench_limit`); pinned to one core too.
8. ``--waveform`` (a separate run): the steady state of a K = 7 field waveform, on the full
   period (even harmonics) and the half period (odd ones), next to the sinusoid's fast path,
   and plain diffrax with the full-period drive (:func:`bench_waveform`).

Results go to ``benchmarks/results/steady_state.json`` and, as a markdown table, to stdout
and to ``benchmarks/README.md`` (between the ``steady_state`` markers).

Usage::

    python benchmarks/steady_state.py            # full run (a few minutes)
    python benchmarks/steady_state.py --quick    # smoke test with small sizes
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import jaxswim  # noqa: I001  (switches JAX to float64 before jax is used)
import diffrax
import jax
import jax.numpy as jnp
import jaxlib
import scipy
from scipy.integrate import solve_ivp

from _common import source_info  # benchmarks/_common.py

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "steady_state.json"
README = HERE / "README.md"
BEGIN, END = "<!-- steady_state:begin -->", "<!-- steady_state:end -->"

CASE, GAMMA, EPSILON = "i", 3.0, 0.4
SEED = 20160601
PERIODS = 30  # time-integration peers: from rest, V and P from the last period
HB = 8 * math.pi / 3  # case i: B0 h in normalised units
STIFF = dict(omega=5e-5, alpha=1.9e-3, delta=2.15)

FULL = dict(n=4096, chunk=2048, n_solve=262144, n_diffrax=32, n_scipy=16, n_accuracy=32, n_shooting=4,
            grad_metrics=("V", "eta"), repeats=7, repeats_diffrax=3)
# Quick mode is dominated by compilation: it skips the shooting cross-check (~25 s to
# compile) and the eta gradient.
QUICK = dict(n=256, chunk=256, n_solve=4096, n_diffrax=8, n_scipy=4, n_accuracy=8, n_shooting=0,
             grad_metrics=("V",), repeats=3, repeats_diffrax=3)


# --------------------------------------------------------------------------- helpers
def make_designs(n: int, seed: int = SEED) -> dict:
    """The benchmark box: ``omega, alpha, delta`` arrays of ``n`` designs."""
    rng = np.random.default_rng(seed)
    return dict(omega=np.exp(rng.uniform(np.log(0.05), np.log(2.0), n)),
                alpha=np.exp(rng.uniform(np.log(1.0), np.log(30.0), n)),
                delta=rng.uniform(0.5, 5.0, n))


def stiff_designs(n: int, seed: int = SEED + 1) -> dict:
    """``n`` distinct designs within 1% of the stiff corner."""
    rng = np.random.default_rng(seed)
    return {k: v * (1 + 0.01 * rng.uniform(-1, 1, n)) for k, v in STIFF.items()}


def subset(d: dict, m: int) -> dict:
    return {k: v[:m] for k, v in d.items()}


def median_time(fn, repeats: int) -> tuple[float, list[float]]:
    """Median wall time of ``fn()`` (which must block until its result is ready)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def interleaved_medians(fns: dict, repeats: int) -> dict:
    """Median wall time of each blocking ``fn`` in ``fns``, timed in alternation (ABAB...)
    so that a change in machine load hits every candidate alike."""
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: (statistics.median(v), v) for k, v in times.items()}


def rel_err(x, ref) -> dict:
    e = np.abs(np.asarray(x) / np.asarray(ref) - 1.0)
    return dict(median=float(np.median(e)), max=float(np.max(e)))


def engine(d: dict, chunk: int, config=None) -> dict:
    return jaxswim.steady_state_batch(CASE, d["omega"], d["alpha"], d["delta"], GAMMA,
                                      EPSILON, config=config, chunk=chunk)


_T0 = time.perf_counter()


def log(msg: str) -> None:
    print(f"[{time.perf_counter() - _T0:6.1f} s] {msg}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- 1. engine
def bench_engine(boxes: dict, chunk: int, repeats: int) -> dict:
    """designs/s of ``steady_state_batch`` on each design set in ``boxes`` (timed in
    alternation, after a warm-up call of the same chunk size)."""
    for d in boxes.values():
        engine(d, chunk)  # warm-up: compiles the chunk (once for all sets)
    timed = interleaved_medians({k: (lambda d=d: engine(d, chunk)) for k, d in boxes.items()},
                                repeats)
    out = {}
    for k, d in boxes.items():
        res = engine(d, chunk)
        n = d["omega"].size
        t, times = timed[k]
        out[k] = dict(designs=n, seconds=t, times=times, designs_per_s=n / t,
                      status_counts=np.bincount(res["status"], minlength=3).tolist(),
                      result=res)
    return out


def compile_probe(n: int, chunk: int, repeats: int) -> dict:
    """Run in a fresh interpreter: the first call (compilation included) and the steady
    per-call time; their difference is the compile (and first-dispatch) time."""
    d = make_designs(n)
    t0 = time.perf_counter()
    engine(d, chunk)
    t_first = time.perf_counter() - t0
    t_steady, _ = median_time(lambda: engine(d, chunk), repeats)
    return dict(first_call_s=t_first, steady_s=t_steady,
                compile_s=t_first - t_steady)


def bench_compile(n: int, chunk: int, repeats: int) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--compile-probe",
           f"{n},{chunk},{repeats}"]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------- 2. diffrax
def _diffrax_one(omega, alpha, delta):
    sw = jaxswim.Swimmer.nondimensional(CASE, omega, alpha, delta, GAMMA, EPSILON)
    T = 2 * jnp.pi / omega
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(jaxswim.vector_field), diffrax.Tsit5(), 0.0, PERIODS * T, 1e-3 * T,
        jnp.zeros(6), args=sw, saveat=diffrax.SaveAt(ts=jnp.stack([(PERIODS - 1) * T,
                                                                   PERIODS * T])),
        stepsize_controller=diffrax.PIDController(rtol=1e-9, atol=1e-12),
        max_steps=1_000_000,  # the default 4096 is too few for this box
        throw=False)
    y = sol.ys
    V = (y[1, 0] - y[0, 0]) / T
    P = (y[1, 4] - y[0, 4]) / T
    return V, P, sol.stats["num_steps"], sol.result == diffrax.RESULTS.successful


def bench_diffrax(d: dict, repeats: int) -> dict:
    f = jax.jit(jax.vmap(_diffrax_one))
    args = [jnp.asarray(d[k]) for k in ("omega", "alpha", "delta")]
    t0 = time.perf_counter()
    jax.block_until_ready(f(*args))
    t_first = time.perf_counter() - t0
    t, times = median_time(lambda: jax.block_until_ready(f(*args)), repeats)
    V, P, steps, ok = map(np.asarray, f(*args))
    n = V.size
    return dict(designs=n, seconds=t, times=times, designs_per_s=n / t,
                compile_s=t_first - t,
                # Under vmap every lane steps until the slowest one finishes.
                steps=dict(median=float(np.median(steps)), mean=float(steps.mean()),
                           max=int(steps.max()), lane_efficiency=float(steps.mean() /
                                                                      steps.max())),
                all_successful=bool(ok.all()), V=V, eta=V**2 / P)


# --------------------------------------------------------------------------- 3. scipy
def bench_linear_solve(n_states: int, repeats: int) -> dict:
    """Structure-aware block elimination of A(q) qdot = b (``jaxswim.rates``) against a
    generic 4x4 ``jnp.linalg.solve`` of the same assembled system, vmapped over states."""
    rng = np.random.default_rng(SEED + 3)
    sw = jaxswim.Swimmer.nondimensional("i", 0.5, 10.0, 2.0, GAMMA, EPSILON)
    qs = jnp.asarray(rng.uniform(-1.0, 1.0, (n_states, 4)))
    ps = jnp.asarray(rng.uniform(-0.4, 0.4, n_states))

    def generic(q, p):
        A, b = jaxswim.assemble(sw, q, p)
        return jnp.linalg.solve(A, b)

    fns = dict(structured=jax.jit(jax.vmap(lambda q, p: jaxswim.rates(sw, q, p))),
               generic=jax.jit(jax.vmap(generic)))
    outs = {k: np.asarray(f(qs, ps)) for k, f in fns.items()}
    times = interleaved_medians({k: (lambda f=f: f(qs, ps).block_until_ready())
                                 for k, f in fns.items()}, repeats)
    return dict(states=n_states,
                structured_s=times["structured"][0], generic_s=times["generic"][0],
                speedup=times["generic"][0] / times["structured"][0],
                max_rel_diff=float(np.max(np.abs(outs["structured"] - outs["generic"]))
                                   / np.max(np.abs(outs["generic"]))))


def numpy_rhs(omega, alpha, delta, gamma=GAMMA, epsilon=EPSILON):
    """Numpy vector field of ``y = (x, y, theta, phi, W)`` for case 'i' from eq. (6)."""
    l, r, g, k = float(delta), 1.0, float(gamma), float(alpha) * math.pi / 6
    omega, epsilon = float(omega), float(epsilon)

    def rates(t, th, ph):
        s, c = math.sin(th + ph), math.cos(th + ph)
        st, ct = math.sin(th), math.cos(th)
        torque = HB * math.sin(epsilon * math.sin(omega * t) - th - ph)
        A = np.array([
            [l * (1 + s * s) + 3 * g * r, -l * s * c, -l * l * s + 3 * g * r**2 * st, -l * l * s],
            [-l * s * c, l * (1 + c * c) + 3 * g * r, l * l * c - 3 * g * r**2 * ct, l * l * c],
            [-l * l * s + 3 * g * r**2 * st, l * l * c - 3 * g * r**2 * ct,
             7 * g * r**3 + 2 / 3 * l**3, 2 / 3 * l**3],
            [-3 * g * r**2 * st, 3 * g * r**2 * ct, -7 * g * r**3, 0.0]])
        b = g / (2 * math.pi) * np.array([0.0, 0.0, torque, -k * ph])
        return np.linalg.solve(A, b), torque

    def rhs(t, y):
        qd, torque = rates(t, y[2], y[3])
        return np.append(qd, torque * (qd[2] + qd[3]))

    rhs.rates = rates
    return rhs


def check_numpy_port(seed: int = SEED + 2) -> float:
    """Max abs difference of the numpy port from ``jaxswim.vector_field`` at random states."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(5):
        w, a, dl = rng.uniform(0.05, 2), rng.uniform(1, 30), rng.uniform(0.5, 5)
        q, t = rng.normal(size=4), rng.uniform(0, 10)
        sw = jaxswim.Swimmer.nondimensional(CASE, w, a, dl, GAMMA, EPSILON)
        ref_q = np.asarray(jaxswim.rates(sw, jnp.asarray(q), EPSILON * math.sin(w * t)))
        ref_w = float(jaxswim.vector_field(t, jnp.concatenate([jnp.asarray(q),
                                                               jnp.zeros(2)]), sw)[4])
        ours = numpy_rhs(w, a, dl)(t, np.append(q, 0.0))
        worst = max(worst, float(np.max(np.abs(ours[:4] - ref_q))), abs(ours[4] - ref_w))
    assert worst < 1e-12, f"numpy port disagrees with jaxswim.rates by {worst:.3g}"
    return worst


def bench_scipy(d: dict) -> dict:
    n = d["omega"].size
    V, eta, nfev, per_design = np.empty(n), np.empty(n), np.empty(n, int), np.empty(n)
    for i in range(n):
        w = d["omega"][i]
        T = 2 * math.pi / w
        rhs = numpy_rhs(w, d["alpha"][i], d["delta"][i])
        t0 = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, PERIODS * T), np.zeros(5), method="DOP853", rtol=1e-9,
                        atol=1e-12, t_eval=[(PERIODS - 1) * T, PERIODS * T])
        per_design[i] = time.perf_counter() - t0
        assert sol.status == 0, sol.message
        V[i] = (sol.y[0, 1] - sol.y[0, 0]) / T
        eta[i] = V[i] ** 2 / ((sol.y[4, 1] - sol.y[4, 0]) / T)
        nfev[i] = sol.nfev
    t = float(per_design.sum())
    return dict(designs=n, seconds=t, designs_per_s=n / t,
                seconds_per_design=dict(median=float(np.median(per_design)),
                                        max=float(per_design.max())),
                nfev=dict(median=float(np.median(nfev)), max=int(nfev.max())), V=V, eta=eta)


# --------------------------------------------------------------------------- 4. accuracy
def reference(d: dict, chunk: int) -> dict:
    """Tight reference: the collocation engine at n = 40 half-period nodes."""
    return engine(d, chunk, config=jaxswim.Collocation(n=40))


def shooting_check(d: dict, ref: dict, m: int) -> dict | None:
    if m == 0:
        return None
    dV, deta, status, secs = [], [], [], []
    for i in range(m):
        sw = jaxswim.Swimmer.nondimensional(CASE, d["omega"][i], d["alpha"][i],
                                            d["delta"][i], GAMMA, EPSILON)
        t0 = time.perf_counter()
        ss = jaxswim.shooting_steady_state(sw, throw=False)
        jax.block_until_ready(ss.V)
        secs.append(time.perf_counter() - t0)
        dV.append(abs(float(ss.V) / ref["V"][i] - 1))
        deta.append(abs(float(ss.eta) / ref["eta"][i] - 1))
        status.append(int(ss.status))
    return dict(designs=m, max_rel_diff_V=max(dV), max_rel_diff_eta=max(deta),
                status=status, seconds=secs)


# --------------------------------------------------------------------------- 5. gradients
def bench_grad(d: dict, chunk: int, repeats: int, metrics=("V", "eta")) -> dict:
    # Pass the node count explicitly: under jit, config=None sees a traced epsilon and falls
    # back to the largest table entry (n=26), not the n=14 that steady_state_batch uses.
    config = jaxswim.Collocation(n=jaxswim.default_nodes(EPSILON))
    out = {}
    for name in metrics:
        j = ("V", "X", "P", "eta").index(name)
        def f(omega, alpha, delta, j=j):
            return jaxswim.nondimensional_metrics(CASE, omega, alpha, delta, GAMMA, EPSILON,
                                                  config=config)[j]

        value = jax.jit(jax.vmap(f))
        value_grad = jax.jit(jax.vmap(jax.value_and_grad(f, argnums=(0, 1, 2))))
        chunks = [tuple(jnp.asarray(d[k][s:s + chunk]) for k in ("omega", "alpha", "delta"))
                  for s in range(0, d["omega"].size, chunk)]
        runs = {label: (lambda fn=fn: [jax.block_until_ready(fn(*c)) for c in chunks])
                for label, fn in (("value", value), ("value_and_grad", value_grad))}
        first = {}
        for label, run_ in runs.items():
            t0 = time.perf_counter()
            run_()
            first[label] = time.perf_counter() - t0
        timed = interleaved_medians(runs, repeats)
        res = {label: dict(seconds=t, times=times, designs_per_s=d["omega"].size / t,
                           compile_s=first[label] - t)
               for label, (t, times) in timed.items()}
        res["ratio"] = res["value_and_grad"]["seconds"] / res["value"]["seconds"]
        res["ratio_pairwise_median"] = statistics.median(
            g / v for g, v in zip(res["value_and_grad"]["times"], res["value"]["times"]))
        out[name] = res
    return out


# --------------------------------------------------------------------------- 7. flops
def newton_iterations(d: dict, n_nodes: int) -> np.ndarray:
    def its(omega, alpha, delta):
        sw = jaxswim.Swimmer.nondimensional(CASE, omega, alpha, delta, GAMMA, EPSILON)
        return jaxswim.periodic_orbit(sw, n_nodes)[3]

    return np.asarray(jax.jit(jax.vmap(its))(*(jnp.asarray(d[k]) for k in
                                               ("omega", "alpha", "delta"))))


def _flops(compiled) -> float:
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return float(cost["flops"])


def bench_flops(d: dict, chunk: int, rate: float) -> dict:
    """XLA's flop count of the batched engine call, per design, and an estimate corrected
    for what XLA's cost analysis does not see: it counts a while loop's body once (Newton
    runs several iterations) and gives LAPACK calls (the LU of each Newton solve) no flops.
    """
    n_nodes = jaxswim.default_nodes(EPSILON)
    config = jaxswim.Collocation(n=n_nodes)

    def one(omega, alpha, delta):
        sw = jaxswim.Swimmer.nondimensional(CASE, omega, alpha, delta, GAMMA, EPSILON)
        ss = jaxswim.steady_state(sw, config, throw=False)
        return ss.V, ss.X, ss.P, ss.eta, ss.status

    x = jnp.ones(chunk)
    raw = _flops(jax.jit(jax.vmap(one)).lower(x, x, x).compile()) / chunk

    # One Newton iteration as the engine does it (residual, node Jacobians, 2n x 2n solve).
    def newton_step(omega, alpha, delta, A, D, psis):
        sw = jaxswim.Swimmer.nondimensional(CASE, omega, alpha, delta, GAMMA, EPSILON)
        f = lambda a, p: jaxswim.angle_rates(sw, a, p)  # noqa: E731
        R = omega * (D @ A) - jax.vmap(f)(A, psis)
        Jf = jax.vmap(jax.jacfwd(f))(A, psis)
        blocks = jnp.einsum("jk,jcd->jckd", jnp.eye(n_nodes), Jf)
        J = (omega * jnp.einsum("jk,cd->jckd", D, jnp.eye(2)) - blocks).reshape(
            2 * n_nodes, 2 * n_nodes)
        return jnp.linalg.solve(J, R.reshape(-1))

    A = jnp.ones((chunk, n_nodes, 2))
    D = jnp.ones((n_nodes, n_nodes))
    psis = jnp.ones((chunk, n_nodes))
    step = _flops(jax.jit(jax.vmap(newton_step, in_axes=(0, 0, 0, 0, None, 0)))
                  .lower(x, x, x, A, D, psis).compile()) / chunk
    N = 2 * n_nodes
    lu = 2 / 3 * N**3  # dense LU of the Newton matrix, invisible to the cost analysis
    # Under vmap the loop runs the chunk's largest iteration count; plus one IFT correction.
    iters = newton_iterations(d, n_nodes)
    k = float(np.mean([iters[s:s + chunk].max() for s in range(0, iters.size, chunk)]))
    estimate = raw + (k - 1) * step + (k + 1) * lu
    return dict(nodes=n_nodes, newton_iterations=dict(min=int(iters.min()),
                                                      max=int(iters.max())),
                xla_flops_per_design=raw, xla_gflops_per_s=raw * rate / 1e9,
                newton_step_flops=step, lu_flops=lu,
                estimated_flops_per_design=estimate, estimated_gflops_per_s=estimate * rate / 1e9)


# --------------------------------------------------------------------------- report
def fmt(x, digits=3) -> str:
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    if x == 0:
        return "0"
    if abs(x) >= 1e4 or abs(x) < 1e-2:
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}"


def markdown(r: dict) -> str:
    acc, eng = r["accuracy"], r["engine"]
    rows = [
        ("jaxswim `steady_state_batch`", eng, acc["engine"]),
        ("jaxswim, stiff corner", r["stiff_corner"], acc["stiff_corner"]),
        (f"diffrax Tsit5, vmap, {PERIODS} periods", r["diffrax"], acc["diffrax"]),
        (f"scipy DOP853 loop, {PERIODS} periods", r["scipy"], acc["scipy"]),
    ]
    lines = [
        "| method | designs timed | designs/s | jaxswim (box) rate / this "
        "| V rel. err. median / max | eta rel. err. median / max |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, perf, a in rows:
        lines.append(
            f"| {name} | {perf['designs']} | {fmt(perf['designs_per_s'])} | "
            f"{fmt(eng['designs_per_s'] / perf['designs_per_s'])}x | "
            f"{fmt(a['V']['median'])} / {fmt(a['V']['max'])} | "
            f"{fmt(a['eta']['median'])} / {fmt(a['eta']['max'])} |")
    g, fl, c, sh = r["grad"], r["flops"], r["compile"], acc["reference_vs_shooting"]
    lines += [
        "",
        "| quantity | value |",
        "|---|---:|",
        f"| first-call compile time of `steady_state_batch` (fresh process) | "
        f"{fmt(c['compile_s'])} s |",
    ]
    for name in g:
        lines.append(f"| value_and_grad / value time, {name} (3 gradients) | "
                     f"{fmt(g[name]['ratio'])} |")
    lines += [
        f"| value_and_grad designs/s (V) | {fmt(g['V']['value_and_grad']['designs_per_s'])} |",
        f"| stiff corner / box rate | "
        f"{fmt(r['stiff_corner']['designs_per_s'] / eng['designs_per_s'])} |",
        f"| structure-aware solve of A q' = b vs 4x4 `jnp.linalg.solve`, "
        f"{r['linear_solve']['states']} states (speed-up) | "
        f"{fmt(r['linear_solve']['speedup'])}x |",
        f"| XLA cost-analysis flops/design (GFLOP/s achieved) | "
        f"{fmt(fl['xla_flops_per_design'])} ({fmt(fl['xla_gflops_per_s'])}) |",
        f"| estimated flops/design incl. Newton trips and LU (GFLOP/s) | "
        f"{fmt(fl['estimated_flops_per_design'])} ({fmt(fl['estimated_gflops_per_s'])}) |",
    ]
    if sh is not None:
        lines.append(f"| reference (n=40) vs shooting, max rel. diff V / eta "
                     f"({sh['designs']} designs) | {fmt(sh['max_rel_diff_V'])} / "
                     f"{fmt(sh['max_rel_diff_eta'])} |")
    lines += [
        f"| engine vs reference over all {acc['engine_all']['designs']} designs, max rel. err. "
        f"V / eta | {fmt(acc['engine_all']['V']['max'])} / "
        f"{fmt(acc['engine_all']['eta']['max'])} |",
        "",
        f"Machine: {r['machine']['cpu_count']} CPU cores ({r['machine']['processor']}), "
        f"{r['machine']['platform']}, jax {r['machine']['jax']} on "
        f"{r['machine']['backend']}; load average at start {r['machine']['loadavg']}. "
        f"Medians of {r['settings']['repeats']} repeats (diffrax: "
        f"{r['settings']['repeats_diffrax']}); errors are relative to "
        f"`Collocation(n=40)` on the first {acc['engine']['designs']} designs "
        f"(scipy: first {r['scipy']['designs']}, one pass; stiff corner: first "
        f"{acc['stiff_corner']['designs']} of its set). The time-domain peers start from rest, "
        f"so their error is mostly the transient left after {PERIODS} periods.",
    ]
    return "\n".join(lines)


README_INTRO = """# Benchmarks

Run from the repository root (the `jaxswim` package must be importable):

```
python benchmarks/steady_state.py          # full run, a few minutes; writes the results
python benchmarks/steady_state.py --quick  # smoke test, small sizes, about a minute;
                                           # writes only results/steady_state_quick.json
```

## `steady_state.py`

Periodic steady state (mean speed `V`, power `P`, efficiency `eta = V**2/P`) of a fixed
random set of 4096 case-'i' designs (omega log-uniform in [0.05, 2], alpha log-uniform in
[1, 30], delta uniform in [0.5, 5], epsilon = 0.4, gamma = 3), measured in one run after
compilation:

- **jaxswim**: `steady_state_batch` (Fourier collocation + Newton, vmapped, jitted per
  chunk); its first-call compile time is measured in a fresh subprocess.
- **diffrax**: what a naive user would write: `diffeqsolve` with Tsit5 and
  `PIDController(rtol=1e-9, atol=1e-12)` from rest for 30 periods, `V` and `P` from the
  last period, jitted and vmapped over 32 designs.
- **scipy**: a Python loop of `solve_ivp` (DOP853, rtol 1e-9, atol 1e-12) over 30 periods
  from rest with a numpy port of eq. (6), on 16 designs.
- **accuracy**: relative errors of `V` and `eta` against `Collocation(n=40)`, which is
  itself checked against `shooting_steady_state` (Kvaerno5, rtol 1e-12).
- **gradients**: time of `vmap(value_and_grad)` in (omega, alpha, delta) of
  `nondimensional_metrics` over the value alone.
- **stiff corner**: 4096 designs within 1% of omega = 5e-5, alpha = 1.9e-3, delta = 2.15.
- **linear solve**: the vector field's structure-aware block elimination (two 2x2 Cramer
  solves) against a generic 4x4 `jnp.linalg.solve` of the same assembled `A(q)`, `b`,
  vmapped over many states.
- **flops**: XLA's cost analysis of the batched engine (which counts a while loop's body
  once and LAPACK calls as free), and an estimate corrected for both.

Raw numbers, machine information included, are in `results/steady_state.json`.
"""


def write_readme(table: str) -> None:
    block = f"{BEGIN}\n{table}\n{END}"
    text = README.read_text() if README.exists() else README_INTRO
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + block + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n## Latest results\n\n" + block + "\n"
    README.write_text(text)


def machine_info() -> dict:
    return dict(cpu_count=os.cpu_count(), processor=platform.processor() or platform.machine(),
                platform=platform.platform(), python=platform.python_version(),
                jax=jax.__version__, jaxlib=jaxlib.__version__, diffrax=diffrax.__version__, scipy=scipy.__version__,
                numpy=np.__version__, jaxswim=jaxswim.__version__,
                backend=jax.default_backend(), devices=[str(x) for x in jax.devices()],
                loadavg=[round(x, 2) for x in os.getloadavg()])


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items() if not isinstance(v, np.ndarray)}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


# --------------------------------------------------------------------------- main
def run(settings: dict) -> dict:
    n, chunk, reps = settings["n"], settings["chunk"], settings["repeats"]
    d = make_designs(n)
    r = dict(settings=settings, machine=machine_info(), source=source_info(Path(jaxswim.__file__).parent))

    log("compile time (fresh subprocess) ...")
    r["compile"] = bench_compile(n, chunk, reps)
    log("jaxswim engine: box and stiff corner ...")
    ds = stiff_designs(n)
    r.update(bench_engine(dict(engine=d, stiff_corner=ds), chunk, reps))
    log("plain diffrax ...")
    r["diffrax"] = bench_diffrax(subset(d, settings["n_diffrax"]), settings["repeats_diffrax"])
    log("scipy loop ...")
    r["numpy_port_max_abs_diff"] = check_numpy_port()
    r["scipy"] = bench_scipy(subset(d, settings["n_scipy"]))

    log("accuracy ...")
    m = settings["n_accuracy"]
    # One reference call (one compilation) for the whole box and the stiff subset.
    both = reference({k: np.concatenate([d[k], ds[k][:m]]) for k in d}, chunk)
    ref_all = {k: v[:n] for k, v in both.items()}
    ref_stiff = {k: v[n:] for k, v in both.items()}
    ref = {k: v[:m] for k, v in ref_all.items()}
    eng, stf = r["engine"]["result"], r["stiff_corner"]["result"]
    ns = settings["n_scipy"]
    r["accuracy"] = dict(
        reference="Collocation(n=40)",
        reference_status_counts=np.bincount(ref_all["status"], minlength=3).tolist(),
        reference_vs_shooting=shooting_check(d, ref, settings["n_shooting"]),
        engine=dict(designs=m, V=rel_err(eng["V"][:m], ref["V"]),
                    eta=rel_err(eng["eta"][:m], ref["eta"])),
        engine_all=dict(designs=n, V=rel_err(eng["V"], ref_all["V"]),
                        eta=rel_err(eng["eta"], ref_all["eta"])),
        stiff_corner=dict(designs=m, V=rel_err(stf["V"][:m], ref_stiff["V"]),
                          eta=rel_err(stf["eta"][:m], ref_stiff["eta"])),
        diffrax=dict(designs=r["diffrax"]["designs"],
                     V=rel_err(r["diffrax"]["V"], ref_all["V"][:settings["n_diffrax"]]),
                     eta=rel_err(r["diffrax"]["eta"], ref_all["eta"][:settings["n_diffrax"]])),
        scipy=dict(designs=ns, V=rel_err(r["scipy"]["V"], ref_all["V"][:ns]),
                   eta=rel_err(r["scipy"]["eta"], ref_all["eta"][:ns])),
    )
    worst = int(np.argmax(np.abs(r["diffrax"]["V"] / ref_all["V"][:settings["n_diffrax"]] - 1)))
    r["accuracy"]["diffrax"]["worst_design"] = {k: float(d[k][worst]) for k in d}

    for key in ("engine", "stiff_corner"):
        r[key].pop("result")
    for key in ("diffrax", "scipy"):
        r[key].pop("V"), r[key].pop("eta")

    log("gradients ...")
    r["grad"] = bench_grad(d, chunk, reps, settings["grad_metrics"])
    log("structured vs generic 4x4 solve ...")
    r["linear_solve"] = bench_linear_solve(settings["n_solve"], reps)
    log("flops ...")
    r["flops"] = bench_flops(d, chunk, r["engine"]["designs_per_s"])
    eng_rate = r["engine"]["designs_per_s"]
    r["speedup"] = dict(vs_diffrax=eng_rate / r["diffrax"]["designs_per_s"],
                        vs_scipy=eng_rate / r["scipy"]["designs_per_s"],
                        stiff_over_box=r["stiff_corner"]["designs_per_s"] / eng_rate)
    return r


# --------------------------------------------------------------------- 8. waveforms
WAVE_BEGIN, WAVE_END = "<!-- waveform:begin -->", "<!-- waveform:end -->"


def wave_drives() -> dict:
    """The drives compared: the sinusoid (no waveform: the half-period fast path), the
    K = 7 square-wave truncation (odd harmonics: half period) and a K = 7 shape with even
    harmonics (full period), all of peak 1 (``epsilon`` is the peak)."""
    k = np.arange(1, 8)
    a, b = 1.0 / k, np.where(k % 2 == 0, 0.5 / k, 0.2 / k)
    from jaxswim._drive import peak

    p = peak(a, b)
    return {"sinusoid": None, "K=7 odd (half period)": jaxswim.Waveform.square(7),
            "K=7 all harmonics (full period)": jaxswim.Waveform(a / p, b / p)}


def _wave_fn(w, n):
    cfg = jaxswim.Collocation(n=n)

    def one(omega, alpha, delta):
        sw = jaxswim.Swimmer.nondimensional(CASE, omega, alpha, delta, GAMMA, EPSILON)
        ss = jaxswim.steady_state(sw if w is None else sw.replace(waveform=w), cfg,
                                  throw=False)
        return ss.V, ss.P, ss.status
    return jax.jit(jax.vmap(one))


def bench_waveform(settings: dict) -> dict:
    """designs/s of the steady state for the three drives of :func:`wave_drives` on the
    same designs (timed in alternation), their accuracy against 16 more nodes and against
    shooting, and plain diffrax (Tsit5, 30 periods from rest) with the full-period drive."""
    from jaxswim._collocation import node_count, waveform_nodes

    d = make_designs(settings["n_wave"])
    args = [jnp.asarray(d[k]) for k in ("omega", "alpha", "delta")]
    out = {}
    fns = {}
    for name, w in wave_drives().items():
        n = jaxswim.default_nodes(EPSILON) if w is None else waveform_nodes(EPSILON, 7)
        f = _wave_fn(w, n)
        t0 = time.perf_counter()
        jax.block_until_ready(f(*args))
        compile_s = time.perf_counter() - t0
        fns[name] = (lambda f=f: jax.block_until_ready(f(*args)))
        V, P, st = map(np.asarray, f(*args))
        Vr, _, str_ = map(np.asarray, _wave_fn(w, n + 16)(*args))
        sw0 = jaxswim.Swimmer.nondimensional(CASE, d["omega"][0], d["alpha"][0], d["delta"][0],
                                             GAMMA, EPSILON)
        nodes = node_count((sw0 if w is None else sw0.replace(waveform=w)).chain(), n)
        out[name] = dict(half_period_nodes=n, collocation_nodes=nodes,
                         unknowns=nodes * 2, first_call_s=compile_s,
                         status_counts=np.bincount(st, minlength=10).tolist(),
                         V_rel_err_vs_n_plus_16=rel_err(V[st == 0], Vr[st == 0]),
                         reference_status_counts=np.bincount(str_, minlength=10).tolist())
        m = settings["n_wave_shooting"]
        diffs = []
        for j in range(m):
            sw = jaxswim.Swimmer.nondimensional(CASE, d["omega"][j], d["alpha"][j],
                                                d["delta"][j], GAMMA, EPSILON)
            sh = jaxswim.shooting_steady_state(sw if w is None else sw.replace(waveform=w))
            diffs.append(abs(float(sh.V) / V[j] - 1))
        out[name]["shooting_max_rel_diff_V"] = max(diffs) if diffs else None
    timed = interleaved_medians(fns, settings["repeats"])
    for name, (t, times) in timed.items():
        out[name].update(seconds=t, times=times, designs=int(d["omega"].size),
                         designs_per_s=d["omega"].size / t)
    sin = out["sinusoid"]["designs_per_s"]
    for name in out:
        out[name]["rate_over_sinusoid"] = out[name]["designs_per_s"] / sin

    # the peer: plain diffrax with the full-period drive, as a naive user would write it
    w = wave_drives()["K=7 all harmonics (full period)"]

    def one(omega, alpha, delta):
        sw = jaxswim.Swimmer.nondimensional(CASE, omega, alpha, delta, GAMMA, EPSILON)
        sw = sw.replace(waveform=w)
        T = 2 * jnp.pi / omega
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(jaxswim.vector_field), diffrax.Tsit5(), 0.0, PERIODS * T,
            1e-3 * T, jnp.zeros(6), args=sw,
            saveat=diffrax.SaveAt(ts=jnp.stack([(PERIODS - 1) * T, PERIODS * T])),
            stepsize_controller=diffrax.PIDController(rtol=1e-9, atol=1e-12),
            max_steps=1_000_000, throw=False)
        return (sol.ys[1, 0] - sol.ys[0, 0]) / T

    k = settings["n_diffrax"]
    f = jax.jit(jax.vmap(one))
    sub = [a[:k] for a in args]
    jax.block_until_ready(f(*sub))
    t, times = median_time(lambda: jax.block_until_ready(f(*sub)), settings["repeats_diffrax"])
    Vd = np.asarray(f(*sub))
    Vc = np.asarray(_wave_fn(w, waveform_nodes(EPSILON, 7) + 16)(*sub)[0])
    out["diffrax Tsit5, K=7 all harmonics, 30 periods"] = dict(
        designs=k, seconds=t, times=times, designs_per_s=k / t,
        V_rel_err_vs_collocation=rel_err(Vd, Vc),
        rate_over_sinusoid=(k / t) / sin)
    return out


HYDRO_BEADS = (4, 8, 12)
#: tabulated drags timed: (kind, spheres per link, Chebyshev nodes)
HYDRO_TABLES = (("interacting", 4, 16), ("interacting", 12, 16), ("interacting", 12, 32),
                ("beads", 12, 32))


def _hydro_fn(hyd, n):
    cfg = jaxswim.Collocation(n=n)

    def one(omega, alpha, delta):
        sw = jaxswim.Swimmer.nondimensional(CASE, omega, alpha, delta, GAMMA, EPSILON)
        ss = jaxswim.steady_state(sw.replace(hydrodynamics=hyd), cfg, throw=False)
        return ss.V, ss.P, ss.status
    return jax.jit(jax.vmap(one))


def _filament_fn(hyd, n):
    cfg = jaxswim.Collocation(n=n)

    def one(sp):
        ch = jaxswim.Chain.filament(16, sp, 2.0, 10.0, epsilon=0.3).replace(hydrodynamics=hyd)
        ss = jaxswim.steady_state(ch, cfg, throw=False)
        return ss.V, ss.P, ss.status
    return jax.jit(jax.vmap(one))


def bench_hydro(settings: dict) -> dict:
    """designs/s of the steady state with each drag model on the same designs (timed in
    alternation), and the relative error of V against 24 spheres per link."""
    H = jaxswim.Hydrodynamics
    d = make_designs(settings["n_hydro"])
    args = [jnp.asarray(d[k]) for k in ("omega", "alpha", "delta")]
    n = jaxswim.default_nodes(EPSILON)
    models = {"rft": H("rft")}
    for kind in ("interacting", "beads"):
        for m in HYDRO_BEADS:
            models[f"{kind}, {m} per link"] = H(kind, m)
    for kind, m, tab in HYDRO_TABLES:
        models[f"{kind}, {m} per link, table {tab}"] = H(kind, m, tab)
    out, fns, direct = {}, {}, {}
    refs = {kind: np.asarray(_hydro_fn(H(kind, 24), n)(*args)[0])
            for kind in ("interacting", "beads")}
    for name, hyd in models.items():
        f = _hydro_fn(hyd, n)
        t0 = time.perf_counter()
        V, P, st = map(np.asarray, jax.block_until_ready(f(*args)))
        out[name] = dict(first_call_s=time.perf_counter() - t0, nodes=n,
                         status_counts=np.bincount(st, minlength=11).tolist())
        if hyd.kind != "rft":
            ok = st == 0
            ok &= np.isfinite(refs[hyd.kind])
            out[name]["V_rel_err_vs_24_per_link"] = (rel_err(V[ok], refs[hyd.kind][ok])
                                                     if ok.any() else None)
        if hyd.table == 0:
            direct[(hyd.kind, hyd.beads)] = V
        elif (hyd.kind, hyd.beads) in direct:  # the table's own error: against no table
            out[name]["V_rel_err_vs_no_table"] = rel_err(V, direct[(hyd.kind, hyd.beads)])
        fns[name] = (lambda f=f: jax.block_until_ready(f(*args)))
    timed = interleaved_medians(fns, settings["repeats"])
    for name, (t, times) in timed.items():
        out[name].update(seconds=t, times=times, designs=int(d["omega"].size),
                         designs_per_s=d["omega"].size / t)
    # the 16-link filament (Sp from 1.5 to 6, Mn 2, delta 10, epsilon 0.3)
    sp = jnp.asarray(np.geomspace(1.5, 6.0, settings["n_hydro_filament"]))
    for name, hyd in (("filament 16 links, rft", H("rft")),
                      ("filament 16 links, interacting, 1 per link", H("interacting", 1)),
                      ("filament 16 links, interacting, 2 per link", H("interacting", 2))):
        f = _filament_fn(hyd, 12)
        t0 = time.perf_counter()
        V, P, st = map(np.asarray, jax.block_until_ready(f(sp)))
        first = time.perf_counter() - t0
        t, times = median_time(lambda f=f: jax.block_until_ready(f(sp)),
                               settings["repeats_diffrax"])
        out[name] = dict(first_call_s=first, seconds=t, times=times, designs=int(sp.size),
                         designs_per_s=sp.size / t, nodes=12,
                         status_counts=np.bincount(st, minlength=10).tolist())
    return out


#: ``--limit``: the timed models and the two references of the many-spheres limit
LIMIT_MODELS = (("rft", 0, 0, False), ("interacting", 12, 16, False),
                ("interacting", 12, 16, True), ("interacting", 16, 16, True),
                ("interacting", 20, 16, True), ("interacting", 24, 16, True))
LIMIT_REFS = ((48, 32), (96, 32))


def _limit_name(kind, m, tab, ext):
    if kind == "rft":
        return "rft"
    return f"{kind}, {m} per link, table {tab}" + (", extrapolated" if ext else "")


def bench_limit(settings: dict) -> dict:
    """designs/s of the interacting two-body steady state with the Richardson-extrapolated
    table (``Hydrodynamics(..., extrapolate=True)``) next to RFT and the plain table, and V's
    relative error against the extrapolated tables at 48 and 96 spheres per link (32 nodes):
    how many digits of the limit of infinitely many spheres V has."""
    H = jaxswim.Hydrodynamics
    d = make_designs(settings["n_hydro"])
    args = [jnp.asarray(d[k]) for k in ("omega", "alpha", "delta")]
    n = jaxswim.default_nodes(EPSILON)
    refs = {}
    for m, tab in LIMIT_REFS:
        t0 = time.perf_counter()
        V, _, st = map(np.asarray, _hydro_fn(H("interacting", m, tab, True), n)(*args))
        refs[m] = np.where(st == 0, V, np.nan)
        log(f"reference: {m} per link extrapolated, {time.perf_counter() - t0:.0f} s")
    out, fns = {}, {}
    out["references agree (48 vs 96 per link)"] = dict(
        V_rel_err=rel_err(refs[48][np.isfinite(refs[96])], refs[96][np.isfinite(refs[96])]))
    for kind, m, tab, ext in LIMIT_MODELS:
        name = _limit_name(kind, m, tab, ext)
        f = _hydro_fn(H(kind, m, tab, ext) if kind != "rft" else H("rft"), n)
        t0 = time.perf_counter()
        V, P, st = map(np.asarray, jax.block_until_ready(f(*args)))
        out[name] = dict(first_call_s=time.perf_counter() - t0, nodes=n,
                         status_counts=np.bincount(st, minlength=12).tolist())
        if kind != "rft":
            for m_ref, ref in refs.items():
                ok = (st == 0) & np.isfinite(ref)
                out[name][f"V_rel_err_vs_{m_ref}"] = rel_err(V[ok], ref[ok])
        fns[name] = (lambda f=f: jax.block_until_ready(f(*args)))
    for name, (t, times) in interleaved_medians(fns, settings["repeats"]).items():
        out[name].update(seconds=t, times=times, designs=int(d["omega"].size),
                         designs_per_s=d["omega"].size / t)
    return out


def limit_markdown(r: dict) -> str:
    lines = ["| drag model (case i, epsilon = 0.4) | designs/s | rate / RFT | V rel. err. vs "
             "48 per link extrapolated (median, max) | vs 96 per link extrapolated (median, "
             "max) | status counts |", "|---|---:|---:|---:|---:|---|"]
    h = r["limit"]
    rft = h["rft"]["designs_per_s"]
    for name, v in h.items():
        if "designs_per_s" not in v:
            continue
        lines.append(f"| {name} | {fmt(v['designs_per_s'])} | {fmt(v['designs_per_s'] / rft)}"
                     f" | {_median_max(v.get('V_rel_err_vs_48'))} | {_median_max(v.get('V_rel_err_vs_96'))}"
                     f" | {v['status_counts']} |")
    agree = h["references agree (48 vs 96 per link)"]["V_rel_err"]
    lines += ["", f"The two references (extrapolated, 32 nodes) differ by {_median_max(agree)} "
              f"(median, max). {r['settings']['n_hydro']} designs of the box, medians of "
              f"{r['settings']['repeats']} repeats timed in alternation; "
              f"{machine_line(r['machine'])}."]
    return "\n".join(lines)


def _median_max(e) -> str:
    """A ``rel_err`` dict as the tables' "median, max" cell ('-' when absent)."""
    return f"{fmt(e['median'])}, {fmt(e['max'])}" if e else "-"


def machine_line(m: dict) -> str:
    """The machine as the separate runs' table footers name it (``machine_info()``)."""
    return (f"{m['cpu_count']} CPU cores, jax {m['jax']} on {m['backend']}, load average at "
            f"start {m['loadavg']}")


def hydro_markdown(r: dict) -> str:
    lines = ["| drag model (case i, epsilon = 0.4) | designs/s | rate / RFT | V rel. err. vs 24 "
             "per link (median, max) | table's V rel. err. vs no table (max) | status counts |",
             "|---|---:|---:|---:|---:|---|"]
    rft = r["hydro"]["rft"]["designs_per_s"]
    for name, v in r["hydro"].items():
        acc = _median_max(v.get("V_rel_err_vs_24_per_link"))
        base = rft if not name.startswith("filament") else \
            r["hydro"]["filament 16 links, rft"]["designs_per_s"]
        tab = v.get("V_rel_err_vs_no_table")
        lines.append(f"| {name} | {fmt(v['designs_per_s'])} | {fmt(v['designs_per_s'] / base)}"
                     f" | {acc} | {fmt(tab['max']) if tab else '-'} | "
                     f"{v['status_counts']} |")
    m = r["machine"]
    lines += ["", f"{r['settings']['n_hydro']} designs of the box, medians of "
              f"{r['settings']['repeats']} repeats timed in alternation; the filament rows: "
              f"{r['settings']['n_hydro_filament']} designs, Sp 1.5 to 6, Mn 2, delta 10, "
              f"epsilon 0.3, its own RFT the base; {machine_line(m)}."]
    return "\n".join(lines)


def wave_markdown(r: dict) -> str:
    full = r["waveform"]["K=7 all harmonics (full period)"]["designs_per_s"]
    lines = ["| drive (case i, epsilon = 0.4 peak) | collocation nodes (unknowns) | designs/s "
             "| rate / sinusoid | full-period K=7 rate / this | V rel. err. vs 16 more nodes "
             "(max) | vs shooting (max) |", "|---|---:|---:|---:|---:|---:|---:|"]
    for name, v in r["waveform"].items():
        nodes = (f"{v['collocation_nodes']} ({v['unknowns']})" if "collocation_nodes" in v
                 else "-")
        acc = (fmt(v["V_rel_err_vs_n_plus_16"]["max"]) if "V_rel_err_vs_n_plus_16" in v
               else fmt(v["V_rel_err_vs_collocation"]["max"]) + " (vs collocation)")
        sh = v.get("shooting_max_rel_diff_V")
        lines.append(f"| {name} | {nodes} | {fmt(v['designs_per_s'])} | "
                     f"{fmt(v['rate_over_sinusoid'])} | {fmt(full / v['designs_per_s'])} | "
                     f"{acc} | {fmt(sh) if sh is not None else '-'} |")
    m = r["machine"]
    lines += ["", f"{r['waveform']['sinusoid']['designs']} designs of the box (diffrax: "
              f"{r['settings']['n_diffrax']}), medians of {r['settings']['repeats']} repeats "
              f"timed in alternation; {machine_line(m)}."]
    return "\n".join(lines)


def write_wave_readme(table: str) -> None:
    block = f"{WAVE_BEGIN}\n{table}\n{WAVE_END}"
    text = README.read_text()
    if WAVE_BEGIN in text and WAVE_END in text:
        head, rest = text.split(WAVE_BEGIN, 1)
        text = head + block + rest.split(WAVE_END, 1)[1]
    else:
        text = (text.rstrip("\n") + "\n\n## Field waveforms (`steady_state.py --waveform`)\n\n"
                "The steady state of a K = 7 drive against the sinusoid's fast path on the "
                "same designs: the square-wave truncation (odd harmonics, half period) and a "
                "shape with even harmonics (full period: twice the nodes, twice the unknowns "
                "per node row, about 8 times the dense LU).\n\n" + block + "\n")
    README.write_text(text)


def _separate_run(key, stem, bench, markdown_fn, settings, args, readme=None) -> None:
    """One of the separate comparisons (``--waveform``, ``--hydrodynamics``): run ``bench``,
    print its table, write ``results/<stem>[_quick].json`` and, on a full run, ``readme``."""
    r = dict(settings=settings, machine=machine_info(),
             source=source_info(Path(jaxswim.__file__).parent))
    t0 = time.perf_counter()
    r[key] = bench(settings)
    r["total_runtime_s"] = time.perf_counter() - t0
    table = markdown_fn(r)
    print(table)
    out = args.output or RESULTS.with_name(stem + ("_quick" if args.quick else "") + ".json")
    out.write_text(json.dumps(_jsonable(r), indent=2) + "\n")
    log(f"wrote {out}")
    if readme is not None and not args.quick:
        readme(table)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="small sizes for a smoke test; writes results/steady_state_quick.json "
                        "and leaves README.md alone")
    p.add_argument("--output", type=Path, default=None, help="JSON results path")
    p.add_argument("--compile-probe", metavar="N,CHUNK,REPEATS", help=argparse.SUPPRESS)
    p.add_argument("--waveform", action="store_true",
                   help="only the field-waveform comparison (K = 7, full and half period, "
                   "against the sinusoid); writes results/steady_state_waveform.json")
    p.add_argument("--hydrodynamics", action="store_true",
                   help="only the drag-model comparison (RFT, beads, interacting); writes "
                   "results/steady_state_hydrodynamics.json")
    p.add_argument("--limit", action="store_true",
                   help="only the interacting model's many-spheres limit (Richardson-"
                   "extrapolated tables against RFT and the plain table); writes "
                   "results/steady_state_limit.json")
    args = p.parse_args(argv)
    if args.limit:
        settings = dict(QUICK if args.quick else FULL, quick=args.quick,
                        n_hydro=8 if args.quick else 64, repeats=3)
        _separate_run("limit", "steady_state_limit", bench_limit, limit_markdown, settings,
                      args)
        return
    if args.hydrodynamics:
        settings = dict(QUICK if args.quick else FULL, quick=args.quick,
                        n_hydro=16 if args.quick else 64,
                        n_hydro_filament=4 if args.quick else 16)
        settings.update(repeats=3)
        _separate_run("hydro", "steady_state_hydrodynamics", bench_hydro, hydro_markdown,
                      settings, args)
        return
    if args.waveform:
        settings = dict(QUICK if args.quick else FULL, quick=args.quick,
                        n_wave=64 if args.quick else 512,
                        n_wave_shooting=1 if args.quick else 3)
        if not args.quick:  # diffrax at ~2 designs/s: 16 designs, 3 repeats
            settings.update(n_diffrax=16, repeats=5, repeats_diffrax=3)
        _separate_run("waveform", "steady_state_waveform", bench_waveform, wave_markdown,
                      settings, args, write_wave_readme)
        return

    if args.compile_probe:  # internal: run in a fresh interpreter by bench_compile
        n, chunk, reps = map(int, args.compile_probe.split(","))
        print(json.dumps(compile_probe(n, chunk, reps)))
        return

    settings = dict(QUICK if args.quick else FULL, quick=args.quick)
    out = args.output or (RESULTS.with_name("steady_state_quick.json") if args.quick
                          else RESULTS)
    t0 = time.perf_counter()
    r = run(settings)
    r["total_runtime_s"] = time.perf_counter() - t0
    table = markdown(r)
    print(table)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(_jsonable(r), indent=2) + "\n")
    log(f"wrote {out} (total {r['total_runtime_s']:.0f} s)")
    if not args.quick:
        write_readme(table)
        log(f"updated {README}")


if __name__ == "__main__":
    main()
