"""A flexible tail in space under a conical field: the vmapped synchronous relative
equilibrium (``steady_state_in_space``) against a diffrax time integration from rest to
the same accuracy, side by side in one run.

The designs: ``B`` head-driven 16-link tails (``Chain.filament``: ``delta = 5``, ``mn = 0``,
random ``sp`` in [2.5, 4], ``mh`` in [3, 6], cone angle in [0.5, 1.2], seeded) under a
field turning at ``omega = 0.1``, below their step-out. The peer integrates the same chain
in the lab frame from rest (``simulate_in_space``, diffrax, every link and the cargo as a
quaternion) for the design that settles fastest (the largest decay rate ``-max Re``
of the equilibrium's eigenvalues), for as many field periods as a decay by ``e^-20``
takes, and reads ``V`` from the last one; its error
against the equilibrium's ``V`` is measured and reported, so that "the same accuracy" is a
number. The tail is stiff (its bending rates grow like ``N^4``, near 1e4 omega here), so
the peer is an implicit solver (diffrax Kvaerno5, one design: it takes minutes); an
explicit one (Tsit5) took 214 268 steps and 97 s for a quarter period at ``rtol = 1e-10``
(Kvaerno5: 6738 steps, 25 s).

    python benchmarks/chain_space.py [--quick]

Writes ``benchmarks/results/chain_space.json`` and the ``chain-space`` section of
``benchmarks/README.md``. Each rate is the median of ``REPEATS`` timed calls after one
untimed (compiling) call.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
REPEATS = 3
LINKS = 16
OMEGA = 0.1


def designs(B, seed=0):
    import jax
    import jax.numpy as jnp
    import numpy as np

    import jaxswim as js

    rng = np.random.default_rng(seed)
    sp = jnp.asarray(rng.uniform(2.5, 4.0, B))
    mh = jnp.asarray(rng.uniform(3.0, 6.0, B))
    cone = jnp.asarray(rng.uniform(0.5, 1.2, B))
    from jaxswim._chain_space import _flatten

    ch = jax.vmap(lambda s, m: js.Chain.filament(LINKS, s, 0.0, 5.0, mh=m))(sp, mh)
    return _flatten(ch, js.RotatingField(1.0, jnp.full(B, OMEGA), cone), (B,))


def integration_peer(solver, rtol, periods):
    """The time integration from rest, vmapped: ``V`` over the last of ``periods``."""
    import diffrax
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    from jaxswim import _chain3d as C

    T = 2 * jnp.pi / OMEGA

    def one(ch, f):
        y0 = C.planar_state(ch, jnp.zeros(LINKS + 3))
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(C.vector_field3d), solver, 0.0, periods * T, dt0=None, y0=y0,
            args=(ch, f, C.TWIST_RATIO, 1.0),
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-2),
            saveat=diffrax.SaveAt(ts=jnp.array([(periods - 1) * T, periods * T])),
            max_steps=2_000_000, throw=False)
        return (sol.ys[1, 2] - sol.ys[0, 2]) / T, sol.stats["num_steps"]

    return eqx.filter_jit(jax.vmap(one))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="smaller batches")
    args = p.parse_args(argv)

    import diffrax
    import jax
    import numpy as np

    import jaxswim as js
    from _common import machine, replace_section, source_info, timed

    B = 32 if args.quick else 128
    B_peer = 1  # a diffrax solve of one design takes minutes
    ch, f = designs(B)
    t_eq, all_eq = timed(lambda: js.steady_state_in_space(ch, f).V, REPEATS)
    ss = js.steady_state_in_space(ch, f)
    ok = np.asarray(ss.status) == 0
    # the peer's design: the converged one that settles fastest (the largest decay rate
    # -max Re(eigenvalue)), integrated for as many periods as a decay by e^-20 takes
    rate = np.where(ok, -np.max(np.real(np.asarray(ss.eigenvalues)), axis=-1), -np.inf)
    pick = np.argsort(-rate)[:B_peer]
    T = 2 * np.pi / OMEGA
    periods = int(np.ceil(20.0 / (float(np.min(rate[pick])) * T))) + 1
    sub = jax.tree_util.tree_map(lambda x: x[pick], (ch, f))
    ss_sub = jax.tree_util.tree_map(lambda x: x[pick], ss)
    rows = []
    for name, solver, rtol in (("Kvaerno5", diffrax.Kvaerno5(), 1e-8),):
        peer = integration_peer(solver, rtol, periods)
        t_peer, all_peer = timed(lambda: peer(*sub)[0], repeats=1)
        V_peer, steps = peer(*sub)
        err = np.abs(np.asarray(V_peer) / np.asarray(ss_sub.V) - 1)
        rows.append(dict(solver=name, rtol=rtol, periods=periods,
                         decay_rate=float(np.min(rate[pick])), designs=B_peer,
                         median_s=t_peer, times_s=all_peer, designs_per_s=B_peer / t_peer,
                         median_rel_error=float(np.median(err)),
                         max_rel_error=float(np.max(err)),
                         median_steps=float(np.median(np.asarray(steps)))))
        print(rows[-1], flush=True)
    rate = B / t_eq
    out = dict(
        machine=machine(),
        source=source_info(os.path.join(HERE, "..", "jaxswim")),
        links=LINKS,
        equilibrium=dict(designs=B, median_s=t_eq, times_s=all_eq, designs_per_s=rate,
                         converged=int(np.sum(ok)),
                         median_steps=float(np.median(np.asarray(ss.steps))),
                         max_steps=int(np.max(np.asarray(ss.steps))),
                         max_residual=float(np.max(np.asarray(ss.residual)[ok]))),
        integration=rows,
        ratio=[rate / r["designs_per_s"] for r in rows])
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "chain_space.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"wrote {path}")
    eq = out["equilibrium"]
    lines = [f"A {LINKS}-link tail in space under a conical field, {B} random head-driven "
             f"designs (`python benchmarks/chain_space.py`; {out['machine']['cpus']} CPUs, "
             f"jax {jax.__version__}; median of {REPEATS}):", "",
             "| method | designs/s | error of V |", "|---|---|---|",
             f"| relative equilibrium (pseudo-transient from rest, vmapped) | {rate:.4g} | "
             f"residual <= {eq['max_residual']:.1e} ({eq['converged']}/{B} converged; "
             f"steps median {eq['median_steps']:g}, max {eq['max_steps']}) |"]
    for r, q in zip(rows, out["ratio"]):
        lines.append(f"| diffrax {r['solver']} from rest, {r['periods']} periods (decay rate "
                     f"{r['decay_rate']:.3g}), rtol "
                     f"{r['rtol']:g} (vmapped, {r['designs']} designs) | "
                     f"{r['designs_per_s']:.3g} ({q:.0f}x slower) | median "
                     f"{r['median_rel_error']:.1e}, max {r['max_rel_error']:.1e} |")
    lines.append("")
    lines.append("The issue's target is 200 designs/s for this problem.")
    replace_section(Path(HERE, "README.md"), "<!-- chain-space:begin -->",
                    "<!-- chain-space:end -->", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
