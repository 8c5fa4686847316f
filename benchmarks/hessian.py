"""Second derivatives through the periodic steady state: cost and accuracy.

For one design of each of the paper's three cases (and a 4-link filament), the Hessian of
``(V, X, P, eta)`` in the three design parameters by ``jax.jacfwd(jax.jacrev(.))`` through the
implicit-function rule (``docs/theory/steady-state.md``, "Derivatives"), against

- central differences of the exact gradient (relative step 1e-4), and
- the old first-order-only rule (one Newton correction under ``stop_gradient``), rebuilt here
  for comparison: its Hessian is what jaxswim returned before,

with the time of a vmapped value, value-and-gradient and Hessian over 64 designs (medians of 5
after a warm-up). Results: ``benchmarks/results/hessian.json`` and the section between the
``hessian`` markers of ``benchmarks/GRADIENTS.md``.

    python benchmarks/hessian.py
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxswim as js  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "hessian.json"
DOC = HERE / "GRADIENTS.md"
BEGIN, END = "<!-- hessian:begin -->", "<!-- hessian:end -->"
EPS = 0.3
DESIGNS = {"i": (0.5, 10.0, 2.0), "ii": (0.5, 2.0, 2.0), "iii": (0.5, 2.0, 2.0),
           "filament-4": (3.0, 2.0, 10.0)}
NAMES = ("V", "X", "P", "eta")


def metrics_fn(key):
    config = js.Collocation(n=js.default_nodes(EPS))
    if key.startswith("filament"):
        links = int(key.split("-")[1])

        def f(x):
            ss = js.steady_state(js.Chain.filament(links, sp=x[0], mn=x[1], delta=x[2],
                                                   epsilon=EPS), config)
            return jnp.stack([ss.V, ss.X, ss.P, ss.eta])
        return f

    def f(x):
        return jnp.stack(js.nondimensional_metrics(key, x[0], x[1], x[2], 3.0, EPS,
                                                   config=config)[:4])
    return f


def old_rule_hessian(key, x):
    """The Hessian the pre-custom_jvp rule gave: the orbit frozen, one Newton correction with
    the last Jacobian under stop_gradient (first derivatives exact, second ones not)."""
    from jaxswim._collocation import (_dense_jacobian, _linearise, _residual,
                                      differentiation_matrix)
    from jaxswim._dynamics import _state, dissipation, magnetic_power, rates_given_angle_rates
    from jaxswim._metrics import make_steady_state
    assert not key.startswith("filament")
    n = js.default_nodes(EPS)
    tau = jnp.asarray(np.pi * np.arange(n) / n)
    D = differentiation_matrix(n)

    def f(p):
        sw = js.Swimmer.nondimensional(key, p[0], p[1], p[2], 3.0, EPS).chain()
        _, A_c, *_ = js.periodic_orbit(jax.lax.stop_gradient(sw), n)
        A_c = jax.lax.stop_gradient(A_c)
        psis = sw.epsilon * jnp.sin(tau)
        sg = jax.lax.stop_gradient
        _, Jf = _linearise(sg(sw), A_c, D, sg(psis))
        J = sg(_dense_jacobian(sg(sw.omega), D, Jf))
        R = _residual(sw, A_c, D, psis)
        A = A_c - jnp.linalg.solve(J, R.reshape(-1)).reshape(A_c.shape)
        Adot = sw.omega * (D @ A)

        def node(a, adot, ps):
            q = _state(a)
            qd = rates_given_angle_rates(sw, a, adot, ps)
            return jnp.stack([qd[0], magnetic_power(sw, q, qd, ps), dissipation(sw, q, qd)])
        m = jnp.mean(jax.vmap(node)(A, Adot, psis), axis=0)
        ss = make_steady_state(sw, V=m[0], P=m[1], P_dissipation=m[2], residual=0.0,
                               status=jnp.asarray(0, jnp.int32), method="old")
        return jnp.stack([ss.V, ss.X, ss.P, ss.eta])

    return np.asarray(jax.jit(jax.jacfwd(jax.jacrev(f)))(jnp.asarray(x)))


def central(fn, x, rel_step=1e-4):
    cols = []
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = rel_step * abs(x[i])
        cols.append((np.asarray(fn(jnp.asarray(x + e))) - np.asarray(fn(jnp.asarray(x - e))))
                    / (2 * e[i]))
    return np.stack(cols, axis=-1)


def timed(fn, arg, repeats=5):
    jax.block_until_ready(fn(arg))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(arg))
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main():
    t_start = time.perf_counter()
    out = {"epsilon": EPS, "designs": {}, "machine": dict(
        cpu_count=os.cpu_count(), jax=jax.__version__, backend=jax.default_backend(),
        loadavg=[round(v, 2) for v in os.getloadavg()])}
    rng = np.random.default_rng(0)
    for key, x0 in DESIGNS.items():
        print(f"{key} ...", flush=True)
        f = metrics_fn(key)
        x = np.asarray(x0)
        H = np.asarray(jax.jit(jax.jacfwd(jax.jacrev(f)))(jnp.asarray(x)))
        H_fd = central(jax.jit(jax.jacrev(f)), x)
        row = {"x": list(x0), "hessian_V": H[0].tolist()}
        row["rel_err_vs_fd"] = {
            k: float(np.max(np.abs(H[i] - H_fd[i])) / np.max(np.abs(H_fd[i])))
            for i, k in enumerate(NAMES)}
        if not key.startswith("filament"):
            H_old = old_rule_hessian(key, x)
            row["old_rule_rel_err_vs_fd"] = {
                k: float(np.max(np.abs(H_old[i] - H_fd[i])) / np.max(np.abs(H_fd[i])))
                for i, k in enumerate(NAMES)}
        # cost over 64 designs near x (vmapped)
        X = jnp.asarray(x * np.exp(rng.uniform(-0.1, 0.1, (64, 3))))
        t_v = timed(jax.jit(jax.vmap(f)), X)
        t_g = timed(jax.jit(jax.vmap(jax.value_and_grad(lambda y: f(y)[0]))), X)
        t_h = timed(jax.jit(jax.vmap(jax.hessian(lambda y: f(y)[0]))), X)
        row["seconds_64"] = {"value": t_v, "value_and_grad": t_g, "hessian_V": t_h}
        row["cost_over_value"] = {"value_and_grad": t_g / t_v, "hessian_V": t_h / t_v}
        out["designs"][key] = row
        print(f"    rel. err. vs fd: {row['rel_err_vs_fd']}; cost/value: "
              f"{row['cost_over_value']}", flush=True)
    out["total_seconds"] = time.perf_counter() - t_start
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=1))
    write_doc(out)


def write_doc(out):
    lines = ["## Hessians (`python benchmarks/hessian.py`)", "",
             f"Hessian of (V, X, P, eta) in the three design parameters at epsilon = "
             f"{out['epsilon']} by `jax.jacfwd(jax.jacrev(.))`: its largest error relative to "
             "the largest entry, against central differences of the exact gradient "
             "(relative step 1e-4); the same for the old first-order-only rule (one Newton "
             "correction under `stop_gradient`); and the cost of a vmapped value-and-gradient "
             "and Hessian of V over 64 designs, relative to the value alone.", "",
             "| design | x | rel. err. V / X / P / eta | old rule, V / P | "
             "value+grad / value | Hessian / value |", "|---|---|---|---|---:|---:|"]
    for k, r in out["designs"].items():
        e, old, c = r["rel_err_vs_fd"], r.get("old_rule_rel_err_vs_fd"), r["cost_over_value"]
        lines.append(f"| {k} | {tuple(r['x'])} | " + " / ".join(f"{e[n]:.1e}" for n in NAMES)
                     + " | " + (f"{old['V']:.1e} / {old['P']:.1e}" if old else "-")
                     + f" | {c['value_and_grad']:.2f} | {c['hessian_V']:.2f} |")
    m = out["machine"]
    lines += ["", f"Machine: {m['cpu_count']} CPU cores, jax {m['jax']} on {m['backend']}, "
              f"load average at start {m['loadavg']}; total run {out['total_seconds']:.0f} s."]
    from _common import replace_section

    replace_section(DOC, BEGIN, END, "\n".join(lines), default="# Gradients\n")


if __name__ == "__main__":
    sys.exit(main())
