"""The rigid helix under a rotating field: a vmapped synchronous steady state (relative
equilibrium by Newton on SO(3)) against a vmapped diffrax time integration from rest to the
same accuracy, side by side in one run.

The designs: ``B`` helices with random radius, pitch, turns, cargo and moment direction
(seeded), each at 0.5 of its step-out frequency with the axis held on e_z (synchronous,
all but the few the table counts: those are timed too, and left out of the error columns). The peer is
the same rotating-frame dynamics integrated from rest (diffrax Tsit5, ``rtol = 1e-10``) for
``SETTLE`` magnetic times, the speed read at the end: its error against the equilibrium's
speed is measured and reported, so that "the same accuracy" is a number, not a claim.

    python benchmarks/helix.py [--quick]

Writes ``benchmarks/results/helix.json`` and the ``helix`` section of
``benchmarks/README.md``. Each rate is the median of ``REPEATS`` timed calls after one
untimed (compiling) call.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
REPEATS = 5


def designs(B, seed=0):
    import jax.numpy as jnp
    import numpy as np

    import jaxswim as js
    from jaxswim import _helix as H

    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.5, 1.5, B)
    pitch = rng.uniform(1.5, 6.0, B)
    turns = rng.uniform(1.0, 6.0, B)
    cargo = rng.uniform(0.0, 1.0, B)
    phi = rng.uniform(0, 2 * np.pi, B)
    tilt = rng.uniform(-0.3, 0.3, B)
    moment = np.stack([np.cos(phi), np.sin(phi), tilt], axis=1)
    h = js.Helix(jnp.asarray(radius), jnp.asarray(pitch), jnp.asarray(turns),
                 jnp.full(B, 3.0), cargo=jnp.asarray(cargo), moment=jnp.asarray(moment),
                 mu=jnp.ones(B))
    # 0.5 of the step-out frequency with the axis held on e_z (B0 = 1)
    import jax

    unit = js.RotatingField(1.0, 1.0)
    est = jax.vmap(lambda hh: H._estimated_step_out(H._body(hh), unit))(h)
    return H._flatten(h, js.RotatingField(1.0, 0.5 * est), (B,))


def integration_peer(settle):
    """The time integration from rest, vmapped: the speed at the end of ``settle``
    magnetic times of the rotating-frame dynamics."""
    import diffrax
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    from jaxswim import _helix as H
    from jaxswim._so3 import quat_rate, quat_to_matrix

    def one(h, f):
        body = H._body(h)
        rate = H._magnetic_rate(body, f)
        ez = jnp.array([0.0, 0.0, 1.0])

        def vf(t, q, args):
            _, W, _ = H._twist(body, quat_to_matrix(q), f.rotating_frame())
            return quat_rate(q, W - f.omega * ez) + (rate + f.omega) * (1 - q @ q) * q

        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vf), diffrax.Tsit5(), 0.0, settle / rate, dt0=None,
            y0=jnp.array([1.0, 0.0, 0.0, 0.0]),
            stepsize_controller=diffrax.PIDController(rtol=1e-10, atol=1e-12),
            max_steps=1_000_000)
        U, _, _ = H._twist(body, quat_to_matrix(sol.ys[-1]), f.rotating_frame())
        return U[2], sol.stats["num_steps"]

    return eqx.filter_jit(jax.vmap(one))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="smaller batches")
    args = p.parse_args(argv)

    import jax
    import numpy as np

    import jaxswim as js
    from _common import machine, replace_section, source_info, timed

    B = 256 if args.quick else 2048
    B_peer = 32 if args.quick else 128
    h, f = designs(B)
    t_sync, all_sync = timed(lambda: js.helix_steady_state(h, f, asynchronous=False).V, REPEATS)
    ss = js.helix_steady_state(h, f, asynchronous=False)
    ok = np.asarray(ss.synchronous)
    hp, fp = jax.tree_util.tree_map(lambda x: x[:B_peer], (h, f))
    rows = []
    for settle in (200.0, 800.0, 3200.0):
        peer = integration_peer(settle)
        t_peer, all_peer = timed(lambda: peer(hp, fp)[0], REPEATS)
        V_peer, steps = peer(hp, fp)
        err = np.abs(np.asarray(V_peer) / np.asarray(ss.V[:B_peer]) - 1)[ok[:B_peer]]
        rows.append(dict(settle_magnetic_times=settle, designs=B_peer, median_s=t_peer,
                         times_s=all_peer, designs_per_s=B_peer / t_peer,
                         median_rel_error=float(np.median(err)),
                         max_rel_error=float(np.max(err)),
                         median_steps=float(np.median(np.asarray(steps)))))
    rate_sync = B / t_sync
    out = dict(
        machine=machine(),
        source=source_info(os.path.join(HERE, "..", "jaxswim")),
        synchronous=dict(designs=B, median_s=t_sync, times_s=all_sync,
                         designs_per_s=rate_sync, synchronous_fraction=float(np.mean(ok)),
                         not_synchronous=int(np.sum(~ok)),
                         not_synchronous_status=[str(n) for n in
                                                 np.asarray(ss.status_name())[~ok]],
                         max_residual=float(np.max(np.asarray(ss.residual)[ok]))),
        integration=rows,
        ratio=[rate_sync / r["designs_per_s"] for r in rows])
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "helix.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"wrote {path}")
    lines = [f"Rigid helix under a rotating field, {B} random synchronous designs "
             f"(`python benchmarks/helix.py`; {out['machine']['cpus']} CPUs, "
             f"jax {jax.__version__}; median of {REPEATS}):", "",
             "| method | designs/s | error of V |", "|---|---|---|",
             f"| relative equilibrium (Newton on SO(3), vmapped) | {rate_sync:.4g} | "
             f"residual <= {out['synchronous']['max_residual']:.1e} "
             f"({B - out['synchronous']['not_synchronous']}/{B} synchronous) |"]
    for r, q in zip(rows, out["ratio"]):
        lines.append(f"| diffrax from rest, {r['settle_magnetic_times']:g} magnetic times "
                     f"(vmapped, {r['designs']} designs) | {r['designs_per_s']:.4g} "
                     f"({q:.0f}x slower) | median {r['median_rel_error']:.1e}, max "
                     f"{r['max_rel_error']:.1e} |")
    replace_section(Path(HERE, "README.md"), "<!-- helix:begin -->", "<!-- helix:end -->", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
