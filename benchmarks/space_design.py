"""Designing a flexible tail in space: ``optimize_in_space`` against SciPy's L-BFGS-B on the
same objective, side by side in one run.

The problem: Gao's swimmer with ``LINKS`` links (``Chain.filament``: ``delta = 9.28``,
``mn = 0``, ``gamma = 3``, its head's moment ``mh = M sp^4`` with ``M`` from its SI data at
10 Hz), the stiffness ``sp`` and the cone angle free, the moments and the field held
(``hold_moments``), from ``sp = 2.5`` and a cone of 1.2 rad; the objective is ``log |V|`` of
the synchronous state at 10 Hz. The peers are what a user would write without jaxswim's
design solver: ``scipy.optimize.minimize(method="L-BFGS-B")`` in the same log-parameters
and bounds, on a jitted ``steady_state_in_space``, with

- ``scipy-fd``: SciPy's own finite-difference gradient (2-point, its default step), and
- ``scipy-grad``: the exact gradient by ``jax.value_and_grad`` (reverse mode through the
  equilibrium's implicit function), jitted;

both with jaxswim's stopping rule (the projected gradient at most 1e-8: ``STOP``).

Each method's optimum (``sp``, cone, ``|V|``), its iterations and objective evaluations,
and its distance from jaxswim's optimum are recorded; the times are medians of
``REPEATS`` calls after one untimed (compiling) call.

    python benchmarks/space_design.py [--links N]

Writes ``benchmarks/results/space_design.json`` and the ``space-design`` section of
``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
REPEATS = 3
SP0, CONE0 = 2.5, 1.2
#: SciPy's stopping rule set to jaxswim's: the projected gradient of ``log |V|`` in the
#: log-parameters at most 1e-8 (``gtol``), no stop on a small fall of the objective
STOP = dict(maxiter=100, ftol=0.0, gtol=1e-8)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--links", type=int, default=16, help="links of the tail (default 16)")
    args = p.parse_args(argv)

    import jax
    import jax.numpy as jnp
    import numpy as np
    import scipy.optimize as so

    import jaxswim as js
    from _common import machine, replace_section, source_info, timed
    from jaxswim._experiments.conical import GAO, scales

    N = args.links
    _, speed, M = scales()
    start = dict(sp=SP0, mn=0.0, mh=M * SP0**4, delta=GAO["delta"], gamma=GAO["gamma"])
    field = js.RotatingField(1.0, 1.0, CONE0)
    family = js.Filament(N)

    def ours():
        return js.optimize_in_space(family, field, start, free="sp,cone", hold_moments=True)

    t_ours, all_ours = timed(lambda: ours().value, REPEATS)
    res = ours()
    rows = [dict(method="jaxswim optimize_in_space (L-BFGS, exact implicit gradients)",
                 median_s=t_ours, times_s=all_ours, sp=res.design["sp"],
                 cone=res.design["cone"], V=abs(res.V), iterations=res.iterations,
                 evaluations=res.evaluations, converged=res.converged)]
    print(rows[-1], flush=True)

    def neg_log_speed(x):
        sp, cone = jnp.exp(x[0]), jnp.exp(x[1])
        ch = js.Chain.filament(N, sp, 0.0, GAO["delta"], mh=M * sp**4, gamma=GAO["gamma"])
        ss = js.steady_state_in_space(ch, js.RotatingField(1.0, 1.0, cone))
        return -jnp.log(jnp.abs(ss.V))

    f = jax.jit(neg_log_speed)
    fg = jax.jit(jax.value_and_grad(neg_log_speed))
    x0 = np.log([SP0, CONE0])
    bounds = [(math.log(SP0 / 10), math.log(SP0 * 10)),
              (math.log(CONE0 / 10), math.log(min(CONE0 * 10, math.pi)))]
    peers = {
        "scipy-fd": lambda: so.minimize(lambda x: float(f(jnp.asarray(x))), x0,
                                        method="L-BFGS-B", bounds=bounds,
                                        options=STOP),
        "scipy-grad": lambda: so.minimize(
            lambda x: tuple(np.asarray(v, float) for v in fg(jnp.asarray(x))), x0,
            jac=True, method="L-BFGS-B", bounds=bounds, options=STOP),
    }
    label = {"scipy-fd": "SciPy L-BFGS-B, finite-difference gradients",
             "scipy-grad": "SciPy L-BFGS-B, jax.value_and_grad (reverse mode)"}
    for name, run in peers.items():
        t, all_t = timed(lambda: run().fun, REPEATS)
        r = run()
        sp, cone = np.exp(r.x)
        rows.append(dict(method=label[name], median_s=t, times_s=all_t, sp=float(sp),
                         cone=float(cone), V=float(np.exp(-r.fun)), iterations=int(r.nit),
                         evaluations=int(r.nfev), converged=bool(r.success),
                         message=str(r.message)))
        print(rows[-1], flush=True)
    for r in rows:
        r["ratio_to_jaxswim"] = r["median_s"] / t_ours
        r["dsp"] = r["sp"] / res.design["sp"] - 1
        r["dcone"] = r["cone"] / res.design["cone"] - 1
        r["dV"] = r["V"] / abs(res.V) - 1
    out = dict(machine=machine(), source=source_info(os.path.join(HERE, "..", "jaxswim")),
               links=N, start=dict(sp=SP0, cone=CONE0), M=M, speed_unit_m_s=speed,
               methods=rows)
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "space_design.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"wrote {path}")
    lines = [f"Gao's swimmer, {N} links: the stiffness and cone angle of the fastest tail at "
             f"10 Hz, moments held, from Sp {SP0:g} and cone {CONE0:g} "
             f"(`python benchmarks/space_design.py`; {out['machine']['cpus']} CPUs, jax "
             f"{jax.__version__}; median of {REPEATS}):", "",
             "| method | seconds | x jaxswim | iterations / evaluations | converged | Sp, cone "
             "| |V| [µm/s] | off jaxswim's optimum (Sp, cone, V) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['method']} | {r['median_s']:.3g} | {r['ratio_to_jaxswim']:.2f} | "
                     f"{r['iterations']} / {r['evaluations']} | "
                     f"{'yes' if r['converged'] else 'no: ' + r.get('message', '')} | "
                     f"{r['sp']:.5g}, "
                     f"{r['cone']:.5g} | {r['V'] * speed * 1e6:.5g} | {r['dsp']:.1e}, "
                     f"{r['dcone']:.1e}, {r['dV']:.1e} |")
    replace_section(Path(HERE, "README.md"), "<!-- space-design:begin -->",
                    "<!-- space-design:end -->", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
