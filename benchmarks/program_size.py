"""The size of jaxswim's traced programs, and the time to trace and to compile them, for
this tree and (optionally) a git revision side by side in one run.

Tracing is most of a repeated call (the compilation cache skips only compiling), and
compiling is most of a first one; both grow with the number of jaxpr equations, which the
leading order's nested derivatives multiply. Each program is measured in a fresh process
(no program of another in memory), for:

- ``case-i``: the leading order of Table I's case (i) (the main job's objective) and its
  gradient in ``(omega, alpha, delta)``, the loop's program;
- ``filament-8``: the 8-link RFT filament's leading order and gradient in ``(sp, mn, delta)``;
- ``beads-3``: the 3-link filament under the bead model (3 spheres per link), the same;
- ``space-4``: the 4-link Gao-like tail's synchronous state in space under a conical field
  (``steady_state_in_space``: Newton on SO(3), implicit derivatives) and its gradient in
  ``(sp, mh, cone)``, the program of ``optimize_in_space``'s loop.

Counted: the equations of the jaxpr, nested ones included; the seconds of ``make_jaxpr``
(tracing) and of lowering plus compiling (``jit(...).lower(...).compile()``, no cache).

    python benchmarks/program_size.py [--against REV] [--engine ROUNDS]

writes ``results/program_size.json`` and prints a markdown table. With ``--against``,
``REV`` is checked out in a temporary git worktree and measured by the same code. With
``--engine``, a smaller program must not be a slower one: the compiled steady-state engine's
rate (``steady_state_batch``, warm: 4096 designs of the paper's swimmer, median of 5 calls;
256 of the 16-link filament, median of 3) is measured in fresh processes, alternating
between the trees, ``ROUNDS`` times each.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PROGRAMS = [f"{m} {w}" for m in ("case-i", "filament-8", "beads-3", "space-4")
            for w in ("V", "grad")]


def _count(jaxpr) -> int:
    n = 0
    for e in jaxpr.eqns:
        n += 1
        for p in e.params.values():
            for q in (p if isinstance(p, (list, tuple)) else [p]):
                if hasattr(q, "jaxpr") and hasattr(q.jaxpr, "eqns"):
                    n += _count(q.jaxpr)
                elif hasattr(q, "eqns"):
                    n += _count(q)
    return n


def measure(program: str) -> dict:
    """One program, in this process (called by the child processes)."""
    import jax
    import jax.numpy as jnp

    import jaxswim as js
    from jaxswim._design import PaperCase

    model, what = program.split()
    body = {"sp": 3.0, "mn": 2.0, "delta": 10.0}

    def leading(chain):  # every objective the optimiser can pick, at the leading order
        lo = js.leading_order(chain)
        return lo.V + lo.eta + lo.X

    def filament(fam):
        return lambda x: leading(fam.chain({"sp": x[0], "mn": x[1], "delta": x[2], "mh": 0.0,
                                            "kappa0": 2.0, "gamma": 3.0, "epsilon": 0.0}))

    def space(x):
        ch = js.Filament(4).chain({"sp": x[0], "mn": 0.0, "mh": x[1], "delta": 9.28,
                                   "kappa0": 2.0, "gamma": 3.0, "epsilon": 0.0})
        ss = js.steady_state_in_space(ch, js.RotatingField(1.0, 1.0, x[2]))
        return ss.V + ss.eta

    V, x = {
        "case-i": (lambda x: leading(PaperCase.chain_of_case(
            0, {"omega": x[0], "alpha": x[1], "delta": x[2], "gamma": 3.0, "epsilon": 0.0})),
            [0.5, 10.0, 2.0]),
        "filament-8": (filament(js.Filament(8)), list(body.values())),
        "beads-3": (filament(js.Filament(3, js.Hydrodynamics("beads", beads=3))),
                    list(body.values())),
        "space-4": (space, [2.5, 97.65625, 1.2]),
    }[model]
    x = jnp.array(x)
    fn = V if what == "V" else jax.grad(V)
    t = time.perf_counter()
    jaxpr = jax.make_jaxpr(fn)(x)
    trace = time.perf_counter() - t
    t = time.perf_counter()
    jax.jit(fn).lower(x).compile()
    compile_s = time.perf_counter() - t
    return dict(program=program, equations=_count(jaxpr.jaxpr), trace_s=round(trace, 2),
                lower_compile_s=round(compile_s, 2))


def engine_rate() -> dict:
    """Designs per second of the warm steady-state engine, in this process (medians of
    :func:`_common.timed`)."""
    import numpy as np

    import jaxswim as js
    from _common import timed

    rng = np.random.default_rng(0)
    n = 4096
    omega = np.exp(rng.uniform(np.log(0.05), np.log(2.0), n))
    alpha, delta = np.exp(rng.uniform(0.0, np.log(30.0), n)), rng.uniform(0.5, 5.0, n)
    sp, mn = rng.uniform(1.0, 10.0, 256), rng.uniform(0.5, 8.0, 256)
    out = {}
    for name, size, reps, call in (
            ("paper swimmer", n, 5,
             lambda: js.steady_state_batch("i", omega, alpha, delta, 3.0, 0.4)),
            ("16-link filament", 256, 3,
             lambda: js.steady_state_batch(js.Filament(16), sp=sp, mn=mn, delta=10.0,
                                           epsilon=0.3))):
        out[name] = round(size / timed(call, reps)[0], 1)
    return out


def _child(root: str, expr: str) -> dict:
    env = dict(os.environ, PYTHONPATH=root, JAX_COMPILATION_CACHE_DIR="",
               JAXSWIM_CACHE_DIR="off", OPENBLAS_NUM_THREADS="1")
    code = (f"import sys, json; sys.path.insert(0, {HERE!r}); import program_size as p; "
            f"print(json.dumps({expr}))")
    res = subprocess.run([sys.executable, "-c", code], env=env, cwd=root,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def run_all(root: str) -> list[dict]:
    """Every program, each in a fresh process importing jaxswim from ``root``."""
    out = []
    for program in PROGRAMS:
        out.append(_child(root, f"p.measure({program!r})"))
        print(f"  {root}: {out[-1]}", flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", help="a git revision to measure side by side")
    ap.add_argument("--engine", type=int, default=0, metavar="ROUNDS",
                    help="also time the steady-state engine, ROUNDS times per tree")
    ap.add_argument("--no-programs", action="store_true",
                    help="skip the program sizes (with --engine: the engine alone)")
    args = ap.parse_args(argv)
    sys.path.insert(0, HERE)
    from _common import machine, source_info

    results = {"machine": machine(), "this": source_info(os.path.join(ROOT, "jaxswim"))}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this": ROOT}
        if args.against:
            trees["against"] = os.path.join(tmp, "tree")
            subprocess.run(["git", "worktree", "add", "--detach", trees["against"],
                            args.against], cwd=ROOT, check=True, capture_output=True)
            rev = subprocess.run(["git", "rev-parse", args.against], cwd=ROOT,
                                 capture_output=True, text=True).stdout.strip()
            results["against"] = {"revision": args.against, "commit": rev}
        try:
            if not args.no_programs:
                results["programs"] = {k: run_all(t) for k, t in trees.items()}
            if args.engine:
                results["engine"] = {k: [] for k in trees}
                for _ in range(args.engine):  # alternating: a drift of the machine is shared
                    for k, t in trees.items():
                        results["engine"][k].append(_child(t, "p.engine_rate()"))
                        print(f"  engine {k}: {results['engine'][k][-1]}", flush=True)
        finally:
            if args.against:
                subprocess.run(["git", "worktree", "remove", "--force", trees["against"]],
                               cwd=ROOT)
    name = "program_size.json" if not args.no_programs else "program_size_engine.json"
    path = os.path.join(HERE, "results", name)
    with open(path, "w") as f:
        json.dump(results, f, indent=1)
    print(f"wrote {path}\n")
    if args.engine:
        for k, runs in results["engine"].items():
            print(f"engine, {k}: " + "; ".join(
                f"{m} {', '.join(str(r[m]) for r in runs)} designs/s" for m in runs[0]))
    if args.no_programs:
        return
    cols = ["this"] + (["against"] if args.against else [])
    head = "| program | " + " | ".join(
        f"{c}: equations | trace s | compile s" for c in cols) + " |"
    print(head)
    print("|---|" + "---|---|---|" * len(cols))
    for i, program in enumerate(PROGRAMS):
        cells = []
        for c in cols:
            r = results["programs"][c][i]
            cells.append(f"{r['equations']} | {r['trace_s']} | {r['lower_compile_s']}")
        print(f"| {program} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
